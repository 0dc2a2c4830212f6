"""Case files: one TOML file per case, checked field by field, turned into a :class:`Case`.

Every mistake in a file is reported as ``FILE: [section] field: problem. Fix: ...``
(:class:`CaseError`); nothing is silently defaulted that a case author may have
meant otherwise. The format is documented in ``docs/case-format.md``.
"""

from __future__ import annotations

import difflib
import hashlib
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from reference_impl import geometry
from reference_impl import texture as tex
from reference_impl.scene import (
    LIGHT_KINDS,
    SHADING_MODES,
    SURFACE_KINDS,
    TEXTURE_FILTERS,
    TEXTURE_WRAPS,
    Camera,
    Light,
    Material,
    Scene,
    Surface,
    Texture,
    read_only,
)

TAGS = (
    "plane", "sphere", "mesh", "ambient", "diffuse", "specular", "point", "directional",
    "flat", "gouraud", "phong", "grazing", "even-exponent", "light-behind",
    "high-exponent", "nonuniform-scale", "texture",
)  # fmt: skip
DECLARED_ONLY_TAGS = ("grazing", "light-behind")  # about the scene's intent; all others are derived and checked
HIGH_EXPONENT = 1000.0
DEFAULT_MASKED_SHARE_CAP = 0.10
# Below this the projection's 1/tan(fov/2) nears float32's range and a pixel spans less
# than the rounding of the positions it shows: no backend can be judged.
MIN_FOV_Y = 0.01  # degrees


class CaseError(ValueError):
    """A case file that cannot be used; the message names the file, the field and the fix."""

    def __init__(self, path, where: str, problem: str, fix: str):
        self.path, self.where, self.problem, self.fix = str(path), where, problem, fix
        super().__init__(f"{path}: {where}: {problem}. Fix: {fix}")


@dataclass(frozen=True)
class Case:
    name: str
    path: Path
    description: str
    tags: tuple[str, ...]
    scene: Scene
    hash: str  # sha256 (first 16 hex digits) of the file and every file it refers to
    masked_share_cap: float = DEFAULT_MASKED_SHARE_CAP
    extra_tolerance: float = 0.0
    tolerance_reason: str = ""  # why masked_share_cap or extra_tolerance differ from the defaults
    files: tuple[Path, ...] = ()  # the files it refers to (a mesh, a texture image)

    def tolerance_override(self) -> dict | None:
        """The case's ``[tolerance]`` table with its written reason where it departs from the defaults, else None."""
        if self.masked_share_cap == DEFAULT_MASKED_SHARE_CAP and not self.extra_tolerance:
            return None
        return {"masked_share_cap": self.masked_share_cap, "extra_abs": self.extra_tolerance,
                "reason": self.tolerance_reason}  # fmt: skip


_SCHEMA = {
    "": {"description": str, "tags": list, "shading": str, "background": "vec3"},
    "camera": {"eye": "vec3", "target": "vec3", "up": "vec3", "fov_y": float, "width": int, "height": int,
               "near": float, "far": float},
    "object": {"kind": str, "size": "vec2", "subdivisions": int, "radius": float, "slices": int, "stacks": int,
               "file": str, "translate": "vec3", "rotate_axis": "vec3", "rotate_deg": float, "scale": "vec3"},
    "material": {"Ka": "vec3", "Kd": "vec3", "Ks": "vec3", "specular_power": float},
    "light": {"kind": str, "position": "vec3", "direction": "vec3", "La": "vec3", "Ld": "vec3", "Ls": "vec3"},
    "texture": {"kind": str, "cells": "vec2", "colors": list, "texels_per_cell": int, "file": str,
                "filter": str, "wrap": str},
    "tolerance": {"masked_share_cap": float, "extra_abs": float, "reason": str},
}  # fmt: skip
_REQUIRED = {
    "": ("description", "tags", "shading"),
    "camera": ("eye", "target", "fov_y", "width", "height"),
    "object": ("kind",),
    "material": ("Ka", "Kd", "Ks", "specular_power"),
    "light": ("kind", "La", "Ld", "Ls"),
}


# OpenGL's names an author may write for an option: GL_CLAMP_TO_EDGE is clamp, bilinear filtering linear
_GL_NAMES = {"clamp_to_edge": "clamp", "gl_clamp_to_edge": "clamp", "gl_repeat": "repeat", "gl_linear": "linear",
             "gl_nearest": "nearest"}


# What other courses and tutorials call a field (a reviewer's [material] shininess was told the allowed names).
_SYNONYMS = {"shininess": "specular_power", "exponent": "specular_power", "shine": "specular_power",
             "ambient": "Ka", "diffuse": "Kd", "specular": "Ks", "fov": "fov_y", "fovy": "fov_y", "color": "colors"}


def _closest(value, options) -> str:
    """The option ``value`` most likely meant (a case-insensitive match, OpenGL's name, the closest spelling),
    else the first option: a Fix that keeps what the author wrote where it can."""
    text = str(value).strip().lower()
    by_lower = {o.lower(): o for o in options}
    if text in by_lower:
        return by_lower[text]
    if _GL_NAMES.get(text) in options:
        return _GL_NAMES[text]
    near = difflib.get_close_matches(text, list(by_lower), n=1, cutoff=0.6)
    return by_lower[near[0]] if near else options[0]


class _Reader:
    """Reads typed fields out of one section, raising :class:`CaseError` with the fix."""

    def __init__(self, path: Path, data: dict, section: str):
        self.path, self.section = path, section
        self.data = data if section == "" else data.get(section, {})
        if not isinstance(self.data, dict):
            raise CaseError(path, f"[{section}]", "must be a table", f"write it as a [{section}] section")
        allowed = _SCHEMA[section]
        for key in self.data:
            if section == "" and key in _SCHEMA:
                continue
            if key not in allowed:
                names = [*allowed, *(f"[{s}]" for s in _SCHEMA if s)] if section == "" else list(allowed)
                close = difflib.get_close_matches(key, [n.strip("[]") for n in names], n=1)
                if _SYNONYMS.get(key.lower()) in allowed:  # the lab's or a tutorial's word for a field
                    close = [_SYNONYMS[key.lower()]]
                if section == "" and isinstance(self.data[key], dict):  # a table: a section of its own
                    hint = f"did you mean [{close[0]}]?" if close else f"sections: {', '.join(names[len(allowed):])}"
                    raise CaseError(path, f"[{key}]", "unknown section", hint)
                # a section's field written above the sections (a port reviewer's fov_y): where it belongs
                owners = [s for s, fields_ in _SCHEMA.items() if s and key in fields_] if section == "" else []
                if owners:
                    hint = f"did you mean {' or '.join(f'[{s}] {key}' for s in owners)}? Move it under that section"
                elif section == "" and key == "name":  # difflib offered 'camera'
                    hint = f"a case is named by its file name ({path.stem}); remove the field"
                else:
                    hint = f"did you mean {close[0]!r}?" if close else f"allowed: {', '.join(names)}"
                raise CaseError(path, self.where(key), "unknown field", hint)
        required = _REQUIRED.get(section, ())
        if section and required and section not in data:
            raise CaseError(path, f"[{section}]", "missing",
                            f"add a [{section}] section with {', '.join(required)}")  # fmt: skip
        for key in required:
            if key not in self.data:
                raise CaseError(path, self.where(key), "missing", f"add {key} = {_example(allowed[key], key)}")

    def only_for(self, kind: str, fields: dict[str, tuple[str, ...]]) -> None:
        """Refuse a field that belongs to another ``kind`` than this one (``fields``: kind -> its own fields)."""
        for owner, names in fields.items():
            for key in names:
                if owner != kind and key in self.data and key not in fields.get(kind, ()):
                    raise CaseError(self.path, self.where(key), f"does not apply to kind = {kind!r}",
                                    f"remove it, or set kind = {owner!r}")  # fmt: skip

    def where(self, key: str) -> str:
        return f"[{self.section}] {key}" if self.section else key

    def get(self, key: str, default=None):
        if key not in self.data:
            return default
        value, kind = self.data[key], _SCHEMA[self.section][key]
        fail = lambda what: CaseError(self.path, self.where(key), f"{what}, got {value!r}",
                                      f"write {key} = {_unquoted(value, kind) or _reshaped(value, kind) or _example(kind, key)}")  # fmt: skip
        if kind in ("vec3", "vec2"):
            n = int(kind[-1])
            if not (isinstance(value, list) and len(value) == n and all(_is_number(v) for v in value)):
                raise fail(f"must be a list of {n} finite numbers")
            return np.array(value, dtype=np.float64)
        if kind is float:
            if not _is_number(value):
                raise fail("must be a finite number")
            return float(value)
        if kind is int:
            if not (isinstance(value, int) and not isinstance(value, bool)):
                raise fail("must be a whole number")
            return value
        if not isinstance(value, kind):
            raise fail(f"must be a {kind.__name__}")
        return value

    def choice(self, key: str, options, default=None) -> str:
        value = self.get(key, default)
        if value not in options:
            raise CaseError(self.path, self.where(key), f"{value!r} is not one of {', '.join(options)}",
                            f"write {key} = \"{_closest(value, options)}\"")  # fmt: skip
        return value

    def positive(self, key: str, default=None):
        value = self.get(key, default)
        if value is None or value <= 0:
            raise CaseError(self.path, self.where(key), f"must be > 0, got {value!r}", f"give {key} a positive value")
        return value

    def colour(self, key: str, default=None) -> np.ndarray:
        value = self.get(key, default)
        if np.any(value < 0):
            raise CaseError(self.path, self.where(key), f"colours must be >= 0, got {[float(v) for v in value]}",
                            "use linear RGB values, usually in [0, 1]")  # fmt: skip
        return value


FLOAT32_MAX = float(np.finfo(np.float32).max)
FLOAT32_TINY = float(np.finfo(np.float32).tiny)  # the smallest normal float32, 1.2e-38
# far / near beyond this: float32 depth resolves nothing (2^24 already), and the float64 projection nears singular
MAX_DEPTH_RANGE = 1e12
FLOAT32_SQUARABLE = geometry.FLOAT32_SQUARABLE


def _check_magnitude(path, where: str, v: np.ndarray, direction: bool = False) -> np.ndarray:
    """Refuse a vector a GPU cannot ``dot`` with itself in float32 (``normalize`` then gives 0 or NaN on every
    backend, the reference's float32 included: a reviewer's light at 1e20 failed them all)."""
    largest = float(np.max(np.abs(v), initial=0.0))
    length = largest * float(np.linalg.norm(np.asarray(v) / largest)) if largest > 0 else 0.0  # |1e-200| squares to 0
    if length > FLOAT32_SQUARABLE:
        raise CaseError(path, where, f"has length {length:.3g}, beyond what float32 can square (1e18)",
                        "scale the scene down")  # fmt: skip
    if direction and 0 < length < 1 / FLOAT32_SQUARABLE:
        raise CaseError(path, where, f"has length {length:.3g}, too short for float32 to normalise (below 1e-18)",
                        "give a direction of about unit length")  # fmt: skip
    return v


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)


_FIELD_EXAMPLES = {"eye": "[0.0, 1.0, 3.0]", "target": "[0.0, 0.0, 0.0]", "fov_y": "45.0", "specular_power": "32.0",
                   "Ka": "[0.1, 0.1, 0.1]", "Kd": "[0.7, 0.7, 0.7]", "Ks": "[0.5, 0.5, 0.5]", "La": "[0.2, 0.2, 0.2]",
                   "Ld": "[0.8, 0.8, 0.8]", "Ls": "[0.8, 0.8, 0.8]", "description": '"what mistake this case catches"',
                   "tags": '["sphere", "diffuse"]', "shading": '"phong"', "kind": '"..."',
                   "background": "[0.0, 0.0, 0.0]", "scale": "[1.0, 1.0, 1.0]", "translate": "[0.0, 0.0, 0.0]",
                   "rotate_axis": "[0.0, 1.0, 0.0]", "extra_abs": "0.0", "masked_share_cap": "0.1"}  # fmt: skip


def _unquoted(value, kind) -> str | None:
    """The value a field was given in quotes, as it should be written (``width = "128"``: 128), if it is one."""
    if not isinstance(value, str):
        return None
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except (tomllib.TOMLDecodeError, ValueError):
        return None
    fits = {int: lambda v: isinstance(v, int) and not isinstance(v, bool), float: _is_number,
            "vec3": lambda v: isinstance(v, list) and len(v) == 3 and all(map(_is_number, v)),
            "vec2": lambda v: isinstance(v, list) and len(v) == 2 and all(map(_is_number, v))}.get(kind)  # fmt: skip
    return value.strip() if fits and fits(parsed) else None


def _reshaped(value, kind) -> str | None:
    """A vector field's value in the shape it needs, where the author's intent is plain: one number for all three
    (``Ld = 0.9``: [0.9, 0.9, 0.9]), or RGBA for RGB (the alpha dropped)."""
    if kind not in ("vec3", "vec2"):
        return None
    n = int(kind[-1])
    if _is_number(value):
        return "[" + ", ".join([repr(float(value))] * n) + "]"
    if isinstance(value, list) and len(value) > n and all(map(_is_number, value)):
        return "[" + ", ".join(repr(float(v)) for v in value[:n]) + "]"
    return None


def _example(kind, key: str = "") -> str:
    """A value to suggest for a field: the field's own example, else one of its type."""
    if key in _FIELD_EXAMPLES:
        return _FIELD_EXAMPLES[key]
    return {"vec3": "[0.0, 1.0, 0.0]", "vec2": "[8, 8]", float: "1.0", int: "256", str: '"..."', list: "[...]"}[kind]


def load_case(path: str | Path) -> Case:
    """Read, validate and hash one case file."""
    path = Path(path)
    if path.is_dir():
        raise CaseError(path, "file", "is a folder", "a case is a TOML file; rename the folder so it does not end in .toml")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CaseError(path, "file", f"is not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start})",
                        "save the file as UTF-8") from None  # fmt: skip
    if text.startswith("\ufeff"):
        raise CaseError(path, "file", "starts with a byte order mark (as Windows Notepad saves UTF-8)",
                        "save the file as UTF-8 without BOM") from None  # fmt: skip
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        if str(exc).startswith("Cannot overwrite a value"):  # tomllib's words for a key given twice
            raise CaseError(path, "TOML", f"a key is given twice ({exc})",
                            "keep one of the two: the second is at the position given") from None  # fmt: skip
        raise CaseError(path, "TOML", str(exc), "fix the TOML syntax at the position given") from None
    top = _Reader(path, data, "")
    for section in _SCHEMA:
        if section:
            _Reader(path, data, section)  # reject unknown fields everywhere
    description = top.get("description").strip()
    if not description:
        raise CaseError(path, "description", "is empty", "say which mistake this case is there to catch")
    scene, referenced = read_scene(path, data)
    tags = _tags(path, top.get("tags"), scene)
    tol = _Reader(path, data, "tolerance")
    cap = tol.get("masked_share_cap", DEFAULT_MASKED_SHARE_CAP)
    extra = tol.get("extra_abs", 0.0)
    reason = tol.get("reason", "")
    if (cap != DEFAULT_MASKED_SHARE_CAP or extra) and not reason.strip():
        raise CaseError(path, "[tolerance] reason", "an override needs a written reason",
                        "add reason = \"why the error model does not cover this case\"")  # fmt: skip
    if not 0 <= cap <= 1:
        raise CaseError(path, "[tolerance] masked_share_cap", f"must be a share in [0, 1], got {cap!r}",
                        "write a share of the pixels, such as 0.3")  # fmt: skip
    if extra < 0:
        raise CaseError(path, "[tolerance] extra_abs", f"must be >= 0, got {extra!r}",
                        "write the absolute widening, such as 0.002")  # fmt: skip
    return Case(path.stem, path, description, tags, scene, _hash(path, referenced), cap, extra, reason,
                tuple(Path(f) for f in referenced))  # fmt: skip


def read_scene(path: Path, data: dict) -> tuple[Scene, list]:
    """The validated scene of a case file's ``data`` (read from ``path``), and the files it refers to."""
    top = _Reader(path, data, "")
    shading = top.choice("shading", SHADING_MODES)
    background = top.colour("background", np.zeros(3))  # the clear colour (glClearColor)
    camera = _camera(path, data)
    surface, world, referenced, has_uvs = _surface(path, data)
    material = _material(path, data)
    light = _light(path, data)
    texture, tex_file = _texture(path, data)
    if not has_uvs and not texture.is_white:
        raise CaseError(path, "[texture]", f"not every face corner of the mesh {Path(surface.mesh_path).name} has "
                        "texture coordinates (a face without vt: f v or f v//vn)", "export the mesh with uvs, or leave the "
                        "texture out")  # fmt: skip
    scene = read_only(Scene(camera, surface, world, material, light, texture, shading, background))
    _check_camera_outside(path, scene)
    return scene, referenced + tex_file


def _camera(path, data) -> Camera:
    r = _Reader(path, data, "camera")
    eye, target, up = r.get("eye"), r.get("target"), r.get("up", np.array([0.0, 1.0, 0.0]))
    for key, v in (("eye", eye), ("target", target), ("up", up)):
        _check_magnitude(path, f"[camera] {key}", v, direction=key == "up")
    forward = target - eye
    if np.linalg.norm(forward) == 0:
        raise CaseError(path, "[camera] target", "equals eye", "move the target away from the eye")
    if not np.any(up):
        raise CaseError(path, "[camera] up", "is the zero vector", "write up = [0.0, 1.0, 0.0]")
    if np.linalg.norm(np.cross(forward, up)) < 1e-9 * np.linalg.norm(forward) * np.linalg.norm(up):
        raise CaseError(path, "[camera] up", "is parallel to the view direction", "choose an up vector across it")
    fov = r.positive("fov_y")
    if not MIN_FOV_Y <= fov < 180:
        raise CaseError(path, "[camera] fov_y", f"must be at least {MIN_FOV_Y} and below 180 degrees, got {fov}",
                        "use e.g. fov_y = 45.0")  # fmt: skip
    width, height = r.positive("width"), r.positive("height")
    if width > 4096 or height > 4096:
        raise CaseError(path, "[camera] width/height", "at most 4096 pixels", "use a smaller image")
    near, far = r.positive("near", 0.1), r.positive("far", 100.0)
    if far <= near:
        raise CaseError(path, "[camera] far", f"must be greater than near ({near})", "increase far")
    if far > FLOAT32_MAX:  # Mitsuba drew nothing with far = 1e40
        raise CaseError(path, "[camera] far", f"{far:g} is beyond float32 (3.4e38): a renderer gets infinity",
                        "write a far plane just beyond the scene")  # fmt: skip
    if far / near > MAX_DEPTH_RANGE:
        raise CaseError(path, "[camera] near", f"far / near is {far / near:.3g}, beyond {MAX_DEPTH_RANGE:g}: no depth "
                        "buffer resolves such a range, and the projection cannot be inverted",
                        f"raise near to at least {far / MAX_DEPTH_RANGE:g}, or lower far")  # fmt: skip
    return Camera(eye, target, up, fov, width, height, near, far)


# Bounds that keep a case within what one machine renders and judges in seconds: the reference keeps some
# hundred bytes per triangle (2^20 triangles: a few GiB at most), and 16384 texels is the largest texture
# size every OpenGL 4.1 driver takes (GL_MAX_TEXTURE_SIZE).
MAX_TRIANGLES = 1 << 20
MAX_TEXTURE_SIZE = 16384


def _triangle_limit(path, field: str, triangles: int, fix: str) -> None:
    if triangles > MAX_TRIANGLES:
        raise CaseError(path, field, f"makes {triangles} triangles, more than the {MAX_TRIANGLES} a case may have", fix)


def _surface(path, data):
    r = _Reader(path, data, "object")
    kind = r.choice("kind", SURFACE_KINDS)
    r.only_for(kind, {"plane": ("size", "subdivisions"), "sphere": ("radius", "slices", "stacks"), "mesh": ("file",)})
    referenced, has_uvs = [], True
    if kind == "plane":
        size = r.get("size", np.array([2.0, 2.0]))
        if np.any(size <= 0):
            raise CaseError(path, "[object] size", "both extents must be > 0", "write size = [4.0, 4.0]")
        surface = Surface("plane", size=(float(size[0]), float(size[1])), subdivisions=r.positive("subdivisions", 1))
        _triangle_limit(path, "[object] subdivisions", 2 * surface.subdivisions**2, "use at most 724 subdivisions")
    elif kind == "sphere":
        slices, stacks = r.positive("slices", 64), r.positive("stacks", 32)
        if slices < 3 or stacks < 2:
            raise CaseError(path, "[object] slices/stacks", "need slices >= 3 and stacks >= 2", "use 64 and 32")
        _triangle_limit(path, "[object] slices/stacks", 2 * slices * (stacks - 1), "use fewer, e.g. 256 and 128")
        surface = Surface("sphere", radius=r.positive("radius", 1.0), slices=slices, stacks=stacks)
    else:
        file = r.get("file")
        if file is None:
            raise CaseError(path, "[object] file", "a mesh needs an OBJ file", 'add file = "meshes/torus.obj"')
        mesh_path = (path.parent / file).resolve()
        if not mesh_path.is_file():
            what = "is a folder" if mesh_path.is_dir() else "does not exist"
            raise CaseError(path, "[object] file", f"{file!r} {what}", "give an OBJ file's path relative to the case file")
        try:
            obj = geometry.load_obj(mesh_path)
        except ValueError as exc:
            fix = "write each face corner as v, v/vt, v//vn or v/vt/vn" if "face corner" in str(exc) else \
                "correct the OBJ file"
            raise CaseError(path, "[object] file", str(exc), fix) from None
        has_uvs = obj.has_uvs
        _triangle_limit(path, "[object] file", len(obj.triangles), "decimate the mesh")
        corners = obj.positions[obj.triangles]  # (T, 3, 3)
        if not np.any(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])):
            # a case reviewer's was judged "out of view": nothing can be drawn of it
            raise CaseError(path, "[object] file", f"every triangle of {mesh_path.name} has zero area (its corners "
                            "coincide or lie on a line)", "correct the OBJ file: faces need three distinct, "
                            "non-collinear corners")  # fmt: skip
        surface = Surface("mesh", mesh_path=str(mesh_path))
        referenced.append(mesh_path)
    scale = r.get("scale", np.ones(3))
    if np.any(scale == 0):
        raise CaseError(path, "[object] scale", "a zero scale flattens the object", "use non-zero factors")
    # worldIT scales a unit normal by 1 / s: beyond 1e18 float32 cannot square it, and normalize gives 0 (a case
    # reviewer's plane scaled by 1e-20 in y failed on every backend, the lab's shaders told normal-inward)
    small, large = float(np.min(np.abs(scale))), float(np.max(np.abs(scale)))
    if large > FLOAT32_SQUARABLE or small < 1 / FLOAT32_SQUARABLE:
        factor = large if large > FLOAT32_SQUARABLE else small
        raise CaseError(path, "[object] scale", f"has a factor of {factor:.3g}: a GPU's float32 cannot square the "
                        "positions or normals it makes (factors from 1e-18 to 1e18)",
                        "use factors within 1e-18 to 1e18 (scale the scene instead)")  # fmt: skip
    # the object's size, as small as the scale makes it: below MIN_EXTENT a port reviewer's sphere failed Mitsuba's
    # outline (radius 1e-12) and made the reference's own lighting NaN (1e-30)
    if kind == "plane":
        extent, field = min(surface.size), "[object] size"
    elif kind == "sphere":
        extent, field = 2 * surface.radius, "[object] radius"
    else:
        extent, field = float(np.ptp(obj.positions, axis=0).max()), "[object] file"
    if extent * small < MIN_EXTENT:
        raise CaseError(path, field if extent < MIN_EXTENT else "[object] scale",
                        f"makes the object {extent * small:.3g} across, below {MIN_EXTENT:g}: float32 arithmetic of "
                        "the camera and the rays swamps an object that small",
                        "scale the whole scene up (the object, the camera and the light alike give the same image)")  # fmt: skip
    axis = r.get("rotate_axis", np.array([0.0, 1.0, 0.0]))
    if not np.any(axis):
        raise CaseError(path, "[object] rotate_axis", "is the zero vector", "write rotate_axis = [0.0, 1.0, 0.0]")
    _check_magnitude(path, "[object] rotate_axis", axis, direction=True)  # normalised to build the rotation
    translate = _check_magnitude(path, "[object] translate", r.get("translate", np.zeros(3)))
    world = geometry.model_matrix(translate, axis, r.get("rotate_deg", 0.0), scale)
    return surface, world, referenced, has_uvs


def _material(path, data) -> Material:
    r = _Reader(path, data, "material")
    s = r.positive("specular_power")
    if s > FLOAT32_MAX:  # the uniform would be infinite on a GPU
        raise CaseError(path, "[material] specular_power", f"{s:g} is beyond float32 (3.4e38): a GPU gets infinity",
                        "give an exponent float32 holds; above about 1e4 only dot(e, r) = 1 shows a highlight anyway")
    if s < FLOAT32_TINY:  # a subnormal uniform: flushed to 0 on GPUs, and Mitsuba's NaN showed as black (a port
        # reviewer's 1e-40)
        raise CaseError(path, "[material] specular_power", f"{s:g} is below float32's smallest normal number "
                        "(1.2e-38): a GPU flushes it to 0", "give an exponent of 1e-6 or more; below about 0.01, "
                        "pow(x, s) is nearly 1 wherever x > 0 anyway")  # fmt: skip
    coefficients = {key: r.colour(key) for key in ("Ka", "Kd", "Ks")}
    for key, k in coefficients.items():
        if np.any(k > MAX_COEFFICIENT):  # 0-255 values, not a material that reflects more than it receives
            raise CaseError(path, f"[material] {key}", f"{[float(v) for v in k]} reflects over {MAX_COEFFICIENT:g} "
                            "times the light it receives", "write linear RGB in [0, 1]: divide 0-255 values by 255")  # fmt: skip
    return Material(coefficients["Ka"], coefficients["Kd"], coefficients["Ks"], s)


MAX_COEFFICIENT = 10.0  # a material coefficient above this is a 0-255 colour (a little above 1 is allowed)


def _light(path, data) -> Light:
    r = _Reader(path, data, "light")
    kind = r.choice("kind", LIGHT_KINDS)
    other = "direction" if kind == "point" else "position"
    need = "position" if kind == "point" else "direction"
    if other in r.data:
        raise CaseError(path, f"[light] {other}", f"a {kind} light has no {other}", f"remove it and give {need}")
    value = r.get(need)
    if value is None:
        raise CaseError(path, f"[light] {need}", "missing", f"add {need} = [x, y, z]")
    if need == "direction" and not np.any(value):
        raise CaseError(path, "[light] direction", "is the zero vector", "give the direction the light travels")
    _check_magnitude(path, f"[light] {need}", value, direction=need == "direction")
    colours = {key: r.colour(key) for key in ("La", "Ld", "Ls")}
    for key, c in colours.items():
        if np.any(c > MAX_LIGHT):  # a port reviewer's 1e39: every backend, the reference too, gave NaN or infinity
            raise CaseError(path, f"[light] {key}", f"{[float(v) for v in c]} is beyond what float32 holds once lit: "
                            f"three terms of up to {MAX_COEFFICIENT:g} times the light sum past 3.4e38 (infinity)",
                            f"give light colours of at most {MAX_LIGHT:g}; a display shows anything above 1 as 1")  # fmt: skip
    return Light(kind, colours["La"], colours["Ld"], colours["Ls"], **{need: value})


MAX_LIGHT = 1e37  # 3 terms x MAX_COEFFICIENT x 1e37 < 3.4e38
MIN_EXTENT = 1e-9  # the smallest object, across (radius 1e-9 passed every backend, 1e-12 failed Mitsuba)


def _texture(path, data):
    if "texture" not in data:
        return Texture(None), []
    r = _Reader(path, data, "texture")
    kind = r.choice("kind", ("white", "checker", "image"), "white")
    filt = r.choice("filter", TEXTURE_FILTERS, "nearest")
    wrap = r.choice("wrap", TEXTURE_WRAPS, "repeat")
    r.only_for(kind, {"checker": ("cells", "colors", "texels_per_cell"), "image": ("file",)})
    if kind == "white":
        return Texture(None, filt, wrap), []
    if kind == "checker":
        cells = r.get("cells", np.array([8.0, 8.0]))
        if np.any(cells < 1) or np.any(cells != np.round(cells)):
            raise CaseError(path, "[texture] cells", "must be two whole numbers >= 1", "write cells = [8, 8]")
        colors = r.get("colors", [[1.0, 1.0, 1.0], [0.25, 0.25, 0.25]])
        if not (len(colors) == 2 and all(isinstance(c, list) and len(c) == 3 and all(_is_number(x) and 0 <= x <= 1 for x in c) for c in colors)):
            # a texture holds [0, 1] (a UNORM one clamps): a port reviewer's 2.0 passed gl's float texture only
            raise CaseError(path, "[texture] colors", f"must be two RGB triples in [0, 1] (texels), got {colors!r}",
                            "write colors = [[1.0, 1.0, 1.0], [0.25, 0.25, 0.25]]; for a brighter surface raise Kd")  # fmt: skip
        per_cell = r.positive("texels_per_cell", 1)
        if max(cells) * per_cell > MAX_TEXTURE_SIZE:
            raise CaseError(path, "[texture] cells/texels_per_cell", f"make {int(cells[0]) * per_cell} x "
                            f"{int(cells[1]) * per_cell} texels, more than {MAX_TEXTURE_SIZE} on a side",
                            "use fewer cells or texels per cell")  # fmt: skip
        texels = tex.checker((int(cells[0]), int(cells[1])), colors, per_cell)
        return Texture(texels, filt, wrap), []
    file = r.get("file")
    if not file:
        raise CaseError(path, "[texture] file", "an image texture needs a file", 'add file = "textures/bricks.png"')
    image_path = (path.parent / file).resolve()
    if not image_path.is_file():
        what = "is a folder" if image_path.is_dir() else "does not exist"
        raise CaseError(path, "[texture] file", f"{file!r} {what}", "give an image file's path relative to the case file")
    return Texture(_read_texels(path, image_path), filt, wrap), [image_path]


_SIXTEEN_BIT_GREY = ("I;16", "I;16L", "I;16B", "I;16N")


def _png_sixteen_bit_colour(image_path: Path) -> bool:
    """True for a PNG of 16 bits per channel in colour or with alpha (IHDR bit depth 16, colour type 2, 4 or 6)."""
    with open(image_path, "rb") as f:
        header = f.read(26)  # signature (8), IHDR length and type (8), width, height (8), bit depth, colour type
    return len(header) == 26 and header[24] == 16 and header[25] in (2, 4, 6)


def _read_texels(path: Path, image_path: Path) -> np.ndarray:
    """(H, W, 3) texels in [0, 1] as stored (raw, linear: no sRGB decoding, as the GL backend uploads them).

    8-bit channels are divided by 255, a 16-bit grey PNG by 65535; alpha is ignored (the lab uses ``.rgb``).
    """
    try:
        image = Image.open(image_path)
        if max(image.size) > MAX_TEXTURE_SIZE:  # before its pixels are decoded
            raise CaseError(path, "[texture] file", f"{image_path.name} is {image.size[0]} x {image.size[1]} texels, "
                            f"more than {MAX_TEXTURE_SIZE} on a side", "scale the image down")  # fmt: skip
        image.load()
    except Image.DecompressionBombError as exc:  # Pillow's guard against a small file of huge size
        raise CaseError(path, "[texture] file", f"{image_path.name} is too large to decode ({exc})",
                        "scale the image down") from None  # fmt: skip
    except (UnidentifiedImageError, OSError) as exc:
        raise CaseError(path, "[texture] file", f"{image_path.name} is not an image that can be read ({exc})",
                        "give a PNG or JPEG file") from None  # fmt: skip
    if image.format == "PNG" and _png_sixteen_bit_colour(image_path):
        raise CaseError(path, "[texture] file", f"{image_path.name} is a 16-bit colour PNG, which Pillow can only read "
                        "cut to 8 bits per channel", "save it as an 8-bit PNG (a grey one without alpha may keep 16 bits)")  # fmt: skip
    if image.mode in _SIXTEEN_BIT_GREY or (image.mode == "I" and image.format == "PNG"):  # Pillow's 16-bit grey PNG
        grey = np.asarray(image, dtype=np.float64) / 65535.0
        return np.repeat(grey[..., None], 3, axis=-1)
    if image.mode in ("I", "F"):
        raise CaseError(path, "[texture] file", f"{image_path.name} has 32-bit {'integer' if image.mode == 'I' else 'float'}"
                        " pixels, whose range is not defined", "save it as an 8-bit or 16-bit PNG")  # fmt: skip
    return np.asarray(image.convert("RGB"), dtype=np.float64) / 255.0


def _check_camera_outside(path, scene: Scene) -> None:
    if scene.surface.kind != "sphere":
        return
    eye_obj = np.linalg.inv(scene.world) @ np.append(scene.camera.eye, 1.0)
    distance = float(np.linalg.norm(eye_obj[:3]))
    if distance <= scene.surface.radius:
        where = "on the sphere" if np.isclose(distance, scene.surface.radius, rtol=1e-9) else "inside the sphere"
        # the analytic expectation casts from the eye onto the ideal sphere, whatever its tessellation
        raise CaseError(path, "[camera] eye", f"is {where} (the ideal sphere of radius {scene.surface.radius:g} the "
                        "analytic expectation is cast onto, however coarse the tessellation drawn)",
                        "move the camera outside the object")  # fmt: skip


def derived_tags(scene: Scene) -> set[str]:
    """Tags that follow from the parameters; a case must declare exactly these (plus declared-only ones)."""
    m, light = scene.material, scene.light
    tags = {scene.surface.kind, light.kind, scene.shading}
    if np.any(light.La * m.Ka):
        tags.add("ambient")
    if np.any(light.Ld * m.Kd):
        tags.add("diffuse")
    if np.any(light.Ls * m.Ks):
        tags.add("specular")
        s = m.specular_power
        if s == round(s) and round(s) % 2 == 0:
            tags.add("even-exponent")
        if s >= HIGH_EXPONENT:
            tags.add("high-exponent")
    if not scene.texture.is_white:
        tags.add("texture")
    scale = np.linalg.norm(scene.world[:3, :3], axis=0)
    if not np.allclose(scale, scale[0], rtol=1e-9):
        tags.add("nonuniform-scale")
    return tags


def _tags(path, tags, scene) -> tuple[str, ...]:
    """The case's tags in vocabulary order; every problem with them in one error (an unknown tag, a missing one, ...)."""
    if not all(isinstance(t, str) for t in tags):
        raise CaseError(path, "tags", "must be a list of strings", 'write tags = ["plane", "phong"]')
    problems, fixes, suggested = [], [], set()
    twice = sorted({t for t in tags if tags.count(t) > 1})
    if twice:
        problems.append(f"{', '.join(repr(t) for t in twice)} listed more than once")
        fixes.append(f"list {', '.join(repr(t) for t in twice)} once")
    derived = derived_tags(scene)
    for tag in (t for t in tags if t not in TAGS):
        near = difflib.get_close_matches(tag, sorted(derived | set(DECLARED_ONLY_TAGS)), n=1)  # tags that apply
        problems.append(f"unknown tag {tag!r}")
        fixes.append(f"write {near[0]!r} for {tag!r}" if near else f"remove {tag!r}")
        suggested.update(near)
    declared = set(tags) & set(TAGS)
    missing = sorted(derived - declared)
    if missing:
        problems.append(f"missing {', '.join(missing)} (they follow from the parameters)")
        if set(missing) - suggested:  # a misspelt tag's suggestion is the fix for it already
            fixes.append(f"add {', '.join(repr(t) for t in missing if t not in suggested)} to tags")
    extra = sorted(declared - derived - set(DECLARED_ONLY_TAGS))
    if extra:
        problems.append(f"{', '.join(extra)} do not apply to these parameters")
        fixes.append(f"remove {', '.join(repr(t) for t in extra)} or change the scene")
    if problems:
        fixes.append(f"tags are from: {', '.join(TAGS)}")
        raise CaseError(path, "tags", "; ".join(problems), "; ".join(fixes))
    return tuple(t for t in TAGS if t in declared)


def _hash(path: Path, referenced) -> str:
    h = hashlib.sha256(path.read_bytes())
    for ref in referenced:
        h.update(Path(ref).read_bytes())
    return h.hexdigest()[:16]


def case_folder_problem(case_dir: str | Path, patterns=None, option: str = "--cases", pick: str = "--case") -> str | None:
    """Why ``case_dir`` with the globs ``patterns`` names no case (no such folder, a file, no match); else None.

    ``option`` and ``pick`` are what the folder and the globs are called where they were given (pytest's
    ``--conformance-cases``)."""
    folder = Path(case_dir)
    if folder.is_file():
        return (f"{case_dir}: a file, not a folder; {option} takes a folder of case files (*.toml); for this one: "
                f"{option} {folder.parent} {pick} '{folder.stem}'")  # fmt: skip
    if not folder.is_dir():
        return f"{case_dir}: no such folder; {option} takes a folder of case files (*.toml)"
    if not discover(case_dir):
        return f"{case_dir} holds no case files (*.toml)"
    if not discover(case_dir, patterns):
        return f"no case in {case_dir} matches {' or '.join(patterns)}"
    return None


def discover(case_dir: str | Path, patterns=None) -> list[Path]:
    """Case files in ``case_dir`` whose stem matches any glob in ``patterns`` (all if none)."""
    import fnmatch

    files = sorted(Path(case_dir).glob("*.toml"))
    if patterns:
        files = [f for f in files if any(fnmatch.fnmatch(f.stem, p) or fnmatch.fnmatch(f.name, p) for p in patterns)]
    return files


class BadCaseFiles(CaseError):
    """Several case files that cannot be used: every one is named, so they can be fixed in one go."""

    def __init__(self, errors: list[CaseError]):
        first = errors[0]
        self.errors = errors
        super().__init__(first.path, first.where, first.problem, first.fix)
        self.args = (f"{len(errors)} case files cannot be used:\n" + "\n".join(f"  {e}" for e in errors),)


def load_cases(case_dir: str | Path, patterns=None) -> list[Case]:
    """Every case in ``case_dir`` (see :func:`discover`); raises :class:`CaseError` naming every bad file."""
    cases, errors = [], []
    for path in discover(case_dir, patterns):
        try:
            cases.append(load_case(path))
        except CaseError as exc:
            errors.append(exc)
    if errors:
        raise errors[0] if len(errors) == 1 else BadCaseFiles(errors)
    return cases
