r"""The error model: how far a correct float32 GPU may legally be from the float64 truth.

A pixel conforms when every channel satisfies ``|rendered - expected| <= tolerance``
(SPEC §5). The tolerance is built term by term from the steps a shader performs,
not from one hand-tuned constant. Where a legal implementation may take a different
*decision* (which triangle covers a pixel, which texel is nearest, whether ``ndl > 0``),
no tolerance is meaningful: the pixel is don't-care and carries a reason.

Notation: :math:`u = 2^{-24}` is the unit roundoff of float32; ``+ - *`` are
correctly rounded in GLSL (relative error ``u``).

1. **Directions.** A GPU forms ``l``, ``e`` and ``n`` from float32 positions and
   normals that went through float32 4x4 transforms (``~4u |M| |v|`` each) and were
   interpolated with float32 plane equations (their error on triangles seen edge-on
   is item 7c). ``normalize`` adds ``inversesqrt`` (2 ULP) and a product. We bound
   the error of each unit vector by :data:`EPS_DIR` ``= 2^{-18}`` (64 ULP; measured
   llvmpipe errors away from outlines are 10-50 times smaller: see
   ``docs/error-model.md``), plus item 7c where the inputs are interpolated, plus the
   rounding of the positions themselves, which is absolute, not relative to the
   vectors formed from them: ``7u (|v| + 2|t|) + u |q|`` over ``|q - p|`` for ``l``,
   ``|v|`` the magnitude of what ``p`` is made from (the hit itself, or the largest
   corner of the triangle or plane it is a weighted sum of:
   :func:`reference_impl.shading.position_rounding`), the same with the eye for ``e``.
   Where that reaches 2 the light lies on the surface and ``l`` has no direction
   (``normalize(0)`` is undefined): don't-care, reason ``light-at-surface``.
2. **Diffuse.** ``ndl = dot(l, n)``: ``|δndl| <= |δl| + |δn| + 3u`` ``= 2 EPS_DIR + 3u``
   (:data:`EPS_NDL`). ``clamp`` is 1-Lipschitz, so ``|δdi| <= EPS_NDL`` (and 0 where
   ``ndl <= -EPS_NDL``: every implementation clamps to exactly 0 there).
3. **Reflection.** ``r = reflect(-l, n) = 2 ndl n - l``:
   ``|δr| <= 2|δndl| + 2|δn| + |δl| + 4u = 7 EPS_DIR + O(u)``; ``x = dot(e, r)``:
   ``|δx| <= |δe| + |δr| + 3u`` = :data:`EPS_EDOTR` ``= 8 EPS_DIR + 8u``.
4. **Specular power.** ``si = pow(clamp(x, 0, 1), s)``. Input error propagates
   exactly through the monotone map ``f(x) = clamp(x,0,1)^s``:
   ``δsi_in = max(f(x + δx) - f(x), f(x) - f(x - δx))`` (this covers ``s < 1``
   where ``f'`` is unbounded at 0). GLSL defines ``pow(x, y) = exp2(y log2 x)``:
   ``log2`` has absolute error ``< 2^{-21}`` on [0.5, 2] and 3 ULP elsewhere,
   ``exp2`` has ``(3 + 2|t|)`` ULP (KhronosGroup/GLSL ``chapters/variables.adoc``,
   precision table). With ``t = s log2 x``:
   ``δsi_pow / si <= ln2 (s δlog2 + |t| u) + (3 + 2|t|) 2^{-23}``.
5. **Ambiguous guard.** Where ``|ndl| <= EPS_NDL`` an implementation may or may not
   take the ``ndl > 0`` branch: when the highlight there exceeds the tolerance the
   pixel is don't-care (reason ``ndl-guard``); in Gouraud and flat shading the
   vertex's possible highlight is added to the tolerance instead (it is a range of
   legal vertex colours, weighted by the vertex's barycentric weight).
6. **Sum and texture.** ``L = ambient + diffuse + specular``, each product and sum
   adds ``u`` relative (``4u |L|`` in all). The texture multiplies ``L``: ``2u|colour|``.
   Linear filtering may use reduced-precision weights: the GL spec leaves sub-texel
   precision to the implementation and common GPUs use 8 bits, truncated or rounded, so each
   of the two fractions may be off by up to ``2^{-8}`` and a lookup by
   :data:`TEX_WEIGHT_ERR` ``= 2^{-7}`` times the 2x2 footprint's range
   (llvmpipe on RGBA32F measures 4e-6, far inside), taken over the lookups within
   :data:`TEXEL_BAND` of ``uv``: one just across a texel-centre line blends the
   next texel in (a stress run found it, at a clamped edge of a 2-texel checker). Under ``nearest``, a lookup within
   :data:`TEXEL_BAND` ``= 2^{-8}`` texel of a texel boundary may land on either side:
   don't-care (reason ``texel-boundary``) where the texels differ. Both bands and the
   weights' error grow by the error of ``uv`` itself in texels,
   ``EPS_DIR * size * max(|uv|, 1)``: relative to ``uv``, so a texture repeated ten
   thousand times (uv up to 1e4) is that much less sure of its texel.
7. **Interpolated colours** (Gouraud): the weights' relative error :data:`EPS_DIR`
   (plus item 7c) times the largest vertex colour, plus the weighted vertex tolerances.
7b. **Sample position.** A GPU interpolates every varying from float32 plane
   equations set up from float32 window positions; on thin triangles seen edge-on
   (near a silhouette) a small error in those becomes a large error in the weights.
   Its effect is that of evaluating the pixel at a position off by up to
   :data:`SAMPLE_POSITION_ERR` ``= 2^{-12}`` px, i.e. ``2^{-12} |grad C|``. The
   gradient is estimated on the expected image with one-sided differences, the
   smaller side, so a discontinuity (an outline, a texel edge) does not count.
   Measured on llvmpipe: errors up to 6e-5 px equivalent (``docs/error-model.md``).
7c. **Interpolation on triangles seen edge-on.** The planes of ``a/w`` and ``1/w``
   are evaluated from a reference point anywhere in the viewport (llvmpipe: the
   window origin), so even a constant ``a`` comes out off by
   :func:`interpolation_error` ``= 4u max(W, H) rho`` relative, with
   ``rho = |grad(1/w)|_1 / (1/w)`` per pixel from the rasteriser: ~0.003 on a sphere
   seen face-on, up to 4 next to its outline. It widens the direction bound of
   interpolated inputs (``n`` by it, ``l`` and ``e`` by it times ``|p| / |q - p|``),
   the weights' error of Gouraud colours, and the texel position of interpolated
   ``uv``. Found by a stress run of random cases where llvmpipe interpolated a
   constant Gouraud colour 2.4 ``EPS_DIR`` off; an emulation of llvmpipe's float32
   planes on the shipped tessellations from random views stays within 0.4 of it.
7d. **Ray casting a sphere** (the ``analytic`` expectation, for backends that render
   the ideal surface in float32): the hit point is ill-conditioned next to the
   outline. :func:`ray_cast_normal_error` bounds the normal's extra direction error
   from the half chord the ray cuts, the ray's own rounding (eye, camera, transform
   into the instance) and what a scale does to the ray's direction in object space;
   through a non-uniform scale it grows by the condition number of ``world``, and the
   hit's position error turns ``l`` and ``e``. Checked against Mitsuba's own normals
   at pixel centres (an ``aov`` render), not only through colours.
7e. **Plane set-up on thin triangles.** A GPU sets up the plane of each interpolated
   ``a/w`` from float32 differences, e.g. ``dadx = (da01 dy20 - dy01 da20) / (2 area)``:
   on a sliver the two products are large and cancel, so the gradient is off by
   ``u (|da01| |dy20| + |dy01| |da20|) / |2 area| <= 2u range(a/w) L_max / |2 area|``,
   and the value at a pixel, at most ``L_max`` from the plane's vertex, by
   ``4u L_max / h_min`` times ``range(a/w)`` (the area's own cancellation adds as much
   again); the window positions themselves are rounded by about ``u max(W, H)``, which
   moves the plane by that over ``h_min``: :func:`setup_error` ``= 4u (L_max + max(W, H))
   / h_min``, from the rasteriser in window coordinates (``h_min = |2 area| / L_max``). It
   widens Gouraud colours by ``w * range_i(C_i / w_i)`` times it (found by a stress run on
   a disc of 1024 slivers, 0.044 px thin, where llvmpipe was 1.5e-5 off), and the Phong
   normal's direction by ``w |range_i((n_i - n) / w_i)| / |n|`` times it: the part common
   to the corners, ``n``, is left out, which is exact for the window positions' rounding
   and, for the set-up's cancellation, measured and not derived (on case 08 an emulation
   of llvmpipe stays within 0.13 of item 7c alone, where the whole range widened the
   tolerance 57 times). Positions and ``uv`` get none (``docs/error-model.md``). The clip
   ``w`` of each corner is taken at least ``near``: a vertex behind the near plane is no
   corner of the triangle the clipper hands on.
7f. **The clipper's slivers.** A triangle reaching beyond the viewport is clipped to it
   (llvmpipe does), and the clipped polygon drawn as a fan. Where the polygon has a short
   side (an edge passing a viewport corner) or a vertex next to a side, fan triangles are
   slivers the rasteriser never saw, whose plane set-up cancels as in 7e:
   :func:`clip_slivers` gives each one's interpolation error in pixels,
   ``2u c (L + D)``; past a pixel its pixels are don't-care (``clip-sliver``), below it the
   sample-position term (item 7b) of its pixels is scaled to it (a case reviewer's plane
   seen from above, its diagonal 0.0085 px from two corners, was interpolated 0.13 px off
   along it).
8. **Coverage.** Vertices are snapped to 1/256 pixel; float32 vertex transforms move
   window positions by ~1e-4 px, which can move a snapped vertex by one step. Pixel
   centres within :data:`EDGE_BAND` ``= 2^{-7}`` px (two steps) of an edge may be
   decided either way: don't-care (``silhouette`` against the background, ``edge``
   between triangles) wherever the two outcomes differ by more than the tolerance.
8b. **The rounding of the coordinates a renderer is handed.** Each renderer gets its
   geometry as float32 numbers in some frame, and their rounding moves every vertex: a
   point off by ``u R`` across the view ray at view depth ``w`` moves ``f u R / w`` px, and
   along it ``(max(W, H)/2) u R / w`` off the axis (:func:`projected_rounding`; ``f`` the
   focal length in pixels). ``R`` depends on the frame
   (:func:`reference_impl.expectation.coordinate_rounding`): a GPU is handed model-space
   vertices ``p`` and a float32 ``MVP``, ``R = 6 sigma |p| + 5 |t_eye|`` (across the ray
   ``t_eye``'s x and y, along it its z); a ray tracer is handed world-space vertices and
   the eye, ``R = |x| + |eye|`` (``Backend.world_coordinates``); a caster of the analytic
   surface takes the ray into object space, ``R = kappa (2 (|eye| + |t|) + |x|)``. Near the
   origin this is what items 7b and 8 stand for (measured on llvmpipe); far from it:

   - *The outline and the edges.* The band is ``max(EDGE_BAND, K / z_min + margin)``,
     ``z_min`` the nearest depth drawn (fragment or hit), margin ``2^-9`` (half a snapping
     step) for a GPU and ``max(2^-9, 4 u f)`` for a ray caster (its rays' directions and
     intersection test); a window depth may be off by ``u R_along / z_min`` more in a depth
     tie. On the shipped cases it is :data:`EDGE_BAND` (the rest is at most 0.57 of it).
     Cracks keep :data:`EDGE_BAND`: a shared vertex is rounded alike for its triangles.
   - *Inside the triangles.* A hit's barycentrics move as the pixel centre moved by
     ``K / w`` would: each is off by up to ``K / w max_i |grad b_i|``
     (:attr:`reference_impl.raster.Raster.bary_gradient`, capped at 1), and with the
     weights still summing to 1 an attribute by 1.5 times that times its range over the
     corners: the Gouraud colour, the normal (over its length), the position, ``uv``.
     Applied in world coordinates always, and for a GPU where its band exceeds
     :data:`EDGE_BAND`.
   - *The analytic surface's uv.* The caster's ray origin in object space is
     ``2u (|eye| + |t|) / sigma_min`` off (``RAY_ORIGIN_ROUNDING``: 6 in the worst case, 1.44
     measured by a float32 emulation), which moves the hit along the surface by that over
     ``|cos(theta)|``, and its uv by that over the plane's size (over ``pi r sin(pi v)`` on
     the sphere), capped at 1.
   - *An alternative triangle* (a pixel another legal rasteriser gives to another
     triangle) whose legal range reaches beyond twice the owner's tolerance makes the
     pixel don't-care; within it, the owner's tolerance is widened to cover it (a sliver
     next to a constant-coloured triangle, whose colour the barycentrics' error moves).

   Measured: a float32 emulation of ``MVP p`` on random cases with a model at x = 3000
   moves vertices by up to 0.24 of ``K / w``. GL failed 11 of 30 such cases (up to 144
   pixels), and Mitsuba 7 of 11 random Gouraud cases moved to x = 3000 (up to 10 times the
   tolerance) and spheres at x = 1000-10 000 on their outline; all pass with 8b. Not
   modelled: shaders that apply ``world`` and then ``view`` (an admissible way) round like
   world coordinates, which a GPU's ``R`` does not cover far from the origin.
9. A floor of :data:`ABS_FLOOR` ``= 2^{-20}`` covers the rounding of values near 0.

Both images are clamped to [0, 1] before comparison (SPEC §2), so the tolerance is
only needed below 1; it is reported unclamped.
"""

from __future__ import annotations

import math

import numpy as np

from .blocks import rows_per_block
from .lighting import clamped_power, rgb_scaled

U = 2.0**-24
EPS_DIR = 2.0**-18
EPS_NDL = 2 * EPS_DIR + 3 * U
EPS_EDOTR = 8 * EPS_DIR + 8 * U
TEX_WEIGHT_ERR = 2.0**-7  # two fractions, each cut to 8 bits (docs/error-model.md)
TEXEL_BAND = 2.0**-8
EDGE_BAND = 2.0**-7
ABS_FLOOR = 2.0**-20
SAMPLE_POSITION_ERR = 2.0**-12

# Don't-care reasons: code -> (name, what it means). Code 0 is "judged".
MASK_REASONS = {
    1: ("silhouette", "pixel centre within rounding of the object's outline: covered or not is legal either way"),
    2: ("edge", "pixel centre within rounding of an edge between triangles whose colours differ"),
    3: ("ndl-guard", "dot(l, n) within rounding of 0 where the ndl > 0 guard decides a visible highlight"),
    4: ("texel-boundary", "nearest-filter lookup within rounding of a boundary between different texels"),
    5: ("crack", ("pixel centre within rounding of an edge between two triangles, where a ray caster that is "
                  "not watertight may see the background through (ray-casting backends only)")),
    6: ("depth-tie", ("two surfaces within rounding of the same depth (coincident, intersecting, or front and back "
                      "next to an outline): either may be visible, and their colours differ")),
    7: ("light-at-surface", ("a point light within rounding of the surface point that lights the pixel: the light "
                             "vector normalize(q - p) has no direction (GLSL leaves normalize(0) undefined)")),
    8: ("clip-plane", ("the surface lies within rounding of the near or the far plane: clipped (or discarded by "
                       "the depth test against the cleared depth) or drawn is legal either way")),
    9: ("clip-sliver", ("in a sliver a clipper may cut from a triangle reaching beyond the viewport, whose float32 "
                        "interpolation may be more than a pixel off")),
    10: ("degenerate", ("a triangle of zero area before its corners are snapped, which snapping may give an area, "
                        "may cover the pixel: GL divides its interpolation by that zero area, so its colour is "
                        "undefined")),
}
MASK_CODES = {name: code for code, (name, _) in MASK_REASONS.items()}


def projected_rounding(reach: float, focal_px: float, half_size_px: float) -> float:
    """Item 8b: ``K = u (f + max(W, H) / 2) R``; a point rounded by ``u R`` at view depth ``w`` moves by up to ``K / w`` px.

    A displacement ``d`` across the view ray moves the image by ``f d / w``; along it, by
    ``|ndc| (W / 2) d / w`` off the axis, with ``|ndc| <= 1`` in view.

    Parameters
    ----------
    reach : float
        ``R``, in world units: the magnitude of the float32 coordinates the renderer is handed.
    focal_px : float
        ``f = H / (2 tan(fov_y / 2))``.
    half_size_px : float
        ``max(W, H) / 2``.
    """
    return U * (focal_px + half_size_px) * reach


def pow_relative_error(x: np.ndarray, s: float) -> np.ndarray:
    """Relative error bound of GLSL ``pow(x, s) = exp2(s * log2(x))`` for ``x`` in (0, 1].

    .. math:: \\frac{|\\delta|}{x^s} \\le \\ln 2\\,(s\\,\\epsilon_{\\log_2} + |t| u) + (3 + 2|t|)\\,2^{-23},
       \\quad t = s \\log_2 x

    with :math:`\\epsilon_{\\log_2} = 2^{-21}` on [0.5, 2], else :math:`3 \\cdot 2^{-23} |\\log_2 x|`
    (GLSL 4.60 §4.7.1, precision of built-ins).
    """
    x = np.clip(x, np.finfo(np.float64).tiny, 1.0)
    log2x = np.log2(x)
    t = np.abs(s * log2x)
    eps_log = np.where(x >= 0.5, 2.0**-21, 3 * 2.0**-23 * np.abs(log2x))
    return np.log(2.0) * (s * eps_log + t * U) + (3 + 2 * t) * 2.0**-23


def specular_factor_error(e_dot_r: np.ndarray, s: float, si: np.ndarray | None = None, eps_edotr=EPS_EDOTR) -> np.ndarray:
    """Bound of ``|δ si|`` for ``si = pow(clamp(x, 0, 1), s)`` (items 3-4 of the model).

    ``si``, when the caller has it (in float64), is ``pow(clamp(e_dot_r, 0, 1), s)``;
    ``eps_edotr`` bounds the error of ``e_dot_r`` (a constant, or one per value).
    """
    f = lambda x: clamped_power(x, s)
    if si is None:
        si = f(e_dot_r)
    propagated = np.maximum(f(e_dot_r + eps_edotr) - si, si - f(e_dot_r - eps_edotr))
    return propagated + si * pow_relative_error(e_dot_r, s)


def interpolation_error(inv_w_slope: np.ndarray, width: int, height: int) -> np.ndarray:
    """Relative error of a perspective-correct interpolated value, beyond :data:`EPS_DIR` (item 7c).

    .. math:: \\epsilon_{interp} = 4 u \\max(W, H) \\frac{|\\nabla (1/w)|_1}{1/w}

    A GPU evaluates the planes of ``a/w`` and ``1/w`` as ``f0 + fx x + fy y`` in float32
    from a reference point that may lie anywhere in the viewport (llvmpipe: the window
    origin), so ``|x|, |y| <= D = max(W, H)``. ``f0`` is the plane extrapolated there,
    ``|f0| <= |f| + D (|fx| + |fy|)``, so each plane's value carries
    ``u (|f| + 2 D |grad f|_1)``. For the part of ``a`` that is constant over the
    triangle, ``a/w`` has the slope of ``1/w``: ``a = (a/w) / (1/w)`` is off by
    ``2 u (1 + 2 D rho)`` relative, with ``rho = |grad(1/w)|_1 / (1/w)``; the constant
    part is within :data:`EPS_DIR`, the rest is this function. (The part of ``a`` that
    varies is the sample-position term, item 7b.) ``rho`` is small on a triangle seen
    face-on and large on one seen edge-on: up to 4 per pixel next to a sphere's outline.
    """
    # at most 1: a degenerate triangle must not make the tolerance infinite (and the pixel unjudged)
    return np.fmin(4 * U * max(width, height) * np.asarray(inv_w_slope, dtype=np.float64), 1.0)  # fmin: nan -> 1


def setup_error(aspect: np.ndarray) -> np.ndarray:
    """Error of an interpolated value, relative to the range of ``a/w`` over its triangle (item 7e).

    .. math:: \\epsilon_{setup} = 4 u \\frac{L_{max} + \\max(W, H)}{h_{min}}

    the plane set-up's cancellation (``L_max``) and the rounding of the window positions
    themselves (up to ``max(W, H)`` in magnitude), each over the triangle's least height.
    ``aspect = (L_max + max(W, H)) / h_min`` of the triangle in window coordinates
    (:attr:`reference_impl.raster.Raster.aspect`). Capped at 1, like
    :func:`interpolation_error`: a degenerate triangle must not make the tolerance infinite.
    """
    return np.fmin(4 * U * np.asarray(aspect, dtype=np.float64), 1.0)  # fmin: nan -> 1


def ray_cast_normal_error(half_chord: np.ndarray, eye_distance: float, radius: float, direction_scale=1.0,
                          cond: float = 1.0, origin_magnitude: float = 0.0) -> np.ndarray:  # fmt: skip
    """Direction error of the normal a float32 ray caster finds on a sphere, beyond :data:`EPS_DIR` (item 7d).

    .. math:: \\delta n \\le \\frac{u}{h} \\Big((7 + 6\\kappa)(|o| + r) + 2w + \\frac{6a^2 + 2a|o| + 2r^2}{r}\\Big)
       + \\frac{u\\,(|o| + a + r + 2w)}{r}, \\qquad a = |1 - s|\\,|o|

    in object space: ``|o|`` the eye's distance from the centre, ``h`` the half chord the
    ray cuts (0 on the outline), ``s`` the length a unit world-space direction has in
    object space (1 without scale), ``kappa`` the condition number of ``world``, and
    ``w = (|eye| + |t|) / sigma_min`` (``origin_magnitude``) the size in object units of the
    world coordinates the ray's origin is rounded in and moved by (``t`` the translation of
    ``world``): far from the origin, the eye's float32 coordinates and their difference from
    the centre are off by ``u w`` whatever ``|o|``. It follows
    Mitsuba 3's ``sphere`` (``ray_intersect_preliminary``), a robust caster: the ray origin
    is moved to the plane through the centre across the ray, the quadratic is solved
    from there, and (in its differentiable variants) the hit ``p = o + t d`` is not
    projected back onto the sphere.

    - **The ray line** lies off its exact place by ``delta_perp <= (7 + 6 kappa) u (|o| + r)``:
      the eye's rounding (1), the camera's direction (4; measured within 2), the moved
      origin (2), and the transform of origin and direction into object space (3 kappa
      each). That changes ``h^2 = r^2 - dist^2`` by up to ``2 r delta_perp``, so the hit
      moves along the ray by ``r delta_perp / h``, tangentially next to the outline, and
      turns the normal by ``delta_perp / h``.
    - **A scale**: with ``|d| = s`` the moved origin misses the foot of the perpendicular
      by ``a`` along the ray, so ``B = 2 o.d`` and ``C = |o|^2 - r^2`` are large and
      ``B^2 - 4AC = 4 s^2 h^2`` cancels. Rounding ``B^2`` and ``4AC``, the subtraction, and
      the errors ``B`` and ``C`` carry in (``4u s (|o| + a)`` and ``2u (a^2 + r^2)``) add up
      to ``u s^2 (48 a^2 + 16 a |o| + 16 r^2)``; the root moves by that over ``8 s^2 h``,
      which turns the normal by ``(6 a^2 + 2 a |o| + 2 r^2) u / (r h)``.
    - **Everywhere**: rounding ``p = o + t d`` moves the hit by ``u (|o| + a + r)`` in any
      direction, which turns the normal by that over ``r`` (``t``'s own error moves it
      along the ray, which is tangential only next to the outline: the terms above).
      Measured 0.6 of it on a sphere 60 radii away; within ``EPS_DIR`` unless the
      sphere is small and far.

    Measured against Mitsuba 3.9 (``llvm_ad_rgb``, its ``sh_normal`` at pixel centres
    against the float64 cast) on 104 sphere cases, scaled or not, 2 to 60 radii away:
    the bound before this one (``4u (|o| + r)`` and ``3u (a^2 + r^2) / r`` over ``h``) was
    exceeded up to 3.6 times in 9 of them; this one is not, the largest ratio is 0.84
    (``docs/error-model.md``).
    Away from the outline it is a few ULP (within ``EPS_DIR``) unless the sphere is small
    and far; it grows as ``1 / sqrt(distance to the outline)``. A caster that solves the
    textbook quadratic in float32 loses ``(|o| / r)^2`` more and does not conform.
    """
    s = np.asarray(direction_scale, dtype=np.float64)
    o, r, w = eye_distance, radius, origin_magnitude
    if s.ndim and np.ndim(half_chord) and np.ndim(o) == np.ndim(r) == np.ndim(w) == np.ndim(cond) == 0:
        return _ray_cast_normal_error_of_arrays(np.asarray(half_chord, dtype=np.float64), o, r, s, cond, w)
    a = np.abs(1.0 - s) * o
    near_outline = _near_outline_turn(o, r, w, a, cond)
    everywhere = U * (o + a + r + 2 * w) / r
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.fmin(near_outline / np.asarray(half_chord, dtype=np.float64) + everywhere, 2.0)  # fmin: nan -> 2


def _ray_cast_normal_error_of_arrays(h: np.ndarray, o, r, s: np.ndarray, cond, w) -> np.ndarray:
    """:func:`ray_cast_normal_error` of a half chord and a direction scale per hit (scalars else): the same
    operations in the same order, in place in two arrays (a cast of the sphere at 512 x 512 makes 125 000)."""
    a = np.subtract(1.0, s)
    np.abs(a, out=a)
    a *= o  # a = |1 - s| |o|
    # _near_outline_turn: U ((7 + 6 kappa)(|o| + r) + 2w + (6 a a + 2 a |o| + 2 r r) / r)
    near = np.multiply(6, a)
    near *= a
    term = np.multiply(2, a)
    term *= o
    near += term
    near += 2 * r * r
    near /= r
    near += (7 + 6 * cond) * (o + r) + 2 * w
    near *= U
    everywhere = np.add(o, a, out=a)  # U (|o| + a + r + 2w) / r
    everywhere += r
    everywhere += 2 * w
    everywhere *= U
    everywhere /= r
    with np.errstate(divide="ignore", invalid="ignore"):
        near /= h
    near += everywhere
    return np.fmin(near, 2.0, out=near)  # fmin: nan -> 2


def _near_outline_turn(o, r, w, a, cond):
    """``h`` times the normal's turn next to the outline (:func:`ray_cast_normal_error`): ``delta(h^2) / (2 r)``."""
    return U * ((7 + 6 * cond) * (o + r) + 2 * w + (6 * a * a + 2 * a * o + 2 * r * r) / r)


def ray_cast_chord_error(eye_distance: float, radius: float, direction_scale=1.0, cond: float = 1.0,
                         origin_magnitude: float = 0.0) -> np.ndarray:  # fmt: skip
    """How far a float32 ray caster's ``h^2`` (the squared half chord) may be off, object units squared (item 7d).

    .. math:: |\\delta h^2| \\le u\\,\\big(2r(7 + 6\\kappa)(|o| + r) + 4rw + 12a^2 + 4a|o| + 4r^2\\big)

    with the names of :func:`ray_cast_normal_error`, whose outline term is this over ``2 r h``:
    the ray line's offset changes ``h^2`` by ``2 r delta_perp``, and under a scale the
    discriminant ``4 s^2 h^2`` cancels with an error of ``u s^2 (48 a^2 + 16 a |o| + 16 r^2)``.
    The ray hits where ``h^2 > 0``: where the exact ``|h^2|`` is below this bound it may hit
    or miss, so the outline is uncertain by this over ``|grad h^2|`` pixels. It matters under
    a scale far from 1 (``a`` grows as ``|1 - s| |o|``): a stress review's sphere under a scale
    of 0.01 (``s = 100``) had Mitsuba's outline flip 0.013-0.057 px from the exact one, at
    0.02-0.21 of this bound, against a band of 2^-7 px.
    """
    s = np.asarray(direction_scale, dtype=np.float64)
    a = np.abs(1.0 - s) * eye_distance
    return 2 * radius * _near_outline_turn(eye_distance, radius, origin_magnitude, a, cond)


def _at(v, index):
    """``v[index]`` for a bound given per fragment; a constant bound as it is."""
    return v if np.ndim(v) == 0 else v[index]


def lighting_tolerance(terms, material, light, eps_dir=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per channel bound of the error in ``L = ambient + diffuse + specular``.

    ``eps_dir`` (N,), where the unit vectors may be off by more than :data:`EPS_DIR`
    (interpolated ones, item 7c), bounds their error per fragment; ``EPS_NDL`` and
    ``EPS_EDOTR`` then follow from it as in items 2 and 3.

    Returns
    -------
    tolerance : (N, 3) ndarray
    guard_ambiguous : (N,) bool
        ``|ndl| <= EPS_NDL``: the ``ndl > 0`` decision may go either way here.
    guard_specular : (N, 3) ndarray
        The highlight an implementation taking the branch would add there.
    """
    tol, guard_ambiguous, g, at_g = lighting_tolerance_parts(terms, material, light, eps_dir)
    guard_specular = np.zeros((tol.shape[1], len(tol)), tol.dtype).T  # the layout of tol
    guard_specular[g] = at_g
    return tol, guard_ambiguous, guard_specular


def lighting_tolerance_parts(terms, material, light, eps_dir=None, magnitude=None):
    """:func:`lighting_tolerance`, with the guard's highlight only where the guard is ambiguous: ``(tolerance,
    guard_ambiguous, g, guard_specular[g])``, ``g`` the flat indices of ``guard_ambiguous``. ``magnitude``, where
    the caller has it: ``np.abs(terms.total)``."""
    Ld_Kd = np.asarray(light.Ld) * np.asarray(material.Kd)
    Ls_Ks = np.asarray(light.Ls) * np.asarray(material.Ks)
    s = float(material.specular_power)
    ndl = terms.ndl.astype(np.float64, copy=False)
    eps_ndl, eps_edotr = (EPS_NDL, EPS_EDOTR) if eps_dir is None else (2 * eps_dir + 3 * U, 8 * eps_dir + 8 * U)
    tol = np.abs(terms.total) if magnitude is None else np.multiply(magnitude, 4 * U)  # the layout of total
    if magnitude is None:
        tol *= 4 * U
    if np.any(Ld_Kd):  # EPS_NDL Ld Kd, except where every implementation clamps ndl to 0
        if eps_dir is None:
            np.add(tol, EPS_NDL * Ld_Kd, out=tol, where=(ndl > -EPS_NDL)[:, None])
        else:
            tol += rgb_scaled(np.where(ndl > -eps_ndl, eps_ndl, 0.0), Ld_Kd)
    x = terms.e_dot_r.astype(np.float64, copy=False)
    has_spec = bool(np.any(Ls_Ks))
    if has_spec:
        # exactly 0 where ndl <= 0 (no highlight) and where x <= -EPS_EDOTR (clamped to 0 either way)
        lit = np.flatnonzero((ndl > 0) & (x > -eps_edotr))
        err = np.zeros(len(x))
        si = terms.si[lit] if terms.si.dtype == np.float64 else None
        err[lit] = specular_factor_error(x[lit], s, si, _at(eps_edotr, lit))
        tol += rgb_scaled(err, Ls_Ks)
    guard_ambiguous = np.abs(ndl) <= eps_ndl if has_spec else np.zeros(len(ndl), dtype=bool)
    g = np.flatnonzero(guard_ambiguous)
    at_g = np.zeros((len(g), tol.shape[1]), tol.dtype)
    if len(g):
        si = clamped_power(x[g], s) + specular_factor_error(x[g], s, eps_edotr=_at(eps_edotr, g))
        at_g[...] = si[:, None] * Ls_Ks
    return tol, guard_ambiguous, g, at_g


def sample_position_tolerance(image: np.ndarray, out: np.ndarray | None = None, owner: np.ndarray | None = None
                              ) -> np.ndarray:  # fmt: skip
    """``SAMPLE_POSITION_ERR * (|dC/dx| + |dC/dy|)`` per channel (item 7b of the model).

    Each derivative is the difference to a neighbour drawn by the same triangle (``owner``, (H, W): the
    triangle of each pixel, -1 for the background), the smaller of the two where both are, so a pixel next to
    an edge or the outline takes the slope of its own triangle; where neither is, the larger of the two (its own
    slope is not in the image: a triangle a pixel across, which the ``mesh`` expectation then also evaluates on that
    triangle itself, ``reference_impl.expectation._own_slope_where_alone``); without ``owner`` (the analytic surface, whose only
    edge is the outline), the smaller of the two; border pixels take their one neighbour's. The smaller of the
    two alone took the gentler side of an edge: a case reviewer's ray tracer sampling 2^-12 px off the centres,
    as docs/backends.md allows, failed the Gouraud cases at triangle edges by 1.2-1.5x, where the pixel's own
    triangle is 4-25 times steeper. With ``out`` (the shape of ``image``), the term is added to it and ``out`` returned.
    """
    image = np.asarray(image, dtype=np.float64)
    out = np.zeros(image.shape) if out is None else out
    # Blocks of rows, each with a row of halo above and below: the temporaries stay in
    # cache and their memory is reused (fresh memory costs a page fault per 4 KiB).
    H = image.shape[0]
    step = rows_per_block(image.shape[1])  # a pixel of each row is an item, its channels its values
    for a in range(0, H, step):
        b = min(a + step, H)
        lo, hi = max(a - 1, 0), min(b + 1, H)
        out[a:b] += _sample_position_rows(image[lo:hi], None if owner is None else owner[lo:hi])[a - lo : b - lo]
    return out


def _sample_position_rows(image: np.ndarray, owner: np.ndarray | None = None) -> np.ndarray:
    """:func:`sample_position_tolerance` of a whole (h, w, ...) array."""

    def at(axis, sl):
        return tuple(sl if a == axis else slice(None) for a in range(image.ndim))

    def smooth_slope(axis, out):
        if image.shape[axis] < 2:
            out[...] = 0.0
            return out
        d = np.subtract(image[at(axis, slice(1, None))], image[at(axis, slice(None, -1))])
        np.abs(d, out=d)
        np.minimum(d[at(axis, slice(None, -1))], d[at(axis, slice(1, None))], out=out[at(axis, slice(1, -1))])
        if owner is not None:  # the neighbour in the pixel's own triangle, where only one of the two is
            _own_triangle_slopes(d, owner, axis, out)
        out[at(axis, slice(0, 1))], out[at(axis, slice(-1, None))] = d[at(axis, slice(0, 1))], d[at(axis, slice(-1, None))]
        return out

    out = smooth_slope(0, np.empty(image.shape))
    out += smooth_slope(1, np.empty(image.shape))
    if not np.isfinite(out.sum()):  # one pass to rule out inf and nan, which are rare
        # a slope that is not finite counts as 0, on each axis apart
        out = np.nan_to_num(smooth_slope(0, np.empty(image.shape)), nan=0.0, posinf=0.0)
        out += np.nan_to_num(smooth_slope(1, np.empty(image.shape)), nan=0.0, posinf=0.0)
    out *= SAMPLE_POSITION_ERR
    return out


def _own_triangle_slopes(d: np.ndarray, owner: np.ndarray, axis: int, out: np.ndarray) -> None:
    """Rewrite, in ``out`` (h, w, c), the slope along ``axis`` of the inner pixels next to an edge or the outline:
    the difference to the neighbour in the same triangle where one of the two is, the larger one where neither is
    (a triangle one pixel across shows no slope of its own: the reviewer's last pixels, 1.2x over, were such).

    ``d`` is ``|image[k+1] - image[k]|`` along ``axis``. Those pixels are few: they are found once and worked on as
    rows of flat arrays (indexing by a tuple of index arrays, or a ufunc's broadcast ``where=``, cost 10-20 ms more
    on the mesh sphere at 512; this, 4-7 ms)."""
    h, w = owner.shape
    other = (owner[1:] != owner[:-1]) if axis == 0 else (owner[:, 1:] != owner[:, :-1])
    near = (other[:-1] | other[1:]) if axis == 0 else (other[:, :-1] | other[:, 1:])
    at = np.flatnonzero(near)
    if not len(at):
        return
    if axis == 0:  # inner pixel (r, c) is image row r + 1; d rows r (back) and r + 1 (ahead)
        back, pixel = at, at + w
        ahead = pixel
    else:  # inner (r, c) of width w - 2 is image column c + 1; d (width w - 1) columns c and c + 1
        r, c = np.divmod(at, w - 2)
        back, pixel = r * (w - 1) + c, r * w + c + 1
        ahead = back + 1
    flat_other = other.reshape(-1)
    other_back, other_ahead = flat_other[back], flat_other[ahead]
    rows = d.reshape(len(flat_other), -1)
    b, a = np.take(rows, back, axis=0), np.take(rows, ahead, axis=0)
    # one neighbour across an edge: the other one's difference; both (rare): the larger
    slope = np.where(other_back[:, None], a, b)
    both = np.flatnonzero(other_back & other_ahead)
    slope[both] = np.maximum(b[both], a[both])
    channels = np.dtype((np.void, slope.itemsize * slope.shape[1]))  # a pixel's channels as one item: a 1-D scatter
    out.reshape(h * w, -1).view(channels).reshape(-1)[pixel] = np.ascontiguousarray(slope).view(channels).reshape(-1)


def _cross2(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


# Error model item 7f: a fan triangle whose set-up cancels more than this (6 bits) is a sliver.
SLIVER_CANCELLATION = 64.0


def _setup_cancellation(v, p, q) -> float:
    """``max over corners of (|a_x b_y| + |a_y b_x|) / |a x b|``, ``a``, ``b`` the edges from the corner a float32
    plane set-up starts from: how many times the determinant's terms exceed it (1 to 2 on a well-shaped triangle,
    ``L^2 / (2 A)`` on a sliver); 0 for one of zero area, which draws nothing."""
    worst = 0.0
    for (ox, oy), (ax, ay), (bx, by) in ((v, p, q), (p, q, v), (q, v, p)):
        ax, ay, bx, by = ax - ox, ay - oy, bx - ox, by - oy
        det = abs(ax * by - ay * bx)
        if det == 0:
            return 0.0
        worst = max(worst, (abs(ax * by) + abs(ay * bx)) / det)
    return worst


def clip_slivers(corners: np.ndarray, width: int, height: int) -> list[tuple[np.ndarray, float]]:
    """Error model item 7f: the slivers a clipper's triangulation may draw, each with how far off (px) its
    attributes may be interpolated.

    .. math:: e = 2u\\, c\\, (L + D), \\qquad c = \\max \\frac{|a_x b_y| + |a_y b_x|}{|a \\times b|} \\ge 64

    A triangle reaching beyond the viewport is clipped to it (llvmpipe does) and the clipped polygon drawn as a
    fan, from a vertex the clipper chooses: every triangle of a polygon side and another of its vertices is taken.
    Where one is a sliver (a polygon side cut short where an edge passes a viewport corner, or a vertex next to
    a side), the float32 set-up of its attribute planes cancels: the products of its edges ``a``, ``b`` (from the
    corner it is set up from) to their difference, twice its area (:func:`_setup_cancellation`), as much again in
    the numerators, and a plane so far off relative is evaluated up to ``L + D`` px from where it is set up (``L``
    its longest side, ``D`` the viewport's diagonal: llvmpipe sets up from the window origin). Only where ``c``
    exceeds :data:`SLIVER_CANCELLATION`: on triangles no thinner, as the rasteriser's own are, item 7b's
    measured term stands (the same bound would exceed it on every large triangle, which llvmpipe interpolates
    within it). A case reviewer's plane seen from above, whose diagonal passed 0.0085 px from two viewport corners,
    was interpolated 0.13 px off along it on llvmpipe (this bound: 3.7 px, ``c = 4.3e4``). Triangles with a corner
    behind the eye (``w <= 0``) are clipped by the near plane first, which is not modelled here.

    Parameters
    ----------
    corners : (T, 3, 4) ndarray
        Clip coordinates (``gl_Position``) of each drawn triangle's corners.

    Returns
    -------
    list of ((3, 2) ndarray, float)
        Each sliver's corners in window coordinates (y up) and its ``e`` in px.
    """
    from .raster import clip_polygon  # the rasteriser's own clipping, to the viewport's four planes here

    corners = np.asarray(corners, dtype=np.float64)
    w = corners[..., 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        xw, yw = (corners[..., 0] / w + 1) * (width / 2), (corners[..., 1] / w + 1) * (height / 2)
        ahead = np.all(w > 0, axis=1) & np.all(np.isfinite(xw) & np.isfinite(yw), axis=1)
        beyond = np.any((xw < 0) | (xw > width) | (yw < 0) | (yw > height), axis=1)
        meets = (xw.max(axis=1) > 0) & (xw.min(axis=1) < width) & (yw.max(axis=1) > 0) & (yw.min(axis=1) < height)
    viewport = np.array([[1, 0, 0, 1], [-1, 0, 0, 1], [0, 1, 0, 1], [0, -1, 0, 1]], dtype=np.float64)  # |x|, |y| <= w
    found, diagonal = [], float(np.hypot(width, height))
    for t in np.flatnonzero(ahead & beyond & meets):
        clipped = clip_polygon(corners[t], viewport)
        polygon = [((x / w + 1) * (width / 2), (y / w + 1) * (height / 2)) for x, y, _, w in clipped.tolist()]
        n = len(polygon)
        for i in range(n):
            p, q = polygon[i], polygon[(i + 1) % n]
            for j in range(n):
                if j in (i, (i + 1) % n):
                    continue
                v = polygon[j]
                c = _setup_cancellation(v, p, q)
                if c < SLIVER_CANCELLATION:
                    continue
                L = max(math.dist(v, p), math.dist(p, q), math.dist(q, v))
                found.append((np.array([v, p, q]), 2 * U * c * (L + diagonal)))
    return found


def pixels_in_triangle(corners: np.ndarray, margin: float, width: int, height: int) -> np.ndarray:
    """Flat indices (row 0 at the top) of the pixels whose centres lie in a triangle given in window coordinates
    (y up), or within ``margin`` px of it. Work in proportion to its area, walking its longest side (a sliver: few pixels)."""
    v = np.asarray(corners, dtype=np.float64)
    sides = [(v[k], v[(k + 1) % 3]) for k in range(3)]
    a, b = max(sides, key=lambda ab: np.hypot(*(ab[1] - ab[0])))
    if not np.hypot(*(b - a)) > 0:  # a point: the corners coincide
        b = a + [1.0, 0.0]
    major = int(abs(b[0] - a[0]) < abs(b[1] - a[1]))  # walk along x (0) or y (1)
    minor = 1 - major
    size = (width, height)
    lo = max(int(np.floor(v[:, major].min() - margin)), 0)
    hi = min(int(np.ceil(v[:, major].max() + margin)), size[major])
    if hi <= lo:
        return np.zeros(0, dtype=np.int64)
    centres = np.arange(lo, hi) + 0.5
    span = float(np.ptp(v[:, minor])) + 2 * margin + 2
    # the triangle's extent across the walk: at most its height over the longest side, times the side's slope
    t = np.clip((centres - a[major]) / (b[major] - a[major]), 0.0, 1.0)
    along = a[minor] + t * (b[minor] - a[minor])
    height_across = abs(_cross2(v[1] - v[0], v[2] - v[0])) / max(np.hypot(*(b - a)), 1e-300)
    reach = min(span, height_across * (np.hypot(*(b - a)) / max(abs(b[major] - a[major]), 1e-300) + 1) + margin + 1)
    offsets = np.arange(-int(np.ceil(reach)) - 1, int(np.ceil(reach)) + 2)
    m_idx = np.repeat(np.arange(lo, hi), len(offsets))
    n_idx = (np.floor(along)[:, None] + offsets[None, :]).astype(np.int64).ravel()
    keep = (n_idx >= 0) & (n_idx < size[minor])
    m_idx, n_idx = m_idx[keep], n_idx[keep]
    point = np.empty((len(m_idx), 2))
    point[:, major], point[:, minor] = m_idx + 0.5, n_idx + 0.5
    orient = np.sign(_cross2(v[1] - v[0], v[2] - v[0]))
    inside, near = np.full(len(point), orient != 0), np.zeros(len(point), dtype=bool)  # a flat one: its margin only
    for p, q in sides:  # inside every edge, or within the margin of one (of the segment, not of its line)
        edge = q - p
        inside &= orient * (edge[0] * (point[:, 1] - p[1]) - edge[1] * (point[:, 0] - p[0])) >= 0
        t = np.clip(((point - p) @ edge) / max(float(edge @ edge), 1e-300), 0.0, 1.0)
        near |= np.hypot(*(point - p - t[:, None] * edge).T) <= margin
    inside |= near
    x, y = (point[inside, 0] - 0.5).astype(np.int64), (point[inside, 1] - 0.5).astype(np.int64)
    return (height - 1 - y) * width + x
