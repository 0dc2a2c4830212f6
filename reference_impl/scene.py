"""The scene a case describes, as plain typed values (no file format here).

`conformance.cases` turns a TOML file into a :class:`Scene`; everything in
`reference_impl` reads only these objects, so the reference can be used without
the harness.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass

import numpy as np

SHADING_MODES = ("phong", "gouraud", "flat")
LIGHT_KINDS = ("point", "directional")
SURFACE_KINDS = ("plane", "sphere", "mesh")
TEXTURE_FILTERS = ("nearest", "linear")
TEXTURE_WRAPS = ("repeat", "clamp")


@dataclass(frozen=True)
class Camera:
    """A pinhole camera as OpenGL's ``lookAt`` + ``perspective`` describe it."""

    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov_y: float  # vertical field of view, degrees
    width: int
    height: int
    near: float
    far: float


@dataclass(frozen=True)
class Material:
    Ka: np.ndarray
    Kd: np.ndarray
    Ks: np.ndarray
    specular_power: float


@dataclass(frozen=True)
class Light:
    """One light: a point light at ``position`` or a directional light travelling along ``direction``."""

    kind: str
    La: np.ndarray
    Ld: np.ndarray
    Ls: np.ndarray
    position: np.ndarray | None = None
    direction: np.ndarray | None = None


@dataclass(frozen=True)
class Texture:
    """An RGB float texture; ``texels[0]`` is the first row uploaded, i.e. ``v = 0``.

    ``texels is None`` means a white texture: nothing is sampled at all.
    """

    texels: np.ndarray | None
    filter: str = "nearest"
    wrap: str = "repeat"

    @property
    def is_white(self) -> bool:
        return self.texels is None


@dataclass(frozen=True)
class Surface:
    """The object: an ideal surface (plane, sphere) and how it is tessellated, or a mesh file."""

    kind: str
    size: tuple[float, float] = (2.0, 2.0)  # plane: extent along x and z
    subdivisions: int = 1  # plane: quads per side
    radius: float = 1.0  # sphere
    slices: int = 64  # sphere: segments around y (longitude)
    stacks: int = 32  # sphere: segments pole to pole (latitude)
    mesh_path: str | None = None  # mesh: a Wavefront OBJ file


@dataclass(frozen=True)
class Scene:
    camera: Camera
    surface: Surface
    world: np.ndarray  # 4x4 model matrix
    material: Material
    light: Light
    texture: Texture
    shading: str
    background: np.ndarray = field(default_factory=lambda: np.zeros(3))


def read_only(value):
    """``value`` with every NumPy array in it, through dataclasses, lists and tuples, made read-only; returned.

    A case's scene and the tessellations cached across cases are shared by every backend of a run: a port's
    in-place ``La *= Ka`` on them changed the other backends' verdicts (a port reviewer). Read-only, it raises.
    """
    if isinstance(value, np.ndarray):
        value.setflags(write=False)
    elif is_dataclass(value) and not isinstance(value, type):
        for f in fields(value):
            read_only(getattr(value, f.name))
    elif isinstance(value, (list, tuple)):
        for item in value:
            read_only(item)
    return value

