"""Shading modes: what is interpolated, and where the lighting model is evaluated (SPEC §2).

- ``phong``: position, normal and uv are interpolated to the pixel centre, the normal
  is re-normalised, the model is evaluated per pixel;
- ``gouraud``: the model is evaluated per vertex, the lighting is interpolated, the
  texture is sampled per pixel and multiplies it;
- ``flat``: one lighting value per triangle, from its provoking (last) vertex, of the
  unwelded mesh whose vertex normals are face normals.

The shaders (:func:`fragment_shader`, :func:`shade_fragments`, :func:`vertex_lighting`) return
the colour or the lighting together with its tolerance (see :mod:`reference_impl.tolerance`),
because the error model needs the intermediate values of the evaluation. The other functions
are their steps (:func:`vertex_shader`, :func:`interpolate`, :func:`apply_texture`) and the
error bounds of their inputs (:func:`position_rounding`, :func:`direction_error`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import texture as tex
from .geometry import Mesh, normal_matrix
from .lighting import LightingTerms, Offsets, TermPlan, dot, evaluate_lighting, normalize, take_rows
from .scene import Scene, Texture
from .tolerance import (
    ABS_FLOOR,
    EPS_DIR,
    EPS_NDL,
    TEX_WEIGHT_ERR,
    TEXEL_BAND,
    U,
    lighting_tolerance,
    lighting_tolerance_parts,
)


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
    light_undefined: np.ndarray  # (N,) bool: the light vector has no direction (a point light at the surface)


def apply_texture(scene: Scene, plan: TermPlan, uv, lighting, lighting_tol, dtype, uv_err=None, magnitude=None
                  ) -> tuple:  # fmt: skip
    """``colour = L * texture(uv).rgb`` and its tolerance (items 6 of the error model).

    ``uv_err`` (N,): the relative error of ``uv`` beyond ``EPS_DIR`` (items 7c, 7d). ``magnitude``, where the
    caller has it: ``np.abs(lighting)``.
    """
    n = len(lighting)
    texel_ambiguous = np.zeros(n, dtype=bool)
    if not plan.texture:
        colour = lighting
        tol = np.abs(colour) if magnitude is None else np.multiply(magnitude, 2 * U)
        if magnitude is None:
            tol *= 2 * U
        tol += lighting_tol
        tol += ABS_FLOOR
        return colour, tol, texel_ambiguous
    texture = scene.texture
    if texture.is_white:  # a plan that samples anyway (FULL_PLAN): one white texel
        texture = Texture(np.ones((1, 1, 3)), texture.filter, texture.wrap)
    uv64 = np.asarray(uv, dtype=np.float64)
    texel = tex.sample(texture, uv64).astype(dtype)
    colour = lighting * texel
    tol = lighting_tol * np.abs(texel) + np.abs(colour) * 2 * U + ABS_FLOOR
    size = max(texture.texels.shape[:2])
    # uv off by EPS_DIR (+ uv_err) relative to its size: that many texels. Relative, so a repeated texture
    # at uv = 1e4 is 1e4 times less sure of its texel than one at uv <= 1 (a reviewer's tiled floor failed).
    uv_texels = (EPS_DIR + (0.0 if uv_err is None else uv_err)) * size * np.maximum(np.abs(uv64).max(axis=1), 1.0)
    if texture.filter == "linear":
        weight_err = TEX_WEIGHT_ERR + uv_texels  # filter weights + uv interpolation
        footprint = tex.linear_footprint_range(texture, uv64, TEXEL_BAND + uv_texels)  # uv off by up to that
        tol = tol + np.abs(lighting) * (footprint * np.asarray(weight_err)[..., None])
    else:
        texel_ambiguous = tex.nearest_boundary_ambiguous(texture, uv64, TEXEL_BAND + uv_texels)
    return colour, tol, texel_ambiguous


def position_rounding(scene: Scene, magnitude) -> np.ndarray:
    """Absolute error, in world units, of a world-space position a GPU computes in float32 (error model item 1).

    .. math:: \\delta p \\le 7u\\,(|v| + 2|t|)

    ``v = M x + t`` is a sum of four products per component, each rounded: ``4u`` times
    ``sum_j |M_ij x_j| + |t_i|``, which is at most ``sqrt(3) (|v| + 2|t|)`` (``|M x| <= |v| + |t|``).
    ``magnitude`` is ``|v|`` of what the position is made from: the point itself where a ray
    caster finds it on the sphere, the largest ``|v_j|`` of the triangle's corners where it is a
    weighted sum of them (an interpolated ``p``, or Mitsuba's ``b0 v0 + b1 v1 + b2 v2``), the
    plane's largest corner on the analytic plane (a caster may map the hit back from its uv):
    the rounding is absolute, so a 2000-unit floor carries that of corners 1000 units away
    right next to the eye.
    It grows with the position's magnitude, not with the distances the unit vectors are
    formed over, so it is not part of :data:`EPS_DIR`: a scene far from the origin turns
    ``l`` and ``e`` by it over ``|q - p|`` and ``|eye - p|`` (a reviewer's sphere at x = 2000).
    """
    return 7 * U * (np.asarray(magnitude, dtype=np.float64) + 2 * np.linalg.norm(scene.world[:3, 3]))


def direction_error(scene: Scene, position, normal_err, position_err, magnitude=None) -> tuple[np.ndarray, np.ndarray]:
    """Error bound of the unit vectors ``l``, ``e`` and ``n`` at N points, and where ``l`` has no direction.

    ``normal_err`` (N,) bounds the direction error of ``n`` and ``position_err`` (N,)
    that of ``p`` in world units, beyond what :data:`EPS_DIR` covers (items 7c, 7d); the
    rounding of ``p`` itself (:func:`position_rounding` of ``magnitude``, default ``|p|``) and of the eye's and the light's
    float32 coordinates add to it. ``l = normalize(q - p)`` and ``e = normalize(eye - p)``
    then turn by that over ``|q - p|`` and ``|eye - p|``. One bound for the three.

    Returns
    -------
    eps_dir : (N,) ndarray
        ``EPS_DIR`` plus the largest of the three, at most 2.
    light_undefined : (N,) bool ndarray
        A point light within rounding of ``p`` (its term reaches 2): ``normalize(q - p)``
        may point anywhere, or be NaN (GLSL leaves ``normalize(0)`` undefined).
    """
    eps_dir, light_undefined, _ = direction_error_and_offsets(scene, position, normal_err, position_err, magnitude)
    return eps_dir, light_undefined


def direction_error_and_offsets(scene: Scene, position, normal_err, position_err, magnitude=None):
    """:func:`direction_error`, and the :class:`~reference_impl.lighting.Offsets` ``eye - p`` and ``q - p`` with
    their lengths that it computed on the way, which :func:`~reference_impl.lighting.evaluate_lighting` reuses
    in float64 (the same operations on the same values: the same bits)."""
    p = np.asarray(position, dtype=np.float64)
    off = position_err + position_rounding(scene, np.sqrt(dot(p, p)) if magnitude is None else magnitude)
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    to_eye = eye - p
    eye_length = np.sqrt(dot(to_eye, to_eye))
    to_light = light_length = None
    with np.errstate(divide="ignore", invalid="ignore"):  # a point at the eye or the light: bounded below
        worst = np.fmax(normal_err, (off + U * np.linalg.norm(eye)) / eye_length)
        light_undefined = np.zeros(len(p), dtype=bool)
        if scene.light.kind == "point":
            q = np.asarray(scene.light.position, dtype=np.float64)
            to_light = q - p
            light_length = np.sqrt(dot(to_light, to_light))
            light_err = (off + U * np.linalg.norm(q)) / light_length
            light_undefined = ~(light_err < 2.0)  # nan (0 / 0) too
            np.fmax(worst, light_err, out=worst)
    # unit vectors are never further apart than 2 (fmin, fmax: nan ignored)
    return EPS_DIR + np.fmin(worst, 2.0), light_undefined, Offsets(to_eye, eye_length, to_light, light_length)


def fragment_shader(scene: Scene, position, normal, uv, plan: TermPlan, dtype=np.float64, eps_dir=None,
                    uv_err=None, light_undefined=None, offsets: Offsets | None = None) -> Shaded:  # fmt: skip
    """The Phong fragment shader at N points: ``normal`` is the interpolated, *unnormalised* normal.

    ``eps_dir`` (N,) bounds the error of the unit vectors and ``light_undefined`` (N,)
    says where ``l`` has none (:func:`direction_error`; default :data:`EPS_DIR`, nowhere);
    ``uv_err`` (N,) is the relative error of ``uv`` beyond ``EPS_DIR`` (default 0).
    ``offsets``: ``eye - p`` and ``q - p`` of these points, as :func:`direction_error_and_offsets` computed them.
    """
    guard_band = EPS_NDL if eps_dir is None else _guard_band(eps_dir)
    terms = evaluate_lighting(
        position, normalize(normal), scene.camera.eye, scene.light, scene.material, plan, dtype, guard_band, offsets
    )
    magnitude = np.abs(terms.total)  # for both tolerances: the lighting's and, untextured, the colour's
    tol, guard, g, guard_spec = lighting_tolerance_parts(terms, scene.material, scene.light, eps_dir, magnitude)
    colour, tol, texel_amb = apply_texture(scene, plan, uv, terms.total, tol, dtype, uv_err, magnitude)
    # An ambiguous guard only matters where the possible highlight exceeds the tolerance.
    guard[g] = np.any(guard_spec > tol[g], axis=-1)
    undefined = np.zeros(len(colour), dtype=bool) if light_undefined is None else light_undefined
    return Shaded(colour, tol, guard, texel_amb, undefined)


@dataclass
class VertexLighting:
    """The model evaluated at every vertex (Gouraud and flat shading)."""

    terms: LightingTerms
    total: np.ndarray  # (V, 3)
    tolerance: np.ndarray  # (V, 3), the legal range of an undecided guard included
    light_undefined: np.ndarray  # (V,) bool: a point light within rounding of the vertex


def vertex_lighting(scene: Scene, vo: VertexOutputs, plan: TermPlan, dtype=np.float64) -> VertexLighting:
    zero = np.zeros(len(vo.vs_out_pos))
    eps_dir, undefined = direction_error(scene, vo.vs_out_pos, zero, zero)
    terms = evaluate_lighting(vo.vs_out_pos, normalize(vo.vs_out_norm), scene.camera.eye, scene.light, scene.material,
                              plan, dtype, _guard_band(eps_dir))  # fmt: skip
    tol, _, guard_spec = lighting_tolerance(terms, scene.material, scene.light, eps_dir)
    return VertexLighting(terms, terms.total, tol + guard_spec, undefined)


def _guard_band(eps_dir) -> float:
    """``EPS_NDL`` of the largest direction bound: where ``dot(e, r)`` is needed although ``ndl <= 0``."""
    return 2 * float(np.max(eps_dir, initial=EPS_DIR)) + 3 * U


def interpolate(attr: np.ndarray, corners: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """``sum_j bary[:, j] * attr[corners[j]]``: a vertex attribute at N fragments.

    Parameters
    ----------
    attr : (V, k) ndarray
        One row per vertex.
    corners : (3, N) ndarray
        The vertex ids of each fragment's triangle, one row per corner.
    bary : (N, 3) ndarray
        Perspective-correct barycentric weights.

    Returns
    -------
    (N, k) ndarray, stored channel by channel (see :mod:`reference_impl.lighting`).
    """
    b0, b1, b2 = bary.T
    out = np.empty((attr.shape[1], corners.shape[1]), dtype=np.result_type(attr, bary))
    for k, component in enumerate(attr.T):
        out[k] = b0 * component[corners[0]] + b1 * component[corners[1]] + b2 * component[corners[2]]
    return out.T


def shade_fragments(
    scene: Scene, vo: VertexOutputs, tri, bary, plan: TermPlan, dtype=np.float64, vl: VertexLighting | None = None,
    interp_err=None, setup_err=None, vertex_w=None, bary_err=None,
) -> Shaded:
    """Shade fragments given by triangle id and perspective-correct barycentrics.

    ``vl`` may carry the per-vertex lighting already computed for this mesh.
    ``interp_err`` (N,) is the relative error of interpolation beyond ``EPS_DIR``
    (:func:`reference_impl.tolerance.interpolation_error`); default 0. ``setup_err``
    (N,) is that of a thin triangle's plane set-up, relative to the range of ``a/w``
    (:func:`reference_impl.tolerance.setup_error`), with ``vertex_w`` (V,) the clip
    ``w`` of every vertex; default none. ``bary_err`` (N,) bounds each barycentric's
    absolute error (item 8b: a renderer in float32 world coordinates); with the weights
    still summing to 1, an attribute is off by ``1.5 bary_err`` times its range over the
    triangle's corners; default none.
    """
    interp_err = np.zeros(len(tri)) if interp_err is None else interp_err
    bary = np.asarray(bary, dtype=dtype)
    corners = np.take(vo.triangles.T, tri, axis=1)  # (3, N)
    uv = interpolate(vo.vs_out_tex, corners, bary) if plan.texture else None
    uv_err = interp_err
    if bary_err is not None and uv is not None:  # relative to max(|uv|, 1), as apply_texture takes it
        uv_err = interp_err + 1.5 * bary_err * _corner_spread(vo.vs_out_tex, corners) / np.maximum(
            np.abs(np.asarray(uv, dtype=np.float64)).max(axis=1), 1.0)
    if scene.shading == "phong":
        position = interpolate(vo.vs_out_pos, corners, bary)
        normal = interpolate(vo.vs_out_norm, corners, bary)
        size = np.sqrt(dot(vo.vs_out_pos, vo.vs_out_pos))  # |v_j| per vertex: the weighted sum's rounding is theirs
        magnitude = _corner_max(size, corners)
        position_err = interp_err * magnitude
        n64 = np.asarray(normal, dtype=np.float64)
        n_length = np.sqrt(dot(n64, n64))
        with np.errstate(divide="ignore", invalid="ignore"):
            # The interpolation's error is relative to the corners it weighs, |n_j|; normalize() divides it by |n|,
            # which is far shorter where the corners' normals diverge (a case reviewer's mesh with normals tilted
            # 85 degrees, a sphere squashed to 0.02: the lab's shaders failed at 6x the tolerance).
            lengths = np.sqrt(dot(vo.vs_out_norm, vo.vs_out_norm))
            weighed = sum(np.abs(b) * lengths[c] for b, c in zip(np.asarray(bary, dtype=np.float64).T, corners))
            # at least 1: a fragment just outside its triangle (an alternative's) weighs its corners by |b| > 1
            stretch = np.maximum(_corner_max(lengths, corners), weighed) / n_length
            normal_err = (EPS_DIR + interp_err) * stretch - EPS_DIR
            if setup_err is not None:  # item 7e: w |range_j((n_j - n) / w_j)| / |n|; n's own part is left to 7c
                w = vertex_w[corners]
                spread = _range_of_three(*((take_rows(vo.vs_out_norm, c) - n64) / wc[:, None]
                                           for c, wc in zip(corners, w)))  # fmt: skip
                w_pixel = np.einsum("ni,in->n", bary, w)
                normal_err = normal_err + setup_err * w_pixel * np.sqrt(np.sum(spread * spread, axis=1)) / n_length
            if bary_err is not None:
                normal_err = normal_err + 1.5 * bary_err * _corner_spread(vo.vs_out_norm, corners) / n_length
        # no direction at all, or a bound that is not finite: direction_error caps it at 2 (its fmax would drop NaN)
        normal_err = np.where((n_length > 0) & ~np.isnan(normal_err), normal_err, np.inf)
        if bary_err is not None:
            position_err = position_err + 1.5 * bary_err * _corner_spread(vo.vs_out_pos, corners)
        eps_dir, undefined, offsets = direction_error_and_offsets(scene, position, normal_err, position_err, magnitude)
        return fragment_shader(scene, position, normal, uv, plan, dtype, eps_dir, uv_err, undefined, offsets)
    vl = vl or vertex_lighting(scene, vo, plan, dtype)
    n = len(tri)
    if scene.shading == "gouraud":
        lighting = interpolate(vl.total, corners, bary)
        # |b|: an alternative's pixel may lie just outside its triangle, and a tolerance must not come out negative
        v_tol = interpolate(vl.tolerance, corners, np.abs(bary.astype(np.float64)))
        v_max = np.maximum(np.maximum(np.abs(take_rows(vl.total, corners[0])), np.abs(take_rows(vl.total, corners[1]))),
                           np.abs(take_rows(vl.total, corners[2])))  # fmt: skip
        lighting_tol = v_tol + (EPS_DIR + interp_err)[:, None] * v_max  # interpolation weights' error
        if setup_err is not None:  # item 7e: w * range_i(C_i / w_i) times the set-up error
            w = vertex_w[corners]  # (3, N)
            spread = _range_of_three(*(take_rows(vl.total, c) / wc[:, None] for c, wc in zip(corners, w)))
            w_pixel = np.einsum("ni,in->n", bary, w)  # w is affine in the position: exact
            lighting_tol = lighting_tol + (setup_err * w_pixel)[:, None] * spread
        if bary_err is not None:  # item 8b
            lighting_tol = lighting_tol + (1.5 * bary_err)[:, None] * _corner_range(vl.total, corners)
        # a corner without a light direction colours every fragment it weighs in
        undefined = np.any(vl.light_undefined[corners] & (bary.T != 0), axis=0)
    else:  # flat: the provoking vertex decides the whole triangle
        prov = corners[2]
        lighting = take_rows(vl.total, prov)
        lighting_tol = take_rows(vl.tolerance, prov)
        undefined = vl.light_undefined[prov]
    colour, tol, texel_amb = apply_texture(scene, plan, uv, lighting, lighting_tol, dtype, uv_err)
    return Shaded(colour, tol, np.zeros(n, dtype=bool), texel_amb, undefined)


def _corner_max(per_vertex: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """``max_j v_j`` over each fragment's three corners of a (V,) value, (N,)."""
    return np.maximum(np.maximum(per_vertex[corners[0]], per_vertex[corners[1]]), per_vertex[corners[2]])


def _range_of_three(a0: np.ndarray, a1: np.ndarray, a2: np.ndarray) -> np.ndarray:
    """``max_j a_j - min_j a_j`` elementwise (``np.ptp`` of their stacked copy cost 22 ms a call on the sphere at
    512: the copy)."""
    spread = np.maximum(np.maximum(a0, a1), a2)
    spread -= np.minimum(np.minimum(a0, a1), a2)
    return spread


def _corner_range(attr: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """``max_j a_j - min_j a_j`` per component over each fragment's three corners, (N, k)."""
    return _range_of_three(*(take_rows(attr, c) for c in corners))


def _corner_spread(attr: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """``|max_j a_j - min_j a_j|_2`` over each fragment's three corners (the componentwise range's length), (N,)."""
    return np.sqrt(np.sum(np.asarray(_corner_range(attr, corners), dtype=np.float64) ** 2, axis=1))
