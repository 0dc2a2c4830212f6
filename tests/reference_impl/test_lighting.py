"""The lighting model (reference_impl.lighting): formulas against hand-computed values, and its properties."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from refimpl_scenes import directional, point, shading_points, unit, v

from reference_impl.lighting import (
    FULL_PLAN,
    SQUARING_MAX_EXPONENT,
    TermPlan,
    ambient_term,
    clamped_power,
    diffuse_factor,
    diffuse_term,
    evaluate_lighting,
    light_vector,
    plan_for,
    reflect,
    specular_factor,
)
from reference_impl.scene import Material

R2 = 1 / math.sqrt(2)


def test_ambient_term_is_the_componentwise_product():
    # (0.5 * 0.2, 0.4 * 0.5, 0.2 * 1.0) by hand
    np.testing.assert_allclose(ambient_term(v(0.5, 0.4, 0.2), v(0.2, 0.5, 1.0)), [0.1, 0.2, 0.2], rtol=1e-15)


def test_diffuse_factor_is_the_clamped_cosine():
    n = v(R2, R2, 0.0)
    # l = +y against n at 45 degrees: cos 45 = 1/sqrt(2)
    ndl, di = diffuse_factor(v(0.0, 1.0, 0.0), n)
    assert ndl == pytest.approx(R2, rel=1e-15) and di == pytest.approx(R2, rel=1e-15)
    # l = -y: cos 135 = -1/sqrt(2), clamped to 0
    ndl, di = diffuse_factor(v(0.0, -1.0, 0.0), n)
    assert ndl == pytest.approx(-R2, rel=1e-15) and di == 0.0
    # a vector of length 2 along n: dot = 2, clamped to 1
    assert diffuse_factor(v(0.0, 2.0, 0.0), v(0.0, 1.0, 0.0))[1] == 1.0


def test_diffuse_term_scales_Ld_Kd():
    # 0.5 * (0.8 * 0.5, 1.0 * 0.25, 0.5 * 1.0) by hand
    np.testing.assert_allclose(diffuse_term(np.array([0.5]), v(0.8, 1.0, 0.5), v(0.5, 0.25, 1.0)), [[0.2, 0.125, 0.25]])


def test_reflect_mirrors_about_the_normal():
    # I = (1, -1, 0), N = +y: I - 2 (N.I) N = (1, -1, 0) + 2 (0, 1, 0) = (1, 1, 0)
    np.testing.assert_array_equal(reflect(v(1.0, -1.0, 0.0), v(0.0, 1.0, 0.0)), [1.0, 1.0, 0.0])


def test_specular_factor_by_hand():
    l, n = v(R2, R2, 0.0), v(0.0, 1.0, 0.0)
    # r = reflect(-l, n) = 2 (l.n) n - l = (-1/sqrt2, 1/sqrt2, 0): an eye along r sees e.r = 1, si = 1
    x, si = specular_factor(l, n, v(-R2, R2, 0.0), 7.0)
    assert x == pytest.approx(1.0, rel=1e-15) and si == pytest.approx(1.0, rel=1e-14)
    # eye straight up: e.r = 1/sqrt2, si = (1/sqrt2)^2 = 1/2
    x, si = specular_factor(l, n, v(0.0, 1.0, 0.0), 2.0)
    assert x == pytest.approx(R2, rel=1e-15) and si == pytest.approx(0.5, rel=1e-14)
    # eye along -r: e.r = -1 is clamped to 0 before pow
    assert specular_factor(l, n, v(R2, -R2, 0.0), 2.0)[1] == 0.0


@settings(max_examples=200, deadline=None)
@given(st.integers(1, SQUARING_MAX_EXPONENT), st.lists(st.floats(-0.5, 1.5), min_size=1, max_size=40))
def test_clamped_power_by_squaring_is_within_its_bound_of_pow(s, base):
    """Repeated squaring against libm's pow: within gamma_{s-1} (Higham §3.1) plus pow's own ulp (2u relative)
    where the power is a normal number; where it underflows, both are below the smallest normal."""
    x = np.array(base)
    ours, libm = clamped_power(x, s), np.power(np.clip(x, 0.0, 1.0), float(s))
    normal = libm >= np.finfo(np.float64).tiny
    u = 2.0**-53
    bound = (s - 1) * u / (1 - (s - 1) * u) + 2 * u
    np.testing.assert_array_less(np.abs(ours - libm)[normal], bound * libm[normal] * (1 + 4 * u) + 1e-300)
    assert np.all(ours[~normal] < np.finfo(np.float64).tiny)
    assert np.all(ours[x >= 1.0] == 1.0) and np.all(ours[x <= 0.0] == 0.0)


def test_clamped_power_takes_pow_where_squaring_does_not_apply():
    x = np.linspace(-0.2, 1.2, 15)
    for s in (0.0, 0.5, 2.5, SQUARING_MAX_EXPONENT + 1.0, 1e5):  # not an integer in [1, 1024]
        np.testing.assert_array_equal(clamped_power(x, s), np.power(np.clip(x, 0, 1), s))
    x32 = x.astype(np.float32)  # float32 emulates a GPU's pow, not squaring
    np.testing.assert_array_equal(clamped_power(x32, 25.0), np.power(np.clip(x32, 0, 1), np.float32(25.0)))


def test_light_vector_point_and_directional():
    # q - p = (1, 2, 2), |q - p| = 3
    np.testing.assert_allclose(light_vector(point((1.0, 2.0, 2.0)), np.zeros((1, 3))), [[1 / 3, 2 / 3, 2 / 3]], rtol=1e-15)
    # a directional light travelling along (0, -2, 0) comes from +y, whatever the length of d
    np.testing.assert_array_equal(light_vector(directional((0.0, -2.0, 0.0)), np.zeros((5, 3))), [0.0, 1.0, 0.0])


def test_full_model_at_a_point():
    # p = 0, n = +y; light at (0, 3, 4): l = (0, 0.6, 0.8), ndl = 0.6;
    # eye at (0, 4, -3): e = (0, 0.8, -0.6); r = 2 * 0.6 * n - l = (0, 0.6, -0.8); e.r = 0.48 + 0.48 = 0.96;
    # s = 2: si = 0.9216. ambient (0.1, 0.2, 0.3) + diffuse 0.6 * 0.5 + specular 0.9216 * (1, 0.5, 0)
    material = Material(v(0.1, 0.2, 0.3), v(0.5, 0.5, 0.5), v(1.0, 0.5, 0.0), 2.0)
    light = point((0.0, 3.0, 4.0), La=(1, 1, 1), Ld=(1, 1, 1), Ls=(1, 1, 1))
    terms = evaluate_lighting(np.zeros((1, 3)), v(0, 1, 0)[None], v(0.0, 4.0, -3.0), light, material)
    assert terms.ndl[0] == pytest.approx(0.6, rel=1e-15) and terms.e_dot_r[0] == pytest.approx(0.96, rel=1e-15)
    np.testing.assert_allclose(terms.total, [[1.3216, 0.9608, 0.6]], rtol=1e-14)
    np.testing.assert_allclose(terms.specular, [[0.9216, 0.4608, 0.0]], rtol=1e-14)


def test_no_specular_term_from_behind_even_with_an_even_exponent():
    # light below the surface (ndl = -0.6), eye mirrored below too: e.r = 0.96 > 0 but the guard says 0
    material = Material(v(0, 0, 0), v(0.5, 0.5, 0.5), v(1.0, 1.0, 1.0), 2.0)
    terms = evaluate_lighting(np.zeros((1, 3)), v(0, 1, 0)[None], v(0.0, -4.0, -3.0), point((0.0, -3.0, 4.0)), material)
    assert terms.ndl[0] == pytest.approx(-0.6) and np.all(terms.total == 0.0)


def test_plan_leaves_out_terms_that_are_zero():
    material = Material(v(0.1, 0.1, 0.1), v(0.5, 0.5, 0.5), v(0.0, 0.0, 0.0), 20.0)
    assert plan_for(material, point((0, 1, 0)), white_texture=True) == TermPlan(True, True, False, False)
    assert plan_for(material, point((0, 1, 0), La=(0, 0, 0)), white_texture=False) == TermPlan(False, True, False, True)


# --- properties -----------------------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(shading_points())
def test_diffuse_is_never_negative_and_zero_facing_away(case):
    p, n, eye, light, material = case
    terms = evaluate_lighting(p, n, eye, light, material)
    assert np.all(terms.diffuse >= 0.0)
    assert np.all(terms.diffuse[terms.ndl <= 0] == 0.0)


@settings(max_examples=40, deadline=None)
@given(shading_points())
def test_no_specular_where_the_surface_faces_away(case):
    p, n, eye, light, material = case
    terms = evaluate_lighting(p, n, eye, light, material, guard_band=1e-3)
    assert np.all(terms.specular[terms.ndl <= 0] == 0.0)
    assert np.all(terms.specular >= 0.0)


@settings(max_examples=40, deadline=None)
@given(shading_points(), unit, st.floats(1, 200))
def test_directional_light_is_the_limit_of_a_far_point_light(case, d, s):
    p, n, eye, _, material = case
    material = Material(material.Ka, material.Kd, material.Ks, s)  # s >= 1: x^s is s-Lipschitz on [0, 1]
    ref = evaluate_lighting(p, n, eye, directional(d), material)
    assume(np.all(np.abs(ref.ndl) > 1e-2))  # the ndl > 0 guard must not flip between the two
    # A light at p + R (-d), seen from p itself, is exactly the directional light up to rounding.
    at_p = [evaluate_lighting(p[i:i + 1], n[i:i + 1], eye, point(p[i] - 1e6 * d), material) for i in range(len(p))]
    assert max(np.abs(f.total - ref.total[i]).max() for i, f in enumerate(at_p)) <= 1e-9 * (1 + s)
    # One light at -R d for all points: l is off by at most |p| / R radians, and the model is Lipschitz
    # in l with constant |Ld Kd| + 2 s |Ls Ks| (ndl moves by |dl|, dot(e, r) by 2 |dl|), all colours <= 1.
    p_max, errors = np.linalg.norm(p, axis=1).max(), []
    for R in (1e3, 1e5, 1e7):
        far = evaluate_lighting(p, n, eye, point(-R * d), material)
        errors.append(np.abs(far.total - ref.total).max())
        assert errors[-1] <= 2 * (1 + 2 * s) * p_max / R + 1e-12
    assert errors[2] <= errors[0] + 1e-12


@settings(max_examples=25, deadline=None)
@given(shading_points())
def test_full_plan_computes_the_same_terms(case):
    p, n, eye, light, material = case
    plan = plan_for(material, light, white_texture=True)
    a = evaluate_lighting(p, n, eye, light, material, plan)
    b = evaluate_lighting(p, n, eye, light, material, FULL_PLAN)
    np.testing.assert_array_equal(a.total, b.total)


def test_float32_keeps_its_dtype():
    p, n = np.zeros((3, 3), np.float32), np.tile(np.float32([0, 1, 0]), (3, 1))
    terms = evaluate_lighting(p, n, v(0, 2, 2), point((1, 2, 0)), Material(v(0.1, 0.1, 0.1), v(1, 1, 1), v(1, 1, 1), 8.0),
                              dtype=np.float32)  # fmt: skip
    assert terms.total.dtype == np.float32 and terms.ndl.dtype == np.float32
