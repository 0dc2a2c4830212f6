"""Scenes shared by the reference-implementation tests: small images, so the tests run in seconds."""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache
from pathlib import Path

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from conformance.cases import load_cases
from reference_impl import geometry
from reference_impl.scene import Camera, Light, Material, Scene, Surface, Texture

CASES_DIR = Path(__file__).resolve().parents[2] / "cases"


def v(*xs) -> np.ndarray:
    return np.array(xs, dtype=np.float64)


@lru_cache(maxsize=1)
def shipped_cases() -> tuple:
    """Every case in ``cases/``, loaded once per test session."""
    return tuple(load_cases(CASES_DIR))


def resized(scene: Scene, width: int, height: int | None = None) -> Scene:
    """The same scene rendered at another resolution."""
    return replace(scene, camera=replace(scene.camera, width=width, height=height or width))


def make_scene(
    surface: str = "sphere",
    shading: str = "phong",
    light: Light | None = None,
    material: Material | None = None,
    world: np.ndarray | None = None,
    texture: Texture | None = None,
    pixels: int = 32,
    eye=(0.3, 0.8, 3.2),
    **surface_args,
) -> Scene:
    """A plane or sphere under a point light, seen from ``eye``, at ``pixels x pixels``; ``surface_args`` go to Surface."""
    camera = Camera(v(*eye), v(0, 0, 0), v(0, 1, 0), 45.0, pixels, pixels, 0.1, 100.0)
    light = light or Light("point", v(0.3, 0.3, 0.3), v(0.8, 0.8, 0.8), v(0.9, 0.9, 0.9), position=v(2.0, 2.5, 3.0))
    material = material or Material(v(0.2, 0.1, 0.1), v(0.6, 0.5, 0.4), v(0.5, 0.5, 0.5), 20.0)
    kw = {"size": (2.0, 2.0), "subdivisions": 2} if surface == "plane" else {"slices": 32, "stacks": 16}
    kw.update(surface_args)
    return Scene(camera, Surface(surface, **kw), np.eye(4) if world is None else world, material, light,
                 texture or Texture(None), shading)  # fmt: skip


def directional(direction, La=(0.3, 0.3, 0.3), Ld=(0.8, 0.8, 0.8), Ls=(0.9, 0.9, 0.9)) -> Light:
    return Light("directional", v(*La), v(*Ld), v(*Ls), direction=np.asarray(direction, dtype=np.float64))


def point(position, La=(0.3, 0.3, 0.3), Ld=(0.8, 0.8, 0.8), Ls=(0.9, 0.9, 0.9)) -> Light:
    return Light("point", v(*La), v(*Ld), v(*Ls), position=np.asarray(position, dtype=np.float64))


def rotation_matrix(axis, degrees) -> np.ndarray:
    """The 3x3 rotation of :func:`reference_impl.geometry.rotation`."""
    return geometry.rotation(axis, degrees)[:3, :3]


# --- hypothesis strategies ----------------------------------------------------------------

unit = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda t: 0.1 < np.linalg.norm(t)).map(lambda t: np.array(t) / np.linalg.norm(t))
coord = st.floats(-3, 3)
colour = st.tuples(*[st.floats(0, 1)] * 3).map(np.array)
exponent = st.one_of(st.floats(0.5, 200), st.integers(1, 1000).map(float))


@st.composite
def shading_points(draw, n=16):
    """N random points with unit normals, an eye, a light of either kind, and a material."""
    p = np.array(draw(st.lists(st.tuples(coord, coord, coord), min_size=n, max_size=n)))
    normal = np.array([draw(unit) for _ in range(n)])
    eye = np.array(draw(st.tuples(coord, coord, coord)))
    if draw(st.booleans()):
        light = point(draw(st.tuples(coord, coord, coord)))
    else:
        light = directional(draw(unit))
    material = Material(draw(colour), draw(colour), draw(colour), draw(exponent))
    away = [eye] + ([light.position] if light.kind == "point" else [])
    assume(all(np.linalg.norm(p - q, axis=1).min() > 1e-3 for q in away))  # toLight and toEye are defined
    return p, normal, eye, light, material
