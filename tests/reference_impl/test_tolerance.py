"""The error model (reference_impl.tolerance) at hand-computed points, and its basic properties."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from refimpl_scenes import make_scene, point, shipped_cases, v

from reference_impl import geometry
from reference_impl.expectation import drawn_mesh, mesh_raster, mvp_matrix
from reference_impl.tolerance import (
    EPS_DIR,
    EPS_EDOTR,
    U,
    interpolation_error,
    pow_relative_error,
    projected_rounding,
    ray_cast_chord_error,
    ray_cast_normal_error,
    specular_factor_error,
)


def test_pow_relative_error_at_one_with_a_high_exponent():
    # x = 1, s = 1000: t = s log2 x = 0 and x >= 0.5, so log2 contributes 2^-21:
    # ln2 * 1000 * 2^-21 + 3 * 2^-23 = 3.305183e-4 + 3.576e-7 = 3.308759e-4
    assert pow_relative_error(np.array(1.0), 1000.0) == pytest.approx(math.log(2) * 1000 * 2**-21 + 3 * 2**-23, rel=1e-14)
    assert pow_relative_error(np.array(1.0), 1000.0) == pytest.approx(3.308759e-4, rel=1e-6)


def test_pow_relative_error_below_one_half():
    # x = 1/4, s = 2: log2 x = -2, t = 4; x < 0.5 so log2 has 3 ULP = 3 * 2^-23 * |log2 x| = 6 * 2^-23:
    # ln2 * (2 * 6 * 2^-23 + 4 * 2^-24) + (3 + 2 * 4) * 2^-23 = (14 ln2 + 11) * 2^-23 = 2.468116e-6
    assert pow_relative_error(np.array(0.25), 2.0) == pytest.approx((14 * math.log(2) + 11) * 2**-23, rel=1e-14)
    assert pow_relative_error(np.array(0.25), 2.0) == pytest.approx(2.468116e-6, rel=1e-6)


def test_pow_relative_error_grows_with_the_exponent():
    x = np.linspace(0.01, 1.0, 50)
    assert np.all(pow_relative_error(x, 100.0) > pow_relative_error(x, 10.0))


def test_specular_factor_error_covers_its_input_error_and_is_zero_far_below_zero():
    x = np.linspace(-0.5, 1.0, 301)
    for s in (0.5, 1.0, 20.0, 1000.0):
        err = specular_factor_error(x, s)
        assert np.all(err >= 0)
        assert np.all(err[x <= -EPS_EDOTR] == 0.0)  # clamp(x) = 0 whatever the rounding
        f = np.power(np.clip(x, 0, 1), s)
        moved = np.power(np.clip(x + EPS_EDOTR, 0, 1), s)
        assert np.all(err >= moved - f)  # an input off by EPS_EDOTR is inside the bound


def test_projected_rounding_by_hand():
    """Item 8b, ``K = u (f + max(W, H) / 2) R``: with f + W/2 = 2^10 and R = 2^12 it is 2^-24 2^10 2^12 = 1/4,
    so a vertex at view depth 2 may move by 1/8 px."""
    assert projected_rounding(4096.0, 768.0, 256.0) == 0.25


@pytest.mark.parametrize("name", ["far_model_mesh", "far_outline", "cube_fold"])
def test_a_float32_vertex_transform_stays_within_item_8b(name):
    """A GPU's gl_Position = MVP * p in float32 (model-space p and MVP rounded, float32 products), emulated with
    NumPy: each unclipped vertex's window position moves by at most K / w of :func:`coordinate_rounding`
    (measured: up to 0.24 of it on random cases with a model at x = 3000)."""
    from conformance.cases import load_case
    from reference_impl.expectation import coordinate_rounding

    scene = load_case(Path(__file__).resolve().parents[1] / "backends" / "data" / f"{name}.toml").scene
    cam = scene.camera
    positions = np.c_[drawn_mesh(scene).positions, np.ones(len(drawn_mesh(scene).positions))]
    exact = positions @ mvp_matrix(scene).T
    f32 = (positions.astype(np.float32) @ mvp_matrix(scene).astype(np.float32).T).astype(np.float64)
    window = lambda c: np.c_[(c[:, 0] / c[:, 3] + 1) * cam.width / 2, (c[:, 1] / c[:, 3] + 1) * cam.height / 2]
    front = exact[:, 3] > cam.near
    moved = np.abs(window(f32) - window(exact))[front].max(axis=1)
    rounding = coordinate_rounding(scene, "model").displacement
    assert np.all(moved <= rounding / exact[front, 3])


def test_unit_roundoff_is_float32s():
    assert U == np.finfo(np.float32).eps / 2


def interpolate_from_the_window_origin(scene, values=None):
    """Emulate llvmpipe interpolating a varying in float32 at every covered pixel.

    Per triangle, from float32 window positions and ``w``: the planes ``f0 + fx x + fy y``
    of ``value / w`` and ``1 / w``, set up from float32 differences, with ``f0``
    extrapolated to the window origin; at the pixel, their quotient. ``values`` (V,) are
    the vertex values (default: the constant 0.7). Returns the emulated and the exact
    value at each covered pixel, and the raster.
    """
    f32 = np.float32
    r = mesh_raster(scene)
    mesh = drawn_mesh(scene)
    values = np.full(len(mesh.positions), 0.7) if values is None else np.asarray(values)
    clip = (np.c_[mesh.positions, np.ones(len(mesh.positions))] @ mvp_matrix(scene).T).astype(f32)
    W, H = scene.camera.width, scene.camera.height
    w = clip[:, 3]
    xw, yw = (clip[:, 0] / w + f32(1)) * f32(W / 2), (clip[:, 1] / w + f32(1)) * f32(H / 2)
    corners = mesh.triangles[r.tri]
    (x0, x1, x2), (y0, y1, y2) = ([c[corners[:, i]] for i in range(3)] for c in (xw, yw))
    row, col = np.divmod(r.pix, W)
    X, Y = (col + 0.5).astype(f32), (H - 1 - row + 0.5).astype(f32)
    det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)

    def plane(v):
        d1, d2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
        fx = (d1 * (y2 - y0) - d2 * (y1 - y0)) / det
        fy = (d2 * (x1 - x0) - d1 * (x2 - x0)) / det
        return (v[:, 0] - fx * x0 - fy * y0) + fx * X + fy * Y

    got = plane(values.astype(f32)[corners] / w[corners]) / plane(f32(1) / w[corners])
    exact = np.einsum("ni,ni->n", r.bary, values[corners])
    return got.astype(np.float64), exact, r


def interpolate_constant_from_the_window_origin(scene, value: float = 0.7):
    """:func:`interpolate_from_the_window_origin` of a constant: the relative error at each pixel, and the raster."""
    got, _, r = interpolate_from_the_window_origin(scene, np.full(len(drawn_mesh(scene).positions), value))
    return np.abs(got - float(np.float32(value))) / value, r


def test_interpolation_error_covers_float32_planes_from_the_window_origin():
    """Item 7c against an emulation of how llvmpipe interpolates, on the shipped tessellations seen from many sides.

    EPS_DIR alone is exceeded (up to 16x) on triangles seen edge-on next to the outline; with
    the term, the emulated error stays within the bound. (Slivers thinner than 0.1 px, whose
    float32 set-up cancels, need item 7e as well: the next test.)
    """
    rng = np.random.default_rng(7)
    meshes = [c.scene for c in shipped_cases() if c.scene.surface.kind in ("sphere", "mesh")]
    worst_plain, worst = 0.0, 0.0
    for k in range(12):
        scene = meshes[k % len(meshes)]
        eye = rng.normal(size=3)
        world = geometry.model_matrix(rotate_axis=tuple(rng.normal(size=3)), rotate_deg=float(rng.uniform(-180, 180)),
                                      scale=tuple(rng.uniform(0.6, 1.6, 3)))  # fmt: skip
        scene = replace(scene, camera=replace(scene.camera, eye=rng.uniform(2.2, 6) * eye / np.linalg.norm(eye)), world=world)
        rel, r = interpolate_constant_from_the_window_origin(scene)
        worst_plain = max(worst_plain, rel.max() / EPS_DIR)
        worst = max(worst, np.max(rel / (EPS_DIR + interpolation_error(r.inv_w_slope, scene.camera.width, scene.camera.height))))
    assert worst_plain > 2, "no view made the term matter: the test would not see it missing"
    assert worst <= 1, f"the emulated interpolation exceeds the bound by {worst:.2f}x"


def fan_of_slivers(path, n=1024):
    """A disc of radius 0.9 made of ``n`` triangles that meet at its centre (a stress run's mesh), as OBJ."""
    angle = 2 * np.pi * np.arange(n) / n
    ring = np.stack([0.9 * np.cos(angle), 0.1 * np.sin(3 * angle), 0.9 * np.sin(angle)], 1)
    positions = np.concatenate([[[0.0, 0.0, 0.0]], ring])
    triangles = np.array([[0, 1 + (k + 1) % n, 1 + k] for k in range(n)])
    mesh = geometry.Mesh(positions, np.tile([0.0, 1.0, 0.0], (n + 1, 1)), 0.5 + 0.5 * positions[:, [0, 2]] / 0.9, triangles)
    geometry.save_obj(mesh, path)
    return path


def test_setup_error_covers_float32_planes_on_slivers(tmp_path):
    """Item 7e against the same emulation, on a disc of 1024 slivers (L_max / h_min up to ~2000) seen from many sides,
    with vertex values that vary like Gouraud colours: within the bound, which is exceeded without the term."""
    from reference_impl.scene import Surface
    from reference_impl.tolerance import setup_error

    base = next(c.scene for c in shipped_cases() if c.scene.surface.kind == "mesh")
    surface = Surface("mesh", mesh_path=str(fan_of_slivers(tmp_path / "fan.obj")))
    rng = np.random.default_rng(3)
    worst_without, worst = 0.0, 0.0
    for k in range(16):
        eye = rng.normal(size=3)
        world = geometry.model_matrix(rotate_axis=tuple(rng.normal(size=3)), rotate_deg=float(rng.uniform(-180, 180)),
                                      scale=tuple(rng.uniform(0.6, 1.6, 3)))  # fmt: skip
        camera = replace(base.camera, eye=rng.uniform(2.5, 6) * eye / np.linalg.norm(eye), width=96, height=96)
        scene = replace(base, camera=camera, world=world, surface=surface)
        mesh = drawn_mesh(scene)
        values = 0.5 + 0.3 * mesh.positions[:, 0] - 0.2 * mesh.positions[:, 2]  # smooth, as vertex colours are
        got, exact, r = interpolate_from_the_window_origin(scene, values)
        corners = mesh.triangles[r.tri]
        w = (np.c_[mesh.positions, np.ones(len(mesh.positions))] @ mvp_matrix(scene)[3])[corners]
        per_w = values[corners] / w
        spread = (per_w.max(axis=1) - per_w.min(axis=1)) * np.einsum("ni,ni->n", r.bary, w)
        err = np.abs(got - exact)
        others = (EPS_DIR + interpolation_error(r.inv_w_slope, 96, 96)) * np.abs(values[corners]).max(axis=1)
        worst_without = max(worst_without, np.max(err / others))
        worst = max(worst, np.max(err / (others + setup_error(r.aspect) * spread)))
    assert worst_without > 1, "no view made the term matter: the test would not see it missing"
    assert worst <= 1, f"the emulated interpolation exceeds the bound by {worst:.2f}x"


def test_linear_footprint_counts_the_texel_across_a_centre_line():
    """Found by a stress run: a 2-texel column, clamped, looked up just below the centre line of the first texel.

    At v = 0.25 - 1e-5 (texel coordinate 0.49998) a linear lookup blends texel 0 with itself (the clamp), range 0;
    a lookup 2^-8 texel higher blends texels 0 and 1: the range is their difference.
    """
    from reference_impl import texture as tex
    from reference_impl.scene import Texture

    texture = Texture(np.array([[[0.9, 0.1, 0.4]], [[0.8, 0.5, 0.2]]]), "linear", "clamp")
    uv = np.array([[0.5, 0.25 - 1e-5]])
    np.testing.assert_array_equal(tex.linear_footprint_range(texture, uv), [[0.0, 0.0, 0.0]])
    np.testing.assert_allclose(tex.linear_footprint_range(texture, uv, 2.0**-8), [[0.1, 0.4, 0.2]], rtol=1e-12)


def test_a_footprint_box_wider_than_a_texel_sees_every_texel_in_it():
    """A stress review's sphere at x = 3000: a box 44 texels wide on a checker of period 4, whose corners all fell
    on one colour; the range was 0 and the texture added nothing to the tolerance (Mitsuba failed at 657x)."""
    from reference_impl import texture as tex
    from reference_impl.scene import Texture

    texels = tex.checker((200, 1), ((0.9, 0.5, 0.1), (0.5, 0.3, 0.8)), texels_per_cell=2)  # 400 x 2, period 4
    for wrap in ("repeat", "clamp"):
        texture = Texture(texels, "linear", wrap)
        uv = np.array([[0.5 + 0.25 / 400, 0.5]])  # a texel centre, so that the corners x +- 44 are centres too
        np.testing.assert_allclose(tex.linear_footprint_range(texture, uv, 44.0), [[0.4, 0.2, 0.7]], rtol=1e-12)
        assert tex.nearest_boundary_ambiguous(Texture(texels, "nearest", wrap), uv, 44.0).all()


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**31), filt=st.sampled_from(["linear", "nearest"]), wrap=st.sampled_from(["repeat", "clamp"]),
       fraction=st.floats(0.0, 40.0), shape=st.tuples(st.integers(1, 9), st.integers(1, 9)))  # fmt: skip
def test_every_texel_a_lookup_within_the_box_uses_is_within_the_footprint_range(seed, filt, wrap, fraction, shape):
    """The texels a lookup moved by up to ``fraction`` texels along each axis blends (linear) or lands on (nearest),
    listed by brute force on a grid finer than a texel, lie within the range at ``uv`` (nearest: differ only where
    the lookup is called ambiguous)."""
    from reference_impl import texture as tex
    from reference_impl.scene import Texture

    rng = np.random.default_rng(seed)
    texture = Texture(rng.integers(0, 3, (*shape[::-1], 3)) / 2.0, filt, wrap)  # few levels: equal texels are common
    uv = rng.uniform(-1.0, 2.0, (1, 2))
    # spaced under one texel, ends included (pulled in by 1e-9 so that rounding cannot step out of the box)
    steps = np.linspace(-fraction, fraction, 2 * int(np.ceil(fraction)) + 3) * (1 - 1e-9)
    moved = uv + np.stack(np.meshgrid(steps, steps), axis=-1).reshape(-1, 2) / np.array(shape)
    if filt == "linear":
        used = np.concatenate(tex._linear_corners(texture, moved)[:4])  # every texel every moved lookup blends
        reach = tex.linear_footprint_range(texture, uv, fraction)
        assert np.all(used.max(axis=0) - used.min(axis=0) <= reach + 1e-12)
    else:
        landed = tex.sample_nearest(texture, moved)
        if np.any(landed != landed[:1]):
            assert tex.nearest_boundary_ambiguous(texture, uv, fraction).all()


def cast_sphere_in_float32(o: np.ndarray, d: np.ndarray, radius: float) -> np.ndarray:
    """Emulate Mitsuba 3's float32 ray-sphere intersection (``sphere.cpp``, diff variants): the unit normals.

    The origin moves to the plane through the centre across the ray, the quadratic is
    solved there in the stable form ``q = -(B + sign(B) sqrt(B^2 - 4AC)) / 2``, and the
    normal is ``normalize(o + t d)`` (centre at 0). ``d`` is unit in world space; inside
    an instance with a scale its object-space length is not 1.
    """
    f32 = np.float32
    o, d, r = o.astype(f32), d.astype(f32), f32(radius)
    plane_t = -np.sum(o * d, axis=1) / np.sqrt(np.sum(d * d, axis=1))
    o2 = o + plane_t[:, None] * d
    A, B, C = np.sum(d * d, axis=1), f32(2) * np.sum(o2 * d, axis=1), np.sum(o2 * o2, axis=1) - r * r
    root = np.sqrt(np.maximum(B * B - f32(4) * A * C, f32(0)))
    q = f32(-0.5) * (B + np.copysign(root, B))
    t = np.minimum(q / A, C / q) + plane_t
    p = o + t[:, None] * d
    return (p / np.sqrt(np.sum(p * p, axis=1))[:, None]).astype(np.float64)


def test_ray_cast_normal_error_covers_a_float32_sphere_intersection():
    """Item 7d against an emulation of Mitsuba's float32 sphere, centre to grazing rays, 2 to 20 radii away, scaled.

    EPS_DIR alone is exceeded (over 100x) next to the outline; with the term the emulated error stays within 0.7 of it,
    and without its part for scaled directions it would be 4x over.
    """
    rng = np.random.default_rng(3)
    worst_plain, worst = 0.0, 0.0
    for distance in (2.0, 3.5, 8.0, 20.0):
        o = np.array([0.0, 0.0, distance]) + rng.normal(scale=0.1, size=3)
        r = 1.0
        # directions towards points on the sphere's silhouette disc, the last ones nearly grazing
        s = np.concatenate([rng.uniform(0, 1, 2000), 1 - 10.0 ** rng.uniform(-9, -2, 2000)])
        phi = rng.uniform(0, 2 * np.pi, len(s))
        axis = -o / np.linalg.norm(o)
        u = np.cross(axis, [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(axis, u)
        tan_max = r / np.sqrt(o @ o - r * r)  # the silhouette cone
        d = axis + tan_max * s[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
        scale = rng.choice([1.0, 1.0, 0.6, 1.6], len(d))  # the direction's length in an instance's object space
        d *= (scale / np.linalg.norm(d, axis=1))[:, None]
        b = d @ o
        a = np.sum(d * d, axis=1)
        disc = b * b - a * (o @ o - r * r)
        t = (-b - np.sqrt(disc)) / a
        exact = (o + t[:, None] * d) / r
        with np.errstate(invalid="ignore", divide="ignore"):  # float32 misses a few of the grazing rays
            err = np.linalg.norm(cast_sphere_in_float32(np.broadcast_to(o, d.shape), d, r) - exact, axis=1)
        bound = EPS_DIR + ray_cast_normal_error(np.sqrt(disc / a), float(np.linalg.norm(o)), r, scale)
        # Rays whose bound passes 1e-3 meet the sphere within 1e-4 r of tangency: at up to 512 px and 20 radii
        # away, inside the silhouette band (2^-7 px), where the mask, not the tolerance, decides.
        kept = bound < 1e-3
        worst_plain, worst = max(worst_plain, err[kept].max() / EPS_DIR), max(worst, np.max((err / bound)[kept]))
    assert worst_plain > 2, "no ray made the term matter: the test would not see it missing"
    assert worst <= 1, f"the emulated intersection exceeds the bound by {worst:.2f}x"


def test_ray_cast_chord_error_covers_where_a_float32_sphere_hits_or_misses():
    """Item 7d's bound on h^2 against the emulated float32 caster's hit-or-miss, rays either side of the outline.

    Under an instance scale of 0.01 (a unit ray 100 long in the sphere's frame, a stress review's case) the
    float32 discriminant cancels: rays flip up to a few 1e-3 of h^2 from the outline, far beyond the ray line's
    own part of the bound, and within the whole of it.
    """
    rng = np.random.default_rng(5)
    f32 = np.float32
    worst, worst_line_only, flips = 0.0, 0.0, 0
    for distance, scale in ((1.8, 100.0), (1.8, 1.0), (3.0, 1.6), (6.0, 0.6), (2.5, 30.0)):
        o = np.array([0.0, 0.0, distance]) + rng.normal(scale=0.05, size=3)
        r = 1.0
        axis = -o / np.linalg.norm(o)
        u = np.cross(axis, [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(axis, u)
        tan_max = r / np.sqrt(o @ o - r * r)
        s = 1 + rng.uniform(-1, 1, 20000) * 10.0 ** rng.uniform(-8, -1, 20000)  # either side of the silhouette cone
        phi = rng.uniform(0, 2 * np.pi, len(s))
        d = axis + tan_max * s[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
        d *= (scale / np.linalg.norm(d, axis=1))[:, None]
        h2 = r * r - (o @ o - (d @ o) ** 2 / np.sum(d * d, axis=1))  # exact, float64: hit where > 0
        # the caster of cast_sphere_in_float32: origin moved to the centre's plane, then B^2 - 4AC
        o32, d32 = o.astype(f32), d.astype(f32)
        plane_t = -np.sum(o32 * d32, axis=1) / np.sqrt(np.sum(d32 * d32, axis=1))
        o2 = o32 + plane_t[:, None] * d32
        A, B, C = np.sum(d32 * d32, axis=1), f32(2) * np.sum(o2 * d32, axis=1), np.sum(o2 * o2, axis=1) - f32(r * r)
        flipped = (B * B - f32(4) * A * C >= 0) != (h2 > 0)
        flips += int(flipped.sum())
        if flipped.any():
            bound = ray_cast_chord_error(float(np.linalg.norm(o)), r, scale)
            line_only = ray_cast_chord_error(float(np.linalg.norm(o)), r, 1.0)  # the ray line's part, no scale
            worst = max(worst, np.abs(h2[flipped]).max() / bound)
            worst_line_only = max(worst_line_only, np.abs(h2[flipped]).max() / line_only)
    assert flips > 50, "no ray flipped: the test would not see the bound missing"
    assert worst_line_only > 1, "without the scale's part the bound would hold: the test would not see it missing"
    assert worst <= 1, f"a float32 hit-or-miss lies {worst:.2f}x beyond the bound"


def test_degenerate_inputs_give_capped_bounds_not_infinite_or_nan_tolerances():
    # an infinite or nan tolerance would leave the pixel unjudged without saying so
    np.testing.assert_array_equal(interpolation_error(np.array([np.nan, np.inf, 1.0]), 256, 128), [1.0, 1.0, 4 * U * 256])
    np.testing.assert_array_equal(ray_cast_normal_error(np.array([0.0, np.nan]), 3.0, 1.0), [2.0, 2.0])


@settings(max_examples=200, deadline=None)
# corners on a grid of 1/64 px: the test of every pixel is exact there (3e-23 px off a line, its own rounding
# put a line of pixels far beyond the triangle inside it)
@given(st.lists(st.integers(-20 * 64, 80 * 64).map(lambda k: k / 64), min_size=6, max_size=6),
       st.sampled_from([0.0, 2.0**-7, 0.5]), st.booleans())  # fmt: skip
def test_pixels_in_a_triangle_are_those_a_test_of_every_pixel_finds(xy, margin, sliver):
    from reference_impl.tolerance import pixels_in_triangle

    v = np.array(xy).reshape(3, 2)
    if sliver:
        v[2] = v[1] + (v[0] - v[1]) * 1e-3 + 1e-4
    W, H = 40, 30
    ys, xs = np.mgrid[0:H, 0:W]
    P = np.stack([xs.ravel() + 0.5, ys.ravel() + 0.5], axis=1)
    orient = np.sign((v[1, 0] - v[0, 0]) * (v[2, 1] - v[0, 1]) - (v[1, 1] - v[0, 1]) * (v[2, 0] - v[0, 0]))
    inside, near = np.full(len(P), orient != 0), np.zeros(len(P), dtype=bool)  # a flat triangle: its margin only
    for p, q in ((v[0], v[1]), (v[1], v[2]), (v[2], v[0])):
        e = q - p
        inside &= orient * (e[0] * (P[:, 1] - p[1]) - e[1] * (P[:, 0] - p[0])) >= 0
        t = np.clip(((P - p) @ e) / max(float(e @ e), 1e-300), 0, 1)
        near |= np.hypot(*(P - p - t[:, None] * e).T) <= margin
    want = (H - 1 - ys.ravel()) * W + xs.ravel()
    assert sorted(pixels_in_triangle(v, margin, W, H)) == sorted(want[inside | near])


def test_a_clipper_sliver_is_found_where_an_edge_passes_a_viewport_corner():
    """Item 7f: a triangle reaching beyond the viewport that holds its corner (0, 0), and whose edge passes near
    it, clips to a polygon with a short side, and the fan triangles on it are slivers: the nearer, the thinner
    and the worse. Where the corner lies outside the triangle, or the edge passes far from it, there is none."""
    from reference_impl.tolerance import clip_slivers

    def in_clip_space(xw, yw):  # window coordinates of a 256 x 256 image, at w = 1
        return np.stack([np.array(xw) / 128 - 1, np.array(yw) / 128 - 1, np.zeros(3), np.ones(3)], axis=-1)[None]

    def worst(offset):  # the edge from (-12, -12 + offset) to (270, 270 + offset): offset / sqrt(2) from (0, 0)
        found = clip_slivers(in_clip_space([-12.0, 270.0, -14.0], [-12.0 + offset, 270.0 + offset, 270.0]), 256, 256)
        return max((e for _, e in found), default=None)

    assert worst(-0.0085) > 1.0  # more than a pixel off: don't-care
    assert 2.0**-12 < worst(-1.5) < 1.0  # widened
    assert worst(0.0085) is None and worst(-100.0) is None
    assert clip_slivers(in_clip_space([10.0, 200.0, 12.0], [10.0, 200.0, 200.0]), 256, 256) == []  # nothing clipped


def test_the_clipper_slivers_of_the_plane_seen_from_above_lie_on_its_diagonal():
    """The case reviewer's plane whose diagonal passes 0.0085 px from two viewport corners: its slivers' pixels are
    the diagonal's (llvmpipe's were off there alone), don't-care at this bound (3.7 px against 0.13 measured)."""
    from conformance.cases import load_case
    from reference_impl.expectation import mesh_expectation
    from reference_impl.tolerance import MASK_CODES, clip_slivers

    case = load_case(Path(__file__).resolve().parents[1] / "backends" / "data" / "plane_diagonal_through_corners.toml")
    exp = mesh_expectation(case.scene)
    rows, cols = np.nonzero(exp.mask == MASK_CODES["clip-sliver"])
    assert len(rows) == 256 and np.array_equal(rows, cols)
    clip = np.c_[drawn_mesh(case.scene).positions, np.ones(4)] @ mvp_matrix(case.scene).T
    assert 3.5 < max(e for _, e in clip_slivers(clip[drawn_mesh(case.scene).triangles], 256, 256)) < 4.0


def test_the_sample_position_slope_is_that_of_the_pixels_own_triangle():
    """A case reviewer's ray tracer sampling 2^-12 px off the centres (docs/backends.md allows it) failed the Gouraud
    cases at triangle edges by 1.2-1.5x: the smaller difference to a neighbour took the gentler triangle's slope.
    Computed by hand: each pixel of one row, u = 2^-12."""
    from reference_impl.tolerance import SAMPLE_POSITION_ERR, sample_position_tolerance

    row = np.array([0.0, 0.1, 0.2, 0.21, 0.22, 0.5, 0.9])[None, :, None]  # (1, 7, 1)
    owner = np.array([[0, 0, 0, 1, 1, 2, 3]])
    slope = sample_position_tolerance(row, owner=owner)[0, :, 0] / SAMPLE_POSITION_ERR
    # pixel 2 takes 0.1 from its own triangle's side, not the 0.01 across the edge; pixel 5, alone in its triangle,
    # the larger of its two differences (0.4, not 0.28)
    np.testing.assert_allclose(slope, [0.1, 0.1, 0.1, 0.01, 0.01, 0.4, 0.4], atol=1e-12)
    # without the triangles: the smaller difference everywhere, as for the analytic surface
    np.testing.assert_allclose(sample_position_tolerance(row)[0, :, 0] / SAMPLE_POSITION_ERR,
                               [0.1, 0.1, 0.01, 0.01, 0.01, 0.28, 0.4], atol=1e-12)  # fmt: skip


def test_a_render_sampled_2_to_the_minus_12_px_off_the_centres_is_within_tolerance(monkeypatch):
    """The colours the reference itself gives 2^-12 px off every centre (diagonally, the four ways) stay within
    the tolerance of the centred expectation on a Gouraud sphere of slivers. A case reviewer's ray tracer sampling
    so failed one pixel of their s = 0.01 case by 1.1x: a pixel between two other triangles took the larger
    difference to its neighbours (0.052 / px) for its own triangle's slope (0.154 / px)."""
    from reference_impl import expectation
    from reference_impl.scene import Material
    from reference_impl.tolerance import SAMPLE_POSITION_ERR

    scene = make_scene("sphere", "gouraud", light=point((2.0, 2.5, 3.0), (0.5,) * 3, (0.9,) * 3, (0.9,) * 3),
                       material=Material(v(0.15, 0.12, 0.1), v(0.7, 0.5, 0.35), v(0.6, 0.6, 0.6), 0.01),
                       pixels=128, eye=(0.0, 0.6, 3.2), slices=32, stacks=16)  # fmt: skip
    centred = expectation.mesh_expectation(scene)
    judged = centred.mask == 0
    clip_positions = expectation.clip_positions
    for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        def shifted(s, sx=sx, sy=sy):  # the image moved by (-sx, sy) 2^-12 px: each centre samples (sx, -sy) off
            clip = clip_positions(s).copy()
            clip[:, 0] -= sx * 2 * SAMPLE_POSITION_ERR / s.camera.width * clip[:, 3]
            clip[:, 1] += sy * 2 * SAMPLE_POSITION_ERR / s.camera.height * clip[:, 3]
            return clip

        monkeypatch.setattr(expectation, "clip_positions", shifted)
        off = expectation.mesh_expectation(scene)
        same = judged & (off.raster.owner == centred.raster.owner).reshape(judged.shape)
        excess = np.abs(off.image - centred.image)[same] / centred.tolerance[same]
        assert excess.max() <= 1.0, (sx, sy, excess.max())


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_bilinear_weights_cut_to_8_bits_stay_within_the_filter_term(seed):
    """Error model item 6: a lookup whose two fractions are truncated to 8 bits (a port reviewer's, which 2^-8
    failed by 1.5-1.8x) is within ``TEX_WEIGHT_ERR`` times the 2x2 footprint's range of the exact one; 6-bit
    weights are not."""
    from reference_impl import texture as tex
    from reference_impl.scene import Texture
    from reference_impl.tolerance import TEX_WEIGHT_ERR

    rng = np.random.default_rng(seed)
    texture = Texture(rng.random((5, 7, 3)), "linear", "repeat")
    uv = rng.random((2000, 2)) * 3 - 1
    t00, t01, t10, t11, a, b = tex._linear_corners(texture, uv)

    def blend(a, b):
        return (1 - b) * ((1 - a) * t00 + a * t01) + b * ((1 - a) * t10 + a * t11)

    exact = blend(a, b)
    footprint = tex.linear_footprint_range(texture, uv)
    truncated = np.abs(blend(np.floor(a * 256) / 256, np.floor(b * 256) / 256) - exact)
    assert np.all(truncated <= TEX_WEIGHT_ERR * footprint + 1e-15)
    six_bits = np.abs(blend(np.floor(a * 64) / 64, np.floor(b * 64) / 64) - exact)
    assert np.any(six_bits > TEX_WEIGHT_ERR * footprint)
