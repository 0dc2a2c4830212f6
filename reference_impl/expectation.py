"""The two expectations of a case (SPEC §4): per-pixel colour, tolerance and don't-care mask.

- ``mesh``: the exact triangles the GPU draws, rasterised like OpenGL
  (:mod:`reference_impl.raster`) and shaded in the case's mode. Backends that draw the
  triangles are judged against it.
- ``analytic``: the ideal plane or sphere, cast at pixel centres
  (:mod:`reference_impl.analytic`), with the model evaluated per pixel whatever the
  case's mode: it is the limit every mode tends to as tessellation gets finer. It
  measures tessellation error and judges backends that render the ideal surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import geometry
from .analytic import cast_blocks
from .blocks import item_blocks
from .camera import projection_matrix, view_matrix
from .lighting import TermPlan, plan_for
from .raster import DEPTH_TIE, Raster, rasterize
from .scene import Scene, read_only
from .shading import direction_error_and_offsets, fragment_shader, shade_fragments, vertex_lighting, vertex_shader
from .tolerance import (
    ABS_FLOOR,
    EDGE_BAND,
    MASK_CODES,
    SAMPLE_POSITION_ERR,
    U,
    clip_slivers,
    interpolation_error,
    pixels_in_triangle,
    projected_rounding,
    sample_position_tolerance,
    setup_error,
)

EXPECTATION_KINDS = ("mesh", "analytic")


@dataclass
class Expectation:
    """What a conforming render of a case must show, pixel by pixel.

    ``image`` and ``tolerance`` are (H, W, 3); ``mask`` is (H, W) of don't-care reason
    codes (0: judged; see :data:`reference_impl.tolerance.MASK_REASONS`).
    """

    kind: str
    image: np.ndarray
    tolerance: np.ndarray
    mask: np.ndarray
    coverage: np.ndarray  # (H, W) bool
    raster: Raster | None = None  # mesh only: what the rasteriser decided (reused by grading)

    @property
    def triangle(self) -> np.ndarray | None:
        """(H, W) visible triangle id (mesh only), -1 for background."""
        return None if self.raster is None else self.raster.owner.reshape(self.coverage.shape)


def has_analytic(scene: Scene) -> bool:
    return scene.surface.kind in ("plane", "sphere")


class AnalyticUnavailable(Exception):
    """The case has no ``analytic`` expectation: a mesh from a file, or the near or far plane cuts what the camera
    sees."""


@lru_cache(maxsize=16)
def _tessellate(surface) -> geometry.Mesh:
    return read_only(geometry.tessellate(surface))  # shared by every case and backend of a run


def drawn_mesh(scene: Scene) -> geometry.Mesh:
    """The triangles every backend draws for this case (unwelded for flat shading)."""
    mesh = _tessellate(scene.surface)
    return geometry.unweld_flat(mesh) if scene.shading == "flat" else mesh


def mvp_matrix(scene: Scene) -> np.ndarray:
    """``MVP = proj * view * world``."""
    return projection_matrix(scene.camera) @ view_matrix(scene.camera) @ scene.world


def scene_plan(scene: Scene) -> TermPlan:
    return plan_for(scene.material, scene.light, scene.texture.is_white)


def _new_images(scene: Scene):
    H, W = scene.camera.height, scene.camera.width
    # one row tiled H times: np.tile of the colour itself into (H W, 3) copies 24 bytes at a time, 6x slower
    image = np.tile(np.tile(np.asarray(scene.background, dtype=np.float64), W), (H, 1)).reshape(H * W, 3)
    tolerance = np.full((H * W, 3), ABS_FLOOR)
    mask = np.zeros(H * W, dtype=np.uint8)
    return image, tolerance, mask


def _mark(mask, pix, reason: str):
    mask[pix] = MASK_CODES[reason]


def _display(v):
    return np.clip(v, 0.0, 1.0)


def _paint(image, tolerance, mask, pix, shade) -> None:
    """Shade the fragments at flat pixel indices ``pix`` block by block and write them into the images.

    ``shade(lo, hi)`` returns the :class:`~reference_impl.shading.Shaded` of fragments ``lo:hi``.
    """
    for at in item_blocks(len(pix)):  # the temporaries stay in cache, their memory reused (reference_impl.blocks)
        sh, p = shade(at.start, at.stop), pix[at]
        for c in range(3):  # channel by channel: 2.5x faster from the channel-by-channel layout
            image[:, c][p], tolerance[:, c][p] = sh.colour[:, c], sh.tolerance[:, c]
        # Reasons are written lowest priority first, so the most telling one stays.
        _mark(mask, p[sh.texel_ambiguous], "texel-boundary")
        _mark(mask, p[sh.guard_ambiguous], "ndl-guard")
        _mark(mask, p[sh.light_undefined], "light-at-surface")


def _with_sample_position(tolerance: np.ndarray, image: np.ndarray, coverage: np.ndarray,
                          owner: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """``tolerance + sample_position_tolerance(image, owner=owner)``, evaluated around the covered pixels only.

    The term is built from differences between 4-neighbours, so it is 0 wherever a pixel
    and its neighbours are the constant background: farther than one pixel from the
    bounding box of the covered pixels. It is evaluated (and added) on the box grown by
    two pixels, so that the pixels one beyond the box see both of their neighbours.
    ``tests/reference_impl/test_expectation.py`` checks this against the whole image.
    """
    rows, cols = np.flatnonzero(coverage.any(axis=1)), np.flatnonzero(coverage.any(axis=0))
    if not len(rows):
        return tolerance

    def grown(first, last, size):
        return slice(max(first - 2, 0), min(last + 3, size))

    box = grown(rows[0], rows[-1], coverage.shape[0]), grown(cols[0], cols[-1], coverage.shape[1])
    sample_position_tolerance(image[box], out=tolerance[box], owner=None if owner is None else owner[box])
    return tolerance


def clip_positions(scene: Scene) -> np.ndarray:
    """``gl_Position = MVP * vec4(vs_in_pos, 1)`` of every vertex of the drawn mesh, (V, 4)."""
    mesh = drawn_mesh(scene)
    return np.c_[mesh.positions, np.ones(len(mesh.positions))] @ mvp_matrix(scene).T


def mesh_raster(scene: Scene, clip: np.ndarray | None = None, edge_band: float = EDGE_BAND,
                bary_gradient: bool = False, depth_slack: float = 0.0) -> Raster:  # fmt: skip
    clip = clip_positions(scene) if clip is None else clip
    return rasterize(clip, drawn_mesh(scene).triangles, scene.camera.width, scene.camera.height, edge_band, bary_gradient,
                     depth_slack)  # fmt: skip


def mesh_expectation(scene: Scene, plan: TermPlan | None = None, dtype=np.float64, world_coordinates: bool = False
                     ) -> Expectation:  # fmt: skip
    """Rasterise the drawn triangles like OpenGL and shade every covered pixel.

    Parameters
    ----------
    plan : TermPlan, optional
        Terms to compute; default: only those the case needs (:func:`scene_plan`).
    dtype : numpy dtype
        float64 for the expectation; float32 emulates a GPU's arithmetic.
    world_coordinates : bool
        Judge a renderer handed the triangles and the eye in float32 world coordinates
        (a ray tracer's scene). Default: a GPU's model-space vertices through a float32
        ``MVP``. Either way error model item 8b (:func:`coordinate_rounding`) widens the
        edge band where the coordinates' rounding moves vertices by more than
        :data:`~reference_impl.tolerance.EDGE_BAND`, and adds the barycentrics' error then
        (always, in world coordinates).
    """
    plan = plan or scene_plan(scene)
    H, W = scene.camera.height, scene.camera.width
    mesh = drawn_mesh(scene)
    vo = vertex_shader(mesh, scene.world, dtype)
    clip = clip_positions(scene)
    cam = scene.camera
    corner_w = clip[:, 3][mesh.triangles]  # (T, 3)
    depth = lambda tri, bary: np.maximum(np.einsum("ij,ij->i", bary, corner_w[tri]), cam.near)  # a fragment's w
    rounding = coordinate_rounding(scene, "world" if world_coordinates else "model")
    r = mesh_raster(scene, clip, EDGE_BAND, bary_gradient=world_coordinates)
    nearest = cam.near  # the nearest drawn fragment, where the worst case needs it (a vertex may be off screen)
    if coordinate_band(rounding, nearest) > EDGE_BAND and len(r.pix):
        # fragments farther than this leave the band at EDGE_BAND: only nearer ones need their depth
        beyond = rounding.displacement / max(EDGE_BAND - rounding.margin, 1e-12)
        nearest = _nearest_drawn(r, corner_w, cam.near, beyond)
    band = coordinate_band(rounding, nearest)
    moved = world_coordinates or band > EDGE_BAND  # below it, items 7b and 8 stand for it (measured on llvmpipe)
    if band > EDGE_BAND:
        r = mesh_raster(scene, clip, band, bary_gradient=True, depth_slack=rounding.depth / nearest)
    bary_err = alt_bary_err = None
    if moved:  # item 8b: a fragment at depth w moves by up to K / w px, its barycentrics by that times their slope;
        # past 1 a barycentric is anywhere in [0, 1] (the weights stay there)
        bary_err = np.minimum(rounding.displacement / depth(r.tri, r.bary) * r.bary_gradient, 1.0)
        alt_bary_err = np.minimum(rounding.displacement / depth(r.alt_tri, r.alt_bary) * r.alt_bary_gradient, 1.0)
    vl = vertex_lighting(scene, vo, plan, dtype) if scene.shading != "phong" else None
    image, tolerance, mask = _new_images(scene)
    interp_err = interpolation_error(r.inv_w_slope, W, H)
    # Item 7e (thin triangles' plane set-up) is modelled for Gouraud colours and Phong normals: flat interpolates nothing.
    interpolated = scene.shading != "flat"
    setup_err = setup_error(r.aspect) if interpolated else None
    # The GPU sets up the triangles its clipper cut at the near plane, whose corners there have w = near: a vertex
    # behind it (w near 0 or below) is no corner of what is interpolated (a diff reviewer's w = 1e-6 made 360
    # pixels' tolerance 2.6, any colour).
    vertex_w = np.maximum(clip[:, 3], scene.camera.near) if interpolated else None
    _paint(image, tolerance, mask, r.pix,
           lambda lo, hi: shade_fragments(scene, vo, r.tri[lo:hi], r.bary[lo:hi], plan, dtype, vl, interp_err[lo:hi],
                                          None if setup_err is None else setup_err[lo:hi], vertex_w,
                                          None if bary_err is None else bary_err[lo:hi]))  # fmt: skip
    # Pixels that a legal rasteriser could give to another triangle or to the background.
    if len(r.alt_pix):
        # The alternative's legal range, seen from the owner's colour: within the owner's tolerance, or up to
        # twice it (the tolerance is widened to cover it), the pixel stays judged; beyond, it is don't-care.
        # (Its triangle's interpolation may be worse conditioned than the owner's: a sliver at an edge.)
        reach = np.empty((len(r.alt_pix), 3))
        alt_setup_err = setup_error(r.alt_aspect) if interpolated else None
        for at in item_blocks(len(r.alt_pix)):  # shaded by blocks, as _paint does: bounded memory
            alt = shade_fragments(scene, vo, r.alt_tri[at], r.alt_bary[at], plan, dtype, vl,
                                  interpolation_error(r.alt_inv_w_slope[at], W, H),
                                  None if alt_setup_err is None else alt_setup_err[at], vertex_w,
                                  None if alt_bary_err is None else alt_bary_err[at])  # fmt: skip
            reach[at] = np.abs(_display(alt.colour) - _display(image[r.alt_pix[at]])) + alt.tolerance
        alt_undefined = _undefined(r.alt_undefined, alt_setup_err)
        differs = np.any(reach > 2 * tolerance[r.alt_pix], axis=1) & ~alt_undefined
        on_background = r.owner[r.alt_pix] < 0
        _mark(mask, r.alt_pix[differs & r.alt_tie], "depth-tie")
        _mark(mask, r.alt_pix[differs & ~on_background & ~r.alt_tie], "edge")
        _mark(mask, r.alt_pix[differs & on_background], "silhouette")
        _mark(mask, r.alt_pix[alt_undefined], "degenerate")
        same = ~differs & ~on_background & ~alt_undefined
        np.maximum.at(tolerance, r.alt_pix[same], reach[same])
    if len(r.bg_alt_pix):
        bg = np.asarray(scene.background, dtype=np.float64)
        differs = np.any(np.abs(_display(image[r.bg_alt_pix]) - _display(bg)) > tolerance[r.bg_alt_pix], axis=1)
        _mark(mask, r.bg_alt_pix[differs], "silhouette")
    _mark(mask, r.pix[_undefined(r.undefined, setup_err)], "degenerate")
    if near_a_clip_plane(cam, corner_w, rounding.depth):
        _mark(mask, r.pix[at_clip_plane(cam, depth(r.tri, r.bary), rounding.depth)], "clip-plane")
    coverage = r.owner >= 0
    # item 7f, for a rasteriser (a ray tracer handed world coordinates clips nothing)
    sliver_pix, sliver_err = (_clip_sliver_pixels(clip, mesh.triangles, W, H, band, coverage) if not world_coordinates
                              else (np.zeros(0, np.int64), np.zeros(0)))  # fmt: skip
    # a pixel further off than the sample-position term can stand for (its slope over a pixel) is don't-care
    _mark(mask, sliver_pix[sliver_err >= 1.0], "clip-sliver")
    sliver_pix, sliver_err = sliver_pix[sliver_err < 1.0], sliver_err[sliver_err < 1.0]
    before = tolerance[sliver_pix]  # a copy: the sample-position term is what is added next
    image = image.reshape(H, W, 3)
    # Each pixel's slope from its own triangle, where its colour is smooth inside it: not in flat shading (each
    # triangle one colour: the differences across edges are jumps that coverage decides), nor under a nearest-
    # filtered texture (its texels' borders jump inside a triangle: item 6's mask reason, no slope).
    smooth = scene.shading != "flat" and (scene.texture.is_white or scene.texture.filter != "nearest")
    owner = r.owner.reshape(H, W) if smooth else None
    tolerance = _with_sample_position(tolerance.reshape(H, W, 3), image, coverage.reshape(H, W), owner).reshape(-1, 3)
    if smooth:
        _own_slope_where_alone(tolerance, image, r, lambda tri, bary: shade_fragments(scene, vo, tri, bary, plan, dtype,
                                                                                      vl).colour)  # fmt: skip
    # item 7f: a thin triangle's interpolation is off by sliver_err px, where the term assumed SAMPLE_POSITION_ERR
    tolerance[sliver_pix] += (tolerance[sliver_pix] - before) * (sliver_err / SAMPLE_POSITION_ERR - 1.0)[:, None]
    return Expectation(
        "mesh",
        image.astype(dtype, copy=False),
        tolerance.reshape(H, W, 3),
        mask.reshape(H, W),
        coverage.reshape(H, W),
        r,
    )


def _own_slope_where_alone(tolerance: np.ndarray, image: np.ndarray, r: Raster, colour_at) -> None:
    """Item 7b where a pixel's two neighbours along an axis are drawn by other triangles (a sliver about a pixel
    across): what its own triangle's colour does ``SAMPLE_POSITION_ERR`` either side of the centre (its planes
    extended; the larger of the two changes), where that exceeds the term, which took the neighbours' larger
    difference. The step is the sample-position error itself: a longer one counted a jump (the ndl > 0 guard 2^-7
    px away) that no legal sample reaches (a diff reviewer's 30x on case 10).

    A case reviewer's ray tracer sampling 2^-12 px off the centres (docs/backends.md allows it) failed such a
    pixel of a Gouraud sphere by 1.1x: its triangle is 3 times steeper across than the differences beside it.
    ``colour_at(tri, bary)`` shades fragments; ``tolerance`` (H*W, 3) grows in place, ``image`` is (H, W, 3).
    """
    H, W = r.height, r.width
    if not len(r.pix):
        return
    flat = image.reshape(H * W, 3)
    # the covered pixels' box (pix is ascending), a pixel of background around it where there is one
    cols = r.pix % W
    r0, r1 = max(r.pix[0] // W - 1, 0), min(r.pix[-1] // W + 2, H)
    c0, c1 = max(int(cols.min()) - 1, 0), min(int(cols.max()) + 2, W)
    owner = r.owner.reshape(H, W)[r0:r1, c0:c1]
    h = SAMPLE_POSITION_ERR
    pixels, steps, tris, barys = [], [], [], []
    for axis, offset in ((1, (h, 0.0)), (0, (0.0, -h))):  # window y is up: the next row is -h
        inner = owner[:, 1:-1] if axis == 1 else owner[1:-1]
        before, after = (owner[:, :-2], owner[:, 2:]) if axis == 1 else (owner[:-2], owner[2:])
        rows, cols = np.nonzero((inner >= 0) & (before != inner) & (after != inner))
        rows, cols = (rows + r0, cols + c0 + 1) if axis == 1 else (rows + r0 + 1, cols + c0)
        p, step = rows * W + cols, (1 if axis == 1 else W)
        k = np.searchsorted(r.pix, p)  # covered: in pix
        p, k = p[~r.undefined[k]], k[~r.undefined[k]]
        for sign in (1, -1):
            tri, bary = r.own_barycentrics(k, (sign * offset[0], sign * offset[1]))
            tris.append(tri)
            barys.append(bary)
        pixels.append(p)
        steps.append(np.full(len(p), step))
    p, step = np.concatenate(pixels), np.concatenate(steps)
    if not len(p):
        return
    colours = np.asarray(colour_at(np.concatenate(tris), np.concatenate(barys)), dtype=np.float64)
    here = flat[p]
    used = np.maximum(np.abs(flat[p + step] - here), np.abs(here - flat[p - step]))
    n = len(pixels[0])  # the colours: x ahead, x back (n each), then y ahead, y back
    ahead = np.r_[colours[:n], colours[2 * n : 2 * n + len(p) - n]]
    back = np.r_[colours[n : 2 * n], colours[2 * n + len(p) - n :]]
    wider = np.maximum(np.maximum(np.abs(ahead - here), np.abs(here - back)) - SAMPLE_POSITION_ERR * used, 0.0)
    tolerance[p[:n]] += wider[:n]  # each axis apart: a pixel alone on both takes both
    tolerance[p[n:]] += wider[n:]


def _undefined(undefined: np.ndarray, setup_err: np.ndarray | None) -> np.ndarray:
    """Fragments whose colour is undefined: barycentrics of a zero area (``Raster.undefined``), or, where
    attributes are interpolated (``setup_err``, item 7e, is given), a triangle so thin that the plane set-up's
    float32 error is its whole range (corners on one line but for float64's rounding gave barycentrics of 1e11,
    and a judged pixel's tolerance of 6e8, a diff reviewer's grid of slivers)."""
    return undefined if setup_err is None else undefined | (setup_err >= 1.0)


def _clip_sliver_pixels(clip: np.ndarray, triangles: np.ndarray, W: int, H: int, band: float, coverage: np.ndarray):
    """The covered pixels in the thin triangles a clipper may draw (error model item 7f, :func:`clip_slivers`), each
    with the largest interpolation error of those it lies in, px: (N,) flat indices and (N,) errors."""
    none = np.zeros(0, np.int64), np.zeros(0)
    with np.errstate(divide="ignore", invalid="ignore"):  # every vertex in view (a sphere in the image): no clipping
        x, y = np.abs(clip[:, 0] / clip[:, 3]), np.abs(clip[:, 1] / clip[:, 3])
    if np.all(clip[:, 3] > 0) and x.max(initial=0) <= 1 and y.max(initial=0) <= 1:
        return none
    pix, err = [none[0]], [none[1]]
    for corners, e in clip_slivers(clip[triangles], W, H):
        inside = pixels_in_triangle(corners, band, W, H)
        inside = inside[coverage[inside]]
        pix.append(inside)
        err.append(np.full(len(inside), e))
    pix, err = np.concatenate(pix), np.concatenate(err)
    if not len(pix):
        return pix, err
    order = np.lexsort((-err, pix))  # each pixel once, with its largest error
    first = np.r_[True, pix[order][1:] != pix[order][:-1]]
    return pix[order][first], err[order][first]


def _clip_plane_gaps(camera, w, depth_rounding: float):
    """Window-depth distances of view depths ``w`` to the near and the far plane, and the rounding that may close them."""
    n, f = camera.near, camera.far
    w = np.maximum(w, n)
    reach = DEPTH_TIE + f * n / ((f - n) * w * w) * depth_rounding
    return f * (w - n) / ((f - n) * w), n * (f - w) / ((f - n) * w), reach


def near_a_clip_plane(camera, corner_w: np.ndarray, depth_rounding: float) -> bool:
    """Whether any fragment may lie within rounding of a clip plane (:func:`at_clip_plane`), from the corners' view
    depths alone: a fragment's ``w`` lies between its corners' (or at the near plane, where clipping cut it). Both
    gaps grow away from their plane and the rounding shrinks with ``w``, so the nearest corner bounds the rounding."""
    to_near, _, reach = _clip_plane_gaps(camera, np.min(corner_w), depth_rounding)
    _, to_far, _ = _clip_plane_gaps(camera, min(float(np.max(corner_w)), camera.far), depth_rounding)
    return bool(to_near <= reach or to_far <= reach)


def at_clip_plane(camera, w: np.ndarray, depth_rounding: float) -> np.ndarray:
    """Fragments at view depth ``w`` whose window depth lies within rounding of the near or the far plane.

    Window depth is ``z = f / (f - n) (1 - n / w)`` (glDepthRange 0..1). Within ``DEPTH_TIE`` of 1 a
    24-bit depth buffer stores 1.0, the cleared value, and ``GL_LESS`` discards the fragment (a
    reviewer's wall 1e-5 inside the far plane: llvmpipe drew none of it); within it of 0, float32 clip
    coordinates may put it before the near plane. A renderer whose coordinates are off by ``u R`` in
    depth (item 8b: ``depth_rounding``) moves ``z`` by ``f n / ((f - n) w^2)`` times that more (Mitsuba's
    float32 near clip on a wall 1e-6 behind the near plane). Clipped or drawn is legal either way, and
    what shows instead is the background or whatever lies behind: such pixels are don't-care.
    """
    to_near, to_far, reach = _clip_plane_gaps(camera, w, depth_rounding)
    return (to_near <= reach) | (to_far <= reach)


def _nearest_drawn(r: Raster, corner_w: np.ndarray, near: float, beyond: float) -> float:
    """The least view depth ``w`` of the covered fragments, where it is under ``beyond`` (else ``beyond``).

    Inside a triangle the near plane does not clip, ``w`` is a weighted mean of its corners', so a
    triangle whose corners all lie beyond ``beyond`` has no fragment nearer (cheap); the fragments of
    the others (near or clipped ones) are evaluated.
    """
    near_tri = np.any(corner_w < beyond, axis=1)
    at = np.flatnonzero(near_tri[r.tri])
    if not len(at):
        return beyond
    w = np.einsum("ij,ij->i", r.bary[at], corner_w[r.tri[at]])
    return max(min(float(w.min()), beyond), near)


def with_cracks(exp: Expectation, background) -> Expectation:
    """The ``mesh`` expectation for a ray caster that is not watertight.

    Pixel centres within the edge band of an edge between two triangles (the rasteriser's
    alternatives) may show the background there: don't-care (reason ``crack``) where that
    differs from the expected colour. A rasteriser's fill rule rules this out, a float32
    ray-triangle test need not. The band is ``exp``'s own: :data:`~reference_impl.tolerance.EDGE_BAND`,
    or item 8b's wider one for a caster handed world coordinates. The test works on
    ``v - o``, each corner's offset from the ray origin, off by ``u (|v| + |o|)``, which is
    item 8b's ``u R``: each triangle's edge moves by up to ``K / w`` px on its own, whatever the
    shared vertex's own rounding (a stress review's plane of 2.4e-4-unit quads 310 units from the
    origin, seen from 0.04, let Mitsuba's rays through 0.03-0.06 px from edges, 0.08-0.15 of
    ``K / w``; at 2^-7 px they failed).
    """
    pix = np.unique(exp.raster.alt_pix[~exp.raster.alt_tie])  # near an edge, not only a depth tie
    image, tolerance = exp.image.reshape(-1, 3), exp.tolerance.reshape(-1, 3)
    bg = np.asarray(background, dtype=np.float64)
    differs = np.any(np.abs(_display(image[pix]) - _display(bg)) > tolerance[pix], axis=1)
    mask = exp.mask.copy().reshape(-1)
    crack = pix[differs & (mask[pix] == 0)]
    _mark(mask, crack, "crack")
    return Expectation(exp.kind, exp.image, exp.tolerance, mask.reshape(exp.mask.shape), exp.coverage, exp.raster)


def ray_caster_expectation(scene: Scene, exp: Expectation, world_coordinates: bool, watertight: bool) -> Expectation:
    """The ``mesh`` expectation ``exp`` as a renderer of that kind is judged.

    One handed float32 world coordinates gets error model item 8b (``mesh_expectation(...,
    world_coordinates=True)``); one whose ray-triangle test is not watertight gets cracks
    (:func:`with_cracks`).
    """
    if world_coordinates:
        exp = mesh_expectation(scene, world_coordinates=True)
    return exp if watertight else with_cracks(exp, scene.background)


def _object_depths(scene: Scene):
    """The camera's unit forward vector and the range of view depths ``forward . (x - eye)`` of the object.

    For the sphere ``|p| = r`` under ``x = M p + t``: ``forward . (t - eye) +- r |M^T forward|``;
    for the plane, the depths of its four corners.
    """
    cam = scene.camera
    forward = np.subtract(cam.target, cam.eye, dtype=np.float64)
    forward /= np.linalg.norm(forward)
    if scene.surface.kind == "sphere":
        M, t = scene.world[:3, :3], scene.world[:3, 3]
        centre = forward @ (t - cam.eye)
        reach = scene.surface.radius * np.linalg.norm(M.T @ forward)
        return forward, (centre - reach, centre + reach)
    depths = (_plane_corners(scene) - cam.eye) @ forward
    return forward, (float(depths.min()), float(depths.max()))


def _plane_corners(scene: Scene) -> np.ndarray:
    """The plane's four corners in world space, (4, 3)."""
    sx, sz = scene.surface.size
    corners = np.array([[x, 0.0, z, 1.0] for x in (-sx / 2, sx / 2) for z in (-sz / 2, sz / 2)])
    return (corners @ np.asarray(scene.world, dtype=np.float64).T)[:, :3]


def _plane_corner_magnitude(scene: Scene) -> float:
    """The largest ``|v|`` of the plane's four corners in world space.

    A ray caster may find the hit through the rectangle's own parametrisation (Mitsuba's
    ``rectangle`` maps it back from its uv in [0, 1]), so the hit carries a rounding of
    that magnitude, as a GPU's interpolated position carries that of its triangle's corners
    (:func:`reference_impl.shading.position_rounding`): 3.4e-4 next to the eye on a
    2000-unit floor.
    """
    return float(np.max(np.linalg.norm(_plane_corners(scene), axis=1)))


# How far a caster's ray origin in object space, world^-1 eye in float32, is off: RAY_ORIGIN_ROUNDING u (|eye| +
# |t|) / sigma_min. The worst case of the inputs' and the matrix's rounding and the products is 6; a float32
# emulation on a stress review's far cases reached 1.44, so 2, where 6 masked a far plane's outline past its cap.
RAY_ORIGIN_ROUNDING = 2.0


@dataclass(frozen=True)
class CoordinateRounding:
    """Error model item 8b: a point at view depth ``w`` moves by up to ``displacement / w`` px and its window
    depth by ``depth / w``, beyond which ``margin`` px covers the renderer's own rounding of a pixel's position."""

    displacement: float
    depth: float
    margin: float


def coordinate_rounding(scene: Scene, frame: str) -> CoordinateRounding:
    """Error model item 8b: how far the float32 coordinates a renderer is handed move what it draws.

    A point off by ``u R`` across the view ray at depth ``w`` moves ``f u R / w`` px; along it, ``|ndc| (W/2)
    u R / w`` off the axis (``|ndc| <= 1`` in view): ``displacement = u (f R_side + max(W, H)/2 R_depth)``
    (:func:`~reference_impl.tolerance.projected_rounding` where the two are one ``R``).

    Parameters
    ----------
    frame : {"model", "world", "object"}
        ``model``: a GPU, handed model-space vertices ``p`` and a float32 ``MVP``,
        ``R = 6 sigma_max |p| + 5 |t|`` (the vertices' and the matrix's rounding and four
        products, ``t`` the model origin in eye space: its x and y across the ray, its
        z along it); margin ``2^-9``, half a step of the 1/256 snapping. (Shaders that
        apply ``world`` and then ``view`` round like world coordinates, which this does
        not model.) ``world``: a ray tracer
        handed world-space vertices ``x`` and the eye, ``R = |x| + |eye|``. ``object``: a caster
        of the analytic surface, which takes the ray into object space,
        ``R = kappa (2 (|eye| + |t|) + |x|)`` (the eye through ``world^-1`` in float32,
        :data:`RAY_ORIGIN_ROUNDING`, and the hit's own rounding), ``kappa`` the condition
        number of ``world``. A ray caster's margin
        is ``max(2^-9, 4 u f)``: its rays' unit directions (a ``normalize``) and its intersection test.
    """
    cam = scene.camera
    focal = cam.height / (2 * np.tan(np.radians(cam.fov_y) / 2))
    half = max(cam.width, cam.height) / 2
    world = np.asarray(scene.world, dtype=np.float64)
    sigma = np.linalg.svd(world[:3, :3], compute_uv=False)
    eye, t = float(np.linalg.norm(cam.eye)), float(np.linalg.norm(world[:3, 3]))
    ray_margin = max(2.0**-9, 4 * U * focal)
    if frame == "object":
        reach = _plane_corner_magnitude(scene) if scene.surface.kind == "plane" else t + sigma[0] * scene.surface.radius
        R = float(sigma[0] / sigma[-1]) * (RAY_ORIGIN_ROUNDING * (eye + t) + reach)
        return CoordinateRounding(projected_rounding(R, focal, half), U * R, ray_margin)
    if frame == "world":  # the vertices as a ray tracer is handed them: in world space
        x = float(np.max(np.linalg.norm(vertex_shader(drawn_mesh(scene), world).vs_out_pos, axis=1)))
        return CoordinateRounding(projected_rounding(x + eye, focal, half), U * (x + eye), ray_margin)
    p = float(np.max(np.linalg.norm(drawn_mesh(scene).positions, axis=1)))
    origin = (view_matrix(cam) @ world)[:3, 3]
    side = 6 * float(sigma[0]) * p + 5 * float(np.hypot(origin[0], origin[1]))
    along = 6 * float(sigma[0]) * p + 5 * abs(float(origin[2]))
    return CoordinateRounding(U * (focal * side + half * along), U * along, 2.0**-9)


def coordinate_band(rounding: CoordinateRounding, nearest: float) -> float:
    """Item 8b's edge band (px): ``max(EDGE_BAND, displacement / z_min + margin)``, ``z_min`` the nearest depth drawn.

    On the shipped cases it is EDGE_BAND. A reviewer's 0.01 degree view measured no flip within 0.02 px of the
    outline, where a margin of ``16 u f`` made the band 0.74 px.
    """
    return max(EDGE_BAND, rounding.displacement / nearest + rounding.margin)


def _analytic_uv_shift(scene: Scene):
    """Item 8b on the analytic surface: how far (in uv) a caster's hit may lie from the exact one, per hit.

    A caster takes the ray into the object's space, ``o_obj = world^-1 (eye - t)`` in float32: off by
    ``d = 2u (|eye| + |t|) / sigma_min`` (:data:`RAY_ORIGIN_ROUNDING`), and the ray with it, which moves the hit along the surface by up to ``d / |cos(theta)|`` (``theta`` between the
    ray and the normal). On the plane ``uv = p / size + 1/2`` moves by that over ``min(size)``; on the sphere
    ``uv = (atan2(z, x) / 2 pi, acos(y) / pi)`` of ``n = p / r`` by at most that over ``pi r sin(pi v)``
    (the circle of latitude has radius ``r sin(theta)``); capped at 1. A reviewer's textured rectangle at
    x = 3000 had Mitsuba's texels 0.024 texel off a linear blend, 5 times its tolerance.
    """
    world = np.asarray(scene.world, dtype=np.float64)
    sigma = np.linalg.svd(world[:3, :3], compute_uv=False)
    eye = np.asarray(scene.camera.eye, dtype=np.float64)
    shift = RAY_ORIGIN_ROUNDING * U * (float(np.linalg.norm(eye)) + float(np.linalg.norm(world[:3, 3]))) / sigma[-1]
    surface = scene.surface

    def along_surface(position, normal):  # d / |cos(theta)|, theta at most 89.9 degrees
        ray, n = position - eye, np.asarray(normal, dtype=np.float64)
        cos = np.abs(np.einsum("ij,ij->i", ray, n)) / (np.linalg.norm(ray, axis=1) * np.linalg.norm(n, axis=1))
        return shift / np.maximum(cos, 2e-3)

    if surface.kind == "plane":
        return lambda uv, position, normal: np.minimum(along_surface(position, normal) / min(surface.size), 1.0)
    r = surface.radius
    return lambda uv, position, normal: np.minimum(
        along_surface(position, normal) / (np.pi * r * np.maximum(np.sin(np.pi * uv[:, 1]), shift / r)), 1.0)


def analytic_expectation(scene: Scene, plan: TermPlan | None = None, dtype=np.float64) -> Expectation:
    """Cast the ideal surface at pixel centres and evaluate the model per pixel.

    Raises
    ------
    AnalyticUnavailable
        For a mesh from a file; where a hit lies nearer than the near plane or farther than the far plane (with
        a margin of 2^-10 relative for the rounding of a GPU's clipping): the surface is
        cast whole, and a clipped one has an outline of its own that is not modelled.
    """
    if not has_analytic(scene):
        raise AnalyticUnavailable("a mesh from a file has no analytic surface")
    plan = plan or scene_plan(scene)
    H, W = scene.camera.height, scene.camera.width
    image, tolerance, mask = _new_images(scene)
    coverage = np.zeros(H * W, dtype=bool)
    edge_distance = np.full((H, W), np.inf)
    near, far = scene.camera.near * (1 + 2.0**-10), scene.camera.far * (1 - 2.0**-10)
    forward, (nearest, farthest) = _object_depths(scene)
    clip_reaches = not near <= nearest <= farthest <= far  # then the hits themselves are looked at
    magnitude = _plane_corner_magnitude(scene) if scene.surface.kind == "plane" else None
    # Every renderer of the ideal surface is a ray caster (item 8b): its band at the nearest depth drawn, which
    # the object's nearest point bounds (a floor's corner beside the eye need not be in view).
    rounding = coordinate_rounding(scene, "object")
    widest = coordinate_band(rounding, max(nearest, scene.camera.near))
    nearest_hit = np.inf
    uv_shift = _analytic_uv_shift(scene) if plan.texture else None
    for hits in cast_blocks(scene, edge_distance, uv=plan.texture, edge_limit=2 * widest):  # blocks of rows, cast and shaded in turn
        if clip_reaches or widest > EDGE_BAND:
            depth = hits.position @ forward - forward @ scene.camera.eye
            nearest_hit = min(nearest_hit, float(depth.min(initial=np.inf)))
            if clip_reaches and len(depth) and not near <= depth.min() <= depth.max() <= far:
                plane = "near" if depth.min() < near else "far"
                raise AnalyticUnavailable(f"the {plane} plane cuts the visible {scene.surface.kind}: the analytic "
                                          "expectation is the whole surface, unclipped")  # fmt: skip

        def shade(lo, hi, hits=hits):
            uv = None if hits.uv is None else hits.uv[lo:hi]
            if hits.normal_error is None:  # the plane: a ray caster's hit is as good as a GPU's position
                normal_err = position_err = np.zeros(hi - lo)
            else:
                normal_err, position_err = hits.normal_error[lo:hi], hits.position_error[lo:hi]
            eps_dir, undefined, offsets = direction_error_and_offsets(scene, hits.position[lo:hi], normal_err,
                                                                      position_err, magnitude)  # fmt: skip
            uv_err = None if hits.normal_error is None else normal_err
            if uv is not None:  # item 8b: the hit, and so its uv, moved by the ray's rounding into object space
                shift = uv_shift(uv, hits.position[lo:hi], hits.normal[lo:hi])
                uv_err = (0.0 if uv_err is None else uv_err) + shift / np.maximum(np.abs(uv).max(axis=1), 1.0)
            return fragment_shader(scene, hits.position[lo:hi], hits.normal[lo:hi], uv, plan, dtype, eps_dir, uv_err,
                                   undefined, offsets)  # fmt: skip

        _paint(image, tolerance, mask, hits.pix, shade)
        coverage[hits.pix] = True
    band = widest if widest == EDGE_BAND else coordinate_band(rounding, max(min(nearest_hit, farthest), nearest, near))
    _mark(mask, np.flatnonzero(edge_distance.ravel() <= band), "silhouette")
    image, coverage = image.reshape(H, W, 3), coverage.reshape(H, W)
    return Expectation(
        "analytic",
        image.astype(dtype, copy=False),
        _with_sample_position(tolerance.reshape(H, W, 3), image, coverage),
        mask.reshape(H, W),
        coverage,
    )


def expectation(scene: Scene, kind: str, **kwargs) -> Expectation:
    if kind == "mesh":
        return mesh_expectation(scene, **kwargs)
    if kind == "analytic":
        return analytic_expectation(scene, **kwargs)
    raise ValueError(f"unknown expectation {kind!r}; use one of {EXPECTATION_KINDS}")
