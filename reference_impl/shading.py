"""Shading modes: what is interpolated, and where the lighting model is evaluated (SPEC §2).

- ``phong``: position, normal and uv are interpolated to the pixel centre, the normal
  is re-normalised, the model is evaluated per pixel;
- ``gouraud``: the model is evaluated per vertex, the lighting is interpolated, the
  texture is sampled per pixel and multiplies it;
- ``flat``: one lighting value per triangle, from its provoking (last) vertex, of the
  unwelded mesh whose vertex normals are face normals.

Each function returns the colour together with its tolerance (see
:mod:`reference_impl.tolerance`), because the error model needs the intermediate
values of the evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import texture as tex
from .geometry import Mesh, normal_matrix
from .lighting import LightingTerms, TermPlan, evaluate_lighting
from .scene import Scene, Texture
from .tolerance import ABS_FLOOR, EPS_DIR, EPS_NDL, TEX_WEIGHT_ERR, TEXEL_BAND, U, lighting_tolerance


@dataclass(frozen=True)
class VertexOutputs:
    """What the lab's vertex shader passes on, in world space (GLSL names)."""

    vs_out_pos: np.ndarray  # (V, 3) (world * vec4(vs_in_pos, 1)).xyz
    vs_out_norm: np.ndarray  # (V, 3) (worldIT * vec4(vs_in_norm, 0)).xyz, not normalised
    vs_out_tex: np.ndarray  # (V, 2)
    triangles: np.ndarray  # (T, 3)


def vertex_shader(mesh: Mesh, world: np.ndarray, dtype=np.float64) -> VertexOutputs:
    """The world-space position and normal of every vertex (``w = 0`` for normals)."""
    world = np.asarray(world, dtype=dtype)
    world_it = np.asarray(normal_matrix(np.asarray(world, np.float64)), dtype=dtype)
    p = np.asarray(mesh.positions, dtype=dtype)
    n = np.asarray(mesh.normals, dtype=dtype)
    pos = p @ world[:3, :3].T + world[:3, 3]
    norm = n @ world_it[:3, :3].T
    return VertexOutputs(pos, norm, np.asarray(mesh.uvs, dtype=dtype), mesh.triangles)


@dataclass
class Shaded:
    """Colours of N fragments with their tolerance and the decisions that are ambiguous."""

    colour: np.ndarray  # (N, 3)
    tolerance: np.ndarray  # (N, 3)
    guard_ambiguous: np.ndarray  # (N,) bool: ndl > 0 undecidable and it matters
    texel_ambiguous: np.ndarray  # (N,) bool: nearest texel undecidable and it matters


def _normalize(v):
    return v / np.sqrt(np.sum(v * v, axis=-1, keepdims=True))


def apply_texture(scene: Scene, plan: TermPlan, uv, lighting, lighting_tol, dtype) -> tuple:
    """``colour = L * texture(uv).rgb`` and its tolerance (items 6 of the error model)."""
    n = len(lighting)
    texel_ambiguous = np.zeros(n, dtype=bool)
    if not plan.texture:
        colour = lighting
        tol = lighting_tol + np.abs(colour) * 2 * U + ABS_FLOOR
        return colour, tol, texel_ambiguous
    texture = scene.texture
    if texture.is_white:  # a plan that samples anyway (FULL_PLAN): one white texel
        texture = Texture(np.ones((1, 1, 3)), texture.filter, texture.wrap)
    uv64 = np.asarray(uv, dtype=np.float64)
    texel = tex.sample(texture, uv64).astype(dtype)
    colour = lighting * texel
    tol = lighting_tol * np.abs(texel) + np.abs(colour) * 2 * U + ABS_FLOOR
    if texture.filter == "linear":
        size = max(texture.texels.shape[:2])
        weight_err = TEX_WEIGHT_ERR + EPS_DIR * size  # filter weights + uv interpolation
        tol = tol + np.abs(lighting) * tex.linear_footprint_range(texture, uv64) * weight_err
    else:
        texel_ambiguous = tex.nearest_boundary_ambiguous(texture, uv64, TEXEL_BAND)
    return colour, tol, texel_ambiguous


def fragment_shader(scene: Scene, position, normal, uv, plan: TermPlan, dtype=np.float64) -> Shaded:
    """The Phong fragment shader at N points: ``normal`` is the interpolated, *unnormalised* normal."""
    terms = evaluate_lighting(
        position, _normalize(normal), scene.camera.eye, scene.light, scene.material, plan, dtype, EPS_NDL
    )
    tol, guard, guard_spec = lighting_tolerance(terms, scene.material, scene.light)
    colour, tol, texel_amb = apply_texture(scene, plan, uv, terms.total, tol, dtype)
    # An ambiguous guard only matters where the possible highlight exceeds the tolerance.
    guard &= np.any(guard_spec > tol, axis=-1)
    return Shaded(colour, tol, guard, texel_amb)


@dataclass
class VertexLighting:
    """The model evaluated at every vertex (Gouraud and flat shading)."""

    terms: LightingTerms
    total: np.ndarray  # (V, 3)
    tolerance: np.ndarray  # (V, 3), the legal range of an undecided guard included


def vertex_lighting(scene: Scene, vo: VertexOutputs, plan: TermPlan, dtype=np.float64) -> VertexLighting:
    terms = evaluate_lighting(
        vo.vs_out_pos, _normalize(vo.vs_out_norm), scene.camera.eye, scene.light, scene.material, plan, dtype, EPS_NDL
    )
    tol, _, guard_spec = lighting_tolerance(terms, scene.material, scene.light)
    return VertexLighting(terms, terms.total, tol + guard_spec)


def shade_fragments(
    scene: Scene, vo: VertexOutputs, tri, bary, plan: TermPlan, dtype=np.float64, vl: VertexLighting | None = None
) -> Shaded:
    """Shade fragments given by triangle id and perspective-correct barycentrics.

    ``vl`` may carry the per-vertex lighting already computed for this mesh.
    """
    bary = np.asarray(bary, dtype=dtype)
    corners = vo.triangles[tri]  # (N, 3)

    def interpolate(attr):
        a = attr[corners]  # (N, 3, k)
        return np.einsum("nj,njk->nk", bary, a)

    uv = interpolate(vo.vs_out_tex) if plan.texture else None
    if scene.shading == "phong":
        return fragment_shader(scene, interpolate(vo.vs_out_pos), interpolate(vo.vs_out_norm), uv, plan, dtype)
    vl = vl or vertex_lighting(scene, vo, plan, dtype)
    n = len(tri)
    if scene.shading == "gouraud":
        lighting = interpolate(vl.total)
        v_tol = np.einsum("nj,njk->nk", bary.astype(np.float64), vl.tolerance[corners])
        v_max = np.abs(vl.total[corners]).max(axis=1)
        lighting_tol = v_tol + EPS_DIR * v_max  # interpolation weights' error
    else:  # flat: the provoking vertex decides the whole triangle
        prov = corners[:, 2]
        lighting = vl.total[prov]
        lighting_tol = vl.tolerance[prov]
    colour, tol, texel_amb = apply_texture(scene, plan, uv, lighting, lighting_tol, dtype)
    return Shaded(colour, tol, np.zeros(n, dtype=bool), texel_amb)
