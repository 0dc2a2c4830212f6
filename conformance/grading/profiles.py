"""Binding profiles: which GLSL names play which role (SPEC §6). Profiles are TOML data.

The roles and the GLSL types the harness can set for them are fixed here; a profile
only says which names a course uses for them.
"""

from __future__ import annotations

import difflib
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

PROFILE_DIR = Path(__file__).resolve().parent.parent.parent / "shaders" / "profiles"

# role -> GLSL types the harness can bind it to. An attribute wider than the 3 (or 2) floats per vertex it is fed
# gets the rest from (0, 0, 0, 1), as GL fills it: a vec4 position or normal has w = 1.
ATTRIBUTE_TYPES = {"position": ("vec3", "vec4"), "normal": ("vec3", "vec4"), "texcoord": ("vec2", "vec3", "vec4")}
OUTPUT_TYPES = {"colour": ("vec4",)}
# a vec4 uniform gets w = 1, or w = 0 for a direction
UNIFORM_TYPES = {
    "MVP": ("mat4",), "world": ("mat4",), "worldIT": ("mat4", "mat3"), "view": ("mat4",), "proj": ("mat4",),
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
    # [attribute_locations]: where the course's program feeds each attribute (the lab binds them before linking,
    # which a layout qualifier overrides); a shader that declares another is an error. Only the profile's own: a
    # course whose program reads the locations back (glGetAttribLocation) leaves the section out.
    attribute_locations: dict[str, int] = field(default_factory=dict)


_SECTIONS = {"attributes": ATTRIBUTE_TYPES, "outputs": OUTPUT_TYPES, "uniforms": UNIFORM_TYPES}


def load_profile(name_or_file: str | Path = "elte") -> Profile:
    """A shipped profile by name (``shaders/profiles/NAME.toml``) or any profile file.

    A role the file leaves out keeps the names of the shipped ``elte`` profile, so a
    course writes only what differs. A GLSL name may play one uniform role only.
    """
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
    for key in data:
        if key not in ("name", "attribute_locations") and key not in _SECTIONS:
            close = difflib.get_close_matches(key, list(_SECTIONS), n=1)
            hint = f"did you mean [{close[0]}]?" if close else f"sections are {', '.join(f'[{s}]' for s in _SECTIONS)}"
            raise ValueError(f"{path}: [{key}] is not a section of a profile; {hint}")
    base = None if path.resolve() == (PROFILE_DIR / "elte.toml").resolve() else load_profile("elte")
    parsed = {}
    for section, roles in _SECTIONS.items():
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise ValueError(f"{path}: {section} must be a [{section}] table of role = [names]")  # noqa: TRY004 - bad input, as the rest
        for role, names in table.items():
            if role not in roles:
                lower = {r.lower(): r for r in roles}  # worldit for world_it, not world
                close = difflib.get_close_matches(role.lower().replace("_", ""), list(lower), n=1, cutoff=0.6)
                hint = f"did you mean {lower[close[0]]}? " if close else ""
                raise ValueError(f"{path}: [{section}] {role}: unknown role; {hint}roles are {', '.join(roles)}")
            if not (isinstance(names, list) and names and all(isinstance(n, str) and n for n in names)):
                raise ValueError(f"{path}: [{section}] {role}: give a list of GLSL names, e.g. {role} = [\"name\"]")
        default = {} if base is None else getattr(base, section)
        parsed[section] = {role: tuple(table.get(role, default.get(role, ()))) for role in roles}
    owner: dict[str, str] = {}
    for role, names in parsed["uniforms"].items():
        for name in names:
            if owner.setdefault(name, role) != role:
                raise ValueError(f"{path}: [uniforms] {name} is named for both {owner[name]} and {role}; a uniform "
                                 "plays one role (a light given as one vec4 with w = 0 or 1 cannot be set: the "
                                 "harness sets position and direction apart)")  # fmt: skip
    locations = data.get("attribute_locations", {})
    if not isinstance(locations, dict) or any(
            role not in ATTRIBUTE_TYPES or isinstance(at, bool) or not isinstance(at, int) or not 0 <= at < 16
            for role, at in locations.items()):  # fmt: skip
        raise ValueError(f"{path}: [attribute_locations] maps attribute roles ({', '.join(ATTRIBUTE_TYPES)}) to the "
                         "location the program feeds each at, 0 to 15, e.g. position = 0")  # fmt: skip
    return Profile(data.get("name", path.stem), parsed["attributes"], parsed["outputs"], parsed["uniforms"], str(path),
                   dict(locations))  # fmt: skip
