"""The error model (reference_impl.tolerance) at hand-computed points, and its basic properties."""

import math

import numpy as np
import pytest

from reference_impl.tolerance import EPS_EDOTR, U, pow_relative_error, specular_factor_error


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


def test_unit_roundoff_is_float32s():
    assert U == np.finfo(np.float32).eps / 2
