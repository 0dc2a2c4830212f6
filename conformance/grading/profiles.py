"""Binding profiles: which GLSL names play which role (SPEC §6). Profiles are TOML data.

The roles and the GLSL types the harness can set for them are fixed here; a profile
only says which names a course uses for them.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

PROFILE_DIR = Path(__file__).resolve().parent.parent.parent / "shaders" / "profiles"

# role -> GLSL types the harness can set for it (a vec4 gets w = 1, or w = 0 for a direction)
ATTRIBUTE_TYPES = {"position": ("vec3",), "normal": ("vec3",), "texcoord": ("vec2",)}
OUTPUT_TYPES = {"colour": ("vec4",)}
UNIFORM_TYPES = {
    "MVP": ("mat4",), "world": ("mat4",), "worldIT": ("mat4",), "view": ("mat4",), "proj": ("mat4",),
    "eye": ("vec3", "vec4"), "light_position": ("vec3", "vec4"), "light_direction": ("vec3", "vec4"),
    "La": ("vec3", "vec4"), "Ld": ("vec3", "vec4"), "Ls": ("vec3", "vec4"),
    "Ka": ("vec3", "vec4"), "Kd": ("vec3", "vec4"), "Ks": ("vec3", "vec4"),
    "specular_power": ("float",), "texture": ("sampler2D",),
}  # fmt: skip


@dataclass(frozen=True)
class Profile:
    name: str
    attributes: dict[str, tuple[str, ...]]
    outputs: dict[str, tuple[str, ...]]
    uniforms: dict[str, tuple[str, ...]]
    path: str = ""


def load_profile(name_or_file: str | Path = "elte") -> Profile:
    """A shipped profile by name (``shaders/profiles/NAME.toml``) or any profile file."""
    path = Path(name_or_file)
    if not path.suffix:
        path = PROFILE_DIR / f"{name_or_file}.toml"
    if not path.is_file():
        shipped = ", ".join(p.stem for p in sorted(PROFILE_DIR.glob("*.toml")))
        raise ValueError(f"binding profile {str(name_or_file)!r} not found; shipped profiles: {shipped}, or give a .toml file")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: {exc}") from None
    sections = {"attributes": ATTRIBUTE_TYPES, "outputs": OUTPUT_TYPES, "uniforms": UNIFORM_TYPES}
    parsed = {}
    for section, roles in sections.items():
        table = data.get(section, {})
        unknown = sorted(set(table) - set(roles))
        if unknown:
            raise ValueError(f"{path}: [{section}] {unknown[0]}: unknown role; roles are {', '.join(roles)}")
        for role, names in table.items():
            if not (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
                raise ValueError(f"{path}: [{section}] {role}: give a list of GLSL names, e.g. {role} = [\"name\"]")
        parsed[section] = {role: tuple(table.get(role, ())) for role in roles}
    return Profile(data.get("name", path.stem), parsed["attributes"], parsed["outputs"], parsed["uniforms"], str(path))
