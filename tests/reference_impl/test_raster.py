"""The GL-like rasteriser (reference_impl.raster): fill rule, ties, interpolation, clipping, silhouettes."""

import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from refimpl_scenes import directional, make_scene, v

from conformance.cases import load_case, load_cases
from reference_impl.analytic import intersect
from reference_impl.camera import perspective
from reference_impl.expectation import analytic_expectation, drawn_mesh, mesh_expectation, mesh_raster, mvp_matrix
from reference_impl.raster import SUBPIXEL, rasterize
from reference_impl.scene import Material
from reference_impl.tolerance import EDGE_BAND, MASK_CODES


def window_to_clip(xy, width, height, w=None, z=0.0):
    """Clip coordinates of points given in window coordinates (pixels, y up), divided by ``w`` later."""
    xy = np.asarray(xy, dtype=np.float64)
    w = np.ones(len(xy)) if w is None else np.asarray(w, dtype=np.float64)
    ndc = np.c_[2 * xy[:, 0] / width - 1, 2 * xy[:, 1] / height - 1, np.full(len(xy), z)]
    return np.c_[ndc * w[:, None], w]


def coverage_count(clip, triangles, width, height):
    """How many of the triangles cover each pixel, each rasterised on its own (no depth test)."""
    count = np.zeros(width * height, dtype=int)
    for tri in triangles:
        count += rasterize(clip, np.array([tri]), width, height).covered
    return count


def inside_convex(points, polygon, margin):
    """True for points farther than ``margin`` inside a counter-clockwise convex polygon, False farther outside,
    None (as -1) in between."""
    out = np.ones(len(points), dtype=int)
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0)):
        edge = b - a
        d = (edge[0] * (points[:, 1] - a[1]) - edge[1] * (points[:, 0] - a[0])) / np.hypot(*edge)
        out = np.where(d < -margin, 0, np.where((d <= margin) & (out == 1), -1, out))
    return out


def pixel_centres(width, height):
    """Window coordinates (x, y up) of every pixel centre, in flat image order (row 0 at the top)."""
    row, col = np.divmod(np.arange(width * height), width)
    return np.c_[col + 0.5, height - 1 - row + 0.5]


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-2, 26), st.floats(-2, 26)), min_size=4, max_size=4))
def test_a_quad_split_in_two_covers_each_pixel_once(corners):
    W = H = 24
    quad = np.array(corners)
    centre = quad.mean(axis=0)
    quad = quad[np.argsort(np.arctan2(*(quad - centre).T[::-1]))]  # counter-clockwise order
    cross = [cross2(quad[(i + 1) % 4] - quad[i], quad[(i + 2) % 4] - quad[(i + 1) % 4]) for i in range(4)]
    if not all(c > 1 for c in cross):
        return  # not strictly convex (or nearly degenerate): no single quad to compare with
    clip = window_to_clip(quad, W, H)
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    count = coverage_count(clip, tris, W, H)
    assert count.max() <= 1  # the diagonal is shared: no pixel twice
    snapped = np.rint(quad * SUBPIXEL) / SUBPIXEL  # the rasteriser decides on snapped positions
    expected = inside_convex(pixel_centres(W, H), snapped, 1e-9)
    decided = expected >= 0
    np.testing.assert_array_equal(count[decided], expected[decided])  # no pixel of the quad missed
    both = rasterize(clip, tris, W, H)
    np.testing.assert_array_equal(both.covered, count == 1)  # one draw call: the same union


def cross2(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


@st.composite
def fans(draw):
    """Triangles around a centre, vertices on the half-pixel grid so that many pixel centres lie exactly
    on the shared edges; closed when the ring goes all the way round."""
    k = draw(st.integers(3, 12))
    angles = np.sort(np.array(draw(st.lists(st.floats(0, 2 * np.pi), min_size=k, max_size=k, unique=True))))
    radius = np.array(draw(st.lists(st.floats(3, 14), min_size=k, max_size=k)))
    centre = np.array(draw(st.tuples(st.floats(10, 14), st.floats(10, 14))))
    points = np.rint((centre + np.c_[radius * np.cos(angles), radius * np.sin(angles)]) * 2) / 2
    points = np.r_[[np.rint(centre * 2) / 2], points]
    triangles = [[0, 1 + i, 2 + i] for i in range(k - 1)]
    if 2 * np.pi - (angles[-1] - angles[0]) < np.pi:
        triangles.append([0, k, 1])
    return points, np.array(triangles)


def is_partition(points, triangles) -> bool:
    """True when the fan's triangles are all counter-clockwise, turn less than pi each, and do not overlap."""
    offsets = points[1:] - points[0]
    angle = np.unwrap(np.arctan2(offsets[:, 1], offsets[:, 0]))
    turns = [np.arctan2(cross2(offsets[b - 1], offsets[c - 1]), offsets[b - 1] @ offsets[c - 1]) for _, b, c in triangles]
    return bool(np.all(np.linalg.norm(offsets, axis=1) >= 1) and np.all(np.diff(angle) > 0)
                and all(1e-3 < t < np.pi - 1e-3 for t in turns) and sum(turns) <= 2 * np.pi + 1e-9)  # fmt: skip


@settings(max_examples=40, deadline=None)
@given(fans())
def test_a_fan_covers_shared_edges_exactly_once(fan):
    points, triangles = fan
    if not is_partition(points, triangles):
        return  # snapping to the grid folded or collapsed a triangle
    W = H = 24
    clip = window_to_clip(points, W, H)
    count = coverage_count(clip, triangles, W, H)
    assert count.max() <= 1
    one_call = rasterize(clip, triangles, W, H)
    np.testing.assert_array_equal(one_call.covered, count == 1)
    centres = pixel_centres(W, H)
    # every pixel centre strictly inside a triangle is covered ...
    for tri in triangles:
        assert np.all(count[inside_convex(centres, points[tri], 1e-9) == 1] == 1)
    # ... and so is every centre exactly on an edge shared by two triangles (from the centre to a ring vertex)
    shared = {b for _, b, _ in triangles} & {c for _, _, c in triangles}
    for q in points[sorted(shared)]:
        edge, rel = q - points[0], centres - points[0]
        t = rel @ edge / (edge @ edge)
        on = (cross2(rel, edge) == 0) & (t > 1e-9) & (t < 1 - 1e-9)
        assert np.all(count[on] == 1)


def test_tie_rule_on_pixel_centres_exactly_on_edges():
    W = H = 8
    # a vertical shared edge at x = 4.5, through the centres of column 4 (vertices on the 1/256 grid)
    pts = np.array([[1.0, 1.0], [4.5, 1.0], [4.5, 7.0], [7.0, 1.0], [1.0, 7.0], [7.0, 7.0]])
    clip = window_to_clip(pts, W, H)
    left, right = np.array([[0, 1, 2], [0, 2, 4]]), np.array([[1, 3, 5], [1, 5, 2]])
    r = rasterize(clip, np.concatenate([left, right]), W, H)
    owner = r.owner.reshape(H, W)
    # window rows 1..6 are image rows 6..1; column 4 (centre x = 4.5) goes to the triangle on its right
    assert set(owner[1:7, 4]) <= {2, 3}
    assert set(owner[1:7, 3]) <= {0, 1} and -1 not in owner[1:7, 1:7]
    # a horizontal shared edge at y = 4.5 (window row 4 = image row 3) goes to the triangle above it (y up)
    pts = np.array([[1.0, 1.0], [7.0, 1.0], [7.0, 4.5], [1.0, 4.5], [7.0, 7.0], [1.0, 7.0]])
    below, above = np.array([[0, 1, 2], [0, 2, 3]]), np.array([[3, 2, 4], [3, 4, 5]])
    r = rasterize(window_to_clip(pts, W, H), np.concatenate([below, above]), W, H)
    owner = r.owner.reshape(H, W)
    assert set(owner[3, 1:7]) <= {2, 3}  # image row 3 = window y 4.5: the upper triangles
    assert set(owner[4, 1:7]) <= {0, 1}


def test_perspective_correct_barycentrics_by_hand():
    W = H = 4
    # window corners (0, 0), (4, 0), (0, 4) with w = 1, 2, 4: at the centre (0.5, 0.5) the screen-space
    # weights are (0.75, 0.125, 0.125); divided by w: (0.75, 0.0625, 0.03125), sum 27/32, so the
    # perspective-correct barycentrics are (24, 2, 1) / 27 = (8/9, 2/27, 1/27)
    clip = window_to_clip([[0, 0], [4, 0], [0, 4]], W, H, w=[1.0, 2.0, 4.0])
    r = rasterize(clip, np.array([[0, 1, 2]]), W, H)
    k = np.flatnonzero(r.pix == 3 * W + 0)[0]  # window (0.5, 0.5): bottom image row, first column
    np.testing.assert_allclose(r.bary[k], [8 / 9, 2 / 27, 1 / 27], rtol=1e-14)


def test_slope_of_one_over_w_by_hand():
    W = H = 4
    # the triangle above: 1/w is the plane through (0, 0, 1), (4, 0, 1/2), (0, 4, 1/4), q = 1 - x/8 - 3y/16,
    # |grad q|_1 = 5/16; at the centre (0.5, 0.5) q = 27/32 (the sum above), so the slope is 10/27 per pixel
    clip = window_to_clip([[0, 0], [4, 0], [0, 4]], W, H, w=[1.0, 2.0, 4.0])
    r = rasterize(clip, np.array([[0, 1, 2]]), W, H)
    k = np.flatnonzero(r.pix == 3 * W + 0)[0]
    assert r.inv_w_slope[k] == pytest.approx(10 / 27, rel=1e-13)
    row, col = np.divmod(r.pix, W)
    np.testing.assert_allclose(r.inv_w_slope, (5 / 16) / (1 - (col + 0.5) / 8 - 3 * (H - 1 - row + 0.5) / 16), rtol=1e-13)


def test_gradient_of_the_barycentrics_by_hand():
    """The triangle above: P = lambda / w = (1 - x/4 - y/4, x/8, y/16), S = sum P = 1 - x/8 - 3y/16, b = P / S.
    At (0.5, 0.5), S = 27/32 and grad b_0 = (grad P_0 - b_0 grad S) / S = ((-1/4 + 1/9), (-1/4 + 1/6)) 32/27
    = (-40/243, -24/243), the steepest of the three: |grad b_0| = 8 sqrt(34) / 243 per pixel (b_1: 0.160, b_2: 0.082)."""
    W = H = 4
    clip = window_to_clip([[0, 0], [4, 0], [0, 4]], W, H, w=[1.0, 2.0, 4.0])
    r = rasterize(clip, np.array([[0, 1, 2]]), W, H, bary_gradient=True)
    k = np.flatnonzero(r.pix == 3 * W + 0)[0]
    assert r.bary_gradient[k] == pytest.approx(8 * np.sqrt(34) / 243, rel=1e-13)
    assert rasterize(clip, np.array([[0, 1, 2]]), W, H).bary_gradient is None  # only when asked for


def test_gradient_of_the_barycentrics_bounds_finite_differences_on_a_clipped_plane():
    """Where the near plane clips a triangle its barycentrics come through the clipped corners' weights: the
    bound must still hold, against central differences of the original triangle's barycentrics."""
    scene = _plane_scene(eye=(0.3, 0.5, 2.0), size=(40.0, 40.0), subdivisions=1)
    clip = np.c_[drawn_mesh(scene).positions, np.ones(len(drawn_mesh(scene).positions))] @ mvp_matrix(scene).T
    tris = drawn_mesh(scene).triangles
    W, H = scene.camera.width, scene.camera.height
    r = rasterize(clip, tris, W, H, bary_gradient=True)

    def bary_at(t, x, y):  # window (x, y) -> perspective-correct barycentrics of triangle t (its corners have w > 0 or not)
        ndc = np.array([(2 * x / W - 1), (2 * y / H - 1)])
        # solve sum_i b_i (clip_xy_i - ndc w_i) = 0, sum b_i = 1 (the ray through the point meets the triangle there)
        c = clip[tris[t]]
        A = np.vstack([c[:, 0] - ndc[0] * c[:, 3], c[:, 1] - ndc[1] * c[:, 3], np.ones(3)])
        return np.linalg.solve(A, [0.0, 0.0, 1.0])

    rng = np.random.default_rng(3)
    clipped = np.flatnonzero(np.any(clip[tris][r.tri][:, :, 3] < scene.camera.near, axis=1))
    assert len(clipped) > 50
    for k in rng.choice(clipped, 50, replace=False):
        row, col = divmod(int(r.pix[k]), W)
        x, y, e = col + 0.5, H - 1 - row + 0.5, 1e-4
        np.testing.assert_allclose(bary_at(r.tri[k], x, y), r.bary[k], atol=1e-9)
        gx = (bary_at(r.tri[k], x + e, y) - bary_at(r.tri[k], x - e, y)) / (2 * e)
        gy = (bary_at(r.tri[k], x, y + e) - bary_at(r.tri[k], x, y - e)) / (2 * e)
        assert np.hypot(gx, gy).max() <= r.bary_gradient[k] * (1 + 1e-6)


@settings(max_examples=20, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-6, -1.5)), min_size=3, max_size=3))
def test_perspective_correct_barycentrics_solve_the_ray_triangle_problem(eye_points):
    P = np.array(eye_points)  # eye space: the camera at 0 looking down -z
    W, H, fov = 20, 16, 60.0
    n = np.cross(P[1] - P[0], P[2] - P[0])
    if np.linalg.norm(n) < 0.2 or abs(P[0] @ n) < 0.2 * np.linalg.norm(n):
        return  # tiny, or nearly edge-on: the barycentrics are ill-conditioned
    clip = np.c_[P, np.ones(3)] @ perspective(fov, W / H, 0.1, 50.0).T
    r = rasterize(clip, np.array([[0, 1, 2]]), W, H)
    row, col = np.divmod(r.pix, W)
    t = np.tan(np.radians(fov) / 2)
    ray = np.c_[((col + 0.5) * 2 / W - 1) * t * W / H, (1 - (row + 0.5) * 2 / H) * t, -np.ones(len(row))]
    # the hit X = s ray on the triangle's plane, and X = sum b_i P_i with sum b_i = 1: a 3x3 solve per pixel
    normal = np.cross(P[1] - P[0], P[2] - P[0])
    X = ray * ((P[0] @ normal) / (ray @ normal))[:, None]
    M = np.stack([P[0] - P[2], P[1] - P[2], normal], axis=1)  # X - P2 = b0 (P0 - P2) + b1 (P1 - P2) + 0 n
    b01 = np.linalg.solve(M, (X - P[2]).T).T[:, :2]
    bary = np.c_[b01, 1 - b01.sum(axis=1)]
    np.testing.assert_allclose(r.bary, bary, atol=1e-9)


def test_coverage_matches_the_analytic_silhouette_of_a_fine_sphere():
    scene = make_scene("sphere", pixels=80, slices=256, stacks=128)
    mesh_cov = mesh_raster(scene).covered
    hits = intersect(scene, uv=False, edge_limit=1.0)
    analytic_cov = np.zeros(80 * 80, dtype=bool)
    analytic_cov[hits.pix] = True
    differ = np.flatnonzero(mesh_cov != analytic_cov)
    # a 256-gon's sag is r (1 - cos(pi / 256)) = 7.5e-5 r, about 0.002 px here: only pixels at the outline
    assert len(differ) <= 10
    assert np.all(hits.edge_distance.ravel()[differ] < 0.05)
    # the coarse sphere differs much more (the check can fail)
    coarse = mesh_raster(make_scene("sphere", pixels=80, slices=8, stacks=4)).covered
    assert np.sum(coarse != analytic_cov) > 50


def _plane_scene(**kw):
    material = Material(v(0.1, 0.1, 0.1), v(0.7, 0.6, 0.5), v(0.5, 0.5, 0.5), 30.0)
    kw = {"eye": (0.3, 1.6, 2.4), "size": (3.0, 3.0), **kw}
    return make_scene("plane", material=material, pixels=48, **kw)


@pytest.mark.parametrize("light", [None, directional((-0.3, -1.0, -0.2))])
def test_mesh_and_analytic_plane_agree_on_common_pixels(light):
    scene = _plane_scene(light=light, subdivisions=3)
    mesh, ana = mesh_expectation(scene), analytic_expectation(scene)
    common = mesh.coverage & ana.coverage
    assert common.sum() > 0.3 * common.size and np.sum(mesh.coverage != ana.coverage) <= 4 * 48
    np.testing.assert_allclose(mesh.image[common], ana.image[common], atol=1e-12)


def test_a_plane_behind_the_camera_is_clipped_at_the_near_plane():
    # a 40 x 40 plane seen from 0.5 above it: most of it is behind the camera
    scene = _plane_scene(eye=(0.3, 0.5, 2.0), size=(40.0, 40.0), subdivisions=3)
    r = mesh_raster(scene)
    mesh, ana = mesh_expectation(scene), analytic_expectation(scene)
    assert np.all(np.isfinite(mesh.image)) and np.all(r.bary >= -1e-9) and np.allclose(r.bary.sum(1), 1.0)
    common = mesh.coverage & ana.coverage
    assert common.sum() > 0.4 * common.size
    np.testing.assert_allclose(mesh.image[common], ana.image[common], atol=1e-11)
    # without clipping the plane's corners behind the eye would project to the wrong side
    assert np.sum(mesh.coverage != ana.coverage) <= 4 * 48


def test_nothing_in_view_gives_an_empty_raster():
    clip = window_to_clip([[100, 100], [120, 100], [100, 120]], 16, 16)
    r = rasterize(clip, np.array([[0, 1, 2]]), 16, 16)
    assert not r.covered.any() and len(r.pix) == 0 and r.bary.shape == (0, 3)


def test_depth_test_keeps_the_nearest_and_the_first_on_a_tie():
    W = H = 8
    quad = [[0, 0], [8, 0], [8, 8], [0, 8]]
    near = window_to_clip(quad, W, H, z=-0.5)
    far = window_to_clip(quad, W, H, z=0.5)
    clip = np.r_[far, near]
    tris = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    owner = rasterize(clip, tris, W, H).owner
    assert set(owner) == {2, 3}  # the near quad, drawn second, wins everywhere
    same = rasterize(np.r_[near, near], tris, W, H).owner
    assert set(same) == {0, 1}  # equal depth: the first drawn stays (GL_LESS)


def test_a_vertex_at_w_zero_draws_nothing():
    """A collapsed transform (a corner at the clip space origin) draws nothing and warns nothing."""
    clip = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0],  # w = 0
                     [-0.5, -0.5, 0.0, 1.0], [0.5, -0.5, 0.0, 1.0], [-0.5, 0.5, 0.0, 1.0]])  # fmt: skip
    with np.errstate(all="raise"):
        r = rasterize(clip, np.arange(6).reshape(2, 3), 32, 32)
    assert set(np.unique(r.tri)) == {1}  # only the healthy triangle is drawn


def test_a_triangle_beyond_the_guard_band_draws_its_visible_part():
    """A corner at x = 1e9 w (window x near 5e8 px, beyond the fixed-point range) is clipped to the guard band,
    as GL draws it: by hand, the triangle (-0.5, -0.5), (1e9, -0.5), (-0.5, 0.5) covers x >= -0.5 and
    -0.5 <= y <= 0.5 - 3e-5 of the viewport, which on 32 x 32 pixels is columns 8-31 of rows 8-23
    (window y = 24 - 5e-4 px at the top edge, above the centres of row 23)."""
    clip = np.array([[-0.5, -0.5, 0.0, 1.0], [1e9, -0.5, 0.0, 1.0], [-0.5, 0.5, 0.0, 1.0]])
    with np.errstate(all="raise"):
        r = rasterize(clip, np.arange(3).reshape(1, 3), 32, 32)
    covered = (r.owner >= 0).reshape(32, 32)
    expected = np.zeros((32, 32), bool)
    expected[8:24, 8:32] = True
    assert np.array_equal(covered, expected)
    # the clipped corners keep the perspective-correct weights of the original triangle
    assert np.all(r.bary >= -1e-12) and np.allclose(r.bary.sum(axis=1), 1.0)


ROOT = Path(__file__).resolve().parents[2]
ROUNDING_CASES = [*load_cases(ROOT / "cases"), load_case(ROOT / "tests" / "backends" / "data" / "cube_fold.toml")]


@pytest.mark.parametrize("case", ROUNDING_CASES, ids=[c.name for c in ROUNDING_CASES])
def test_alternatives_hold_every_pixel_that_rounding_decides_otherwise(case):
    """A rasteriser that places the vertices up to band / 2 pixels elsewhere on each axis (less than the band
    from where they are) is a legal one: every pixel where its visible triangle differs from ours must be an
    alternative with that triangle, or a silhouette pixel where it shows the background.

    Each position moves as one, as in a GPU that snaps a vertex the same way in every triangle; positions
    that differ by rounding only (a seam of the torus) move together. cube_fold is a crease at the outline
    that the rule before it missed (as it missed two pixels of case 10).
    """
    mesh, W, H = drawn_mesh(case.scene), case.scene.camera.width, case.scene.camera.height
    clip = np.c_[mesh.positions, np.ones(len(mesh.positions))] @ mvp_matrix(case.scene).T
    ours = rasterize(clip, mesh.triangles, W, H, EDGE_BAND)
    listed = set(zip(ours.alt_pix.tolist(), ours.alt_tri.tolist()))
    _, position = np.unique(np.round(mesh.positions, 9), axis=0, return_inverse=True)
    for seed in range(4):
        shift = np.random.default_rng(seed).uniform(-0.5, 0.5, (position.max() + 1, 2))[position.ravel()] * EDGE_BAND
        moved = clip.copy()
        moved[:, 0] += shift[:, 0] * (2 / W) * clip[:, 3]
        moved[:, 1] += shift[:, 1] * (2 / H) * clip[:, 3]
        theirs = rasterize(moved, mesh.triangles, W, H, EDGE_BAND).owner
        changed = np.flatnonzero(theirs != ours.owner)
        unlisted = [(int(p), int(theirs[p])) for p in changed
                    if not (np.isin(p, ours.bg_alt_pix) if theirs[p] < 0 else (p, theirs[p]) in listed)]  # fmt: skip
        assert not unlisted, f"seed {seed}: (pixel, triangle) decided otherwise and not an alternative: {unlisted}"


def test_a_sliver_that_snaps_to_zero_area_is_an_alternative_where_another_rounding_draws_it():
    """A sliver 0.001 px thin snaps to a line (zero area) and covers nothing here; with its apex snapped one
    step higher it covers the pixel centres on its base. Those pixels must already be alternatives with it
    (it is a "ghost"), and it never owns a pixel. A triangle of zero area before snapping is not drawn at all.
    """
    W = H = 16
    quad = window_to_clip([[0, 0], [16, 0], [16, 16], [0, 16]], W, H, z=0.5)
    sliver = window_to_clip([[0.3, 8.5], [15.7, 8.5], [8.0, 8.5 + 0.001]], W, H, z=-0.5)
    flat = window_to_clip([[0.3, 4.5], [15.7, 4.5], [8.0, 4.5]], W, H, z=-0.5)  # zero area in floats too
    tris = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [7, 8, 9]])
    clip = np.r_[quad, sliver, flat]
    with np.errstate(all="raise"):
        ours = rasterize(clip, tris, W, H, EDGE_BAND)
    assert set(np.unique(ours.tri)) == {0, 1}
    ghost_pixels = set(ours.alt_pix[ours.alt_tri == 2].tolist())
    assert 3 not in set(ours.alt_tri.tolist())
    moved = clip.copy()
    moved[6, 1] += 1.2 / SUBPIXEL * (2 / H)  # the apex one snapping step higher
    theirs = rasterize(moved, tris, W, H, EDGE_BAND)
    drawn = set(theirs.pix[theirs.tri == 2].tolist())
    assert len(drawn) == 16  # the centres x = 0.5 ... 15.5 on y = 8.5, given to the sliver by the tie rule
    assert drawn <= ghost_pixels
    assert np.all(np.isfinite(ours.alt_bary))


@pytest.mark.parametrize("gap, tied, slack", [(1e-9, True, 0.0), (2.0**-21, True, 0.0), (1e-4, False, 0.0),
                                              (1e-4, True, 2e-4)])  # fmt: skip
def test_surfaces_within_rounding_of_the_same_depth_are_alternatives_everywhere(gap, tied, slack):
    """Two quads, the far one drawn first, ``gap`` apart in window depth: within DEPTH_TIE a GPU may show either at
    every pixel, not only next to edges; farther apart, the near one only, unless the vertices' own depth may be off
    by more (``depth_slack``, error model item 8b)."""
    W = H = 8
    quad = [[0, 0], [8, 0], [8, 8], [0, 8]]
    far, near = window_to_clip(quad, W, H, z=2 * gap), window_to_clip(quad, W, H, z=0.0)
    r = rasterize(np.r_[far, near], np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]), W, H, EDGE_BAND,
                  depth_slack=slack)  # fmt: skip
    assert set(r.tri) == {2, 3}
    far_alternatives = set(r.alt_pix[r.alt_tri < 2].tolist())
    assert far_alternatives == (set(range(W * H)) if tied else set())
    assert r.alt_tie.any() == tied  # pixels that no edge passes near are alternatives by their depth alone


def test_a_triangle_of_zero_area_that_snapping_opens_has_undefined_barycentrics():
    """Three corners on one line, ``y = 8.5 + s (x - 8)`` with ``256 * 8 s = -0.75``, snap to (0, 2177),
    (3072, 2176), (2048, 2176) in 1/256 px: an area, and the tie rule gives it the centres on y = 8.5 between
    x = 8 and 12. GL divides the interpolation by the unsnapped area, 0: those fragments are undefined, and
    their barycentrics are finite stand-ins (a case author's OBJ with such slivers made NaN tolerances).
    """
    W = H = 16
    s = -0.75 / 2048
    clip = window_to_clip([[0.0, 8.5 - 8 * s], [12.0, 8.5 + 4 * s], [8.0, 8.5]], W, H)
    with np.errstate(all="raise"):
        r = rasterize(clip, np.array([[0, 1, 2]]), W, H, EDGE_BAND)
    assert r.pix.tolist() == [7 * W + 8, 7 * W + 9, 7 * W + 10, 7 * W + 11]
    assert r.undefined.all() and np.all(np.isfinite(r.bary))
    assert len(r.alt_pix) and r.alt_undefined.all() and np.all(np.isfinite(r.alt_bary))


def _grid_with_slivers(path: Path, n: int = 4) -> None:
    """An n x n grid of quads in y = 0, each with a triangle of zero area on its edge along +x."""
    vs, fs = [], []
    for i in range(n):
        for j in range(n):
            x, z = -1 + 2 * i / n, -1 + 2 * j / n
            base = len(vs) + 1
            vs += [(x, z), (x + 2 / n, z), (x, z + 2 / n), (x + 2 / n, z + 2 / n), (x + 1 / n, z)]
            a, b, c, d, m = range(base, base + 5)
            fs += [(a, c, b), (b, c, d), (a, b, m)]
    path.write_text("".join(f"v {x} 0 {z}\n" for x, z in vs) + "".join(f"f {a} {b} {c}\n" for a, b, c in fs))


@pytest.mark.parametrize("n, eye, pixels, shading", [(4, (0.3, 2.5, 3.0), 32, "phong"),
                                                     (7, (-0.4, 3.1, 1.3), 64, "gouraud")])  # fmt: skip
def test_a_mesh_with_triangles_of_zero_area_has_a_finite_expectation(tmp_path, n, eye, pixels, shading):
    """The slivers' fragments whose colour is undefined are don't-care, and no floating-point warning reaches the
    console (before: "divide by zero" and a tolerance of NaN at a judged pixel). With 7 cells a side the corners
    are on one line but for float64's rounding: barycentrics of 2e11 had made a judged pixel's tolerance 6e8 (a
    diff reviewer's); item 7e at its cap makes them undefined too."""
    _grid_with_slivers(tmp_path / "grid.obj", n)
    scene = make_scene("mesh", shading, mesh_path=str(tmp_path / "grid.obj"), eye=eye, pixels=pixels)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        exp = mesh_expectation(scene)
    r, mask = exp.raster, exp.mask.reshape(-1)
    assert np.all(mask[r.alt_pix[r.alt_undefined]] != 0) and np.all(mask[r.pix[r.undefined]] != 0)
    assert np.count_nonzero(exp.mask == MASK_CODES["degenerate"]) or r.alt_undefined.any()
    assert exp.tolerance[exp.mask == 0].max() < 1e-3
