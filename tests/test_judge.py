"""The comparison engine: verdicts, metrics and the mismatch summary (pinned: it is API)."""

from dataclasses import replace

import numpy as np

from conformance.judge import absurd_output, cannot_judge, judge
from reference_impl.expectation import Expectation


def _expectation(h=8, w=8, value=0.5, tol=1e-3):
    image = np.full((h, w, 3), value)
    return Expectation("mesh", image, np.full((h, w, 3), tol), np.zeros((h, w), np.uint8), np.ones((h, w), bool))


def test_identical_images_pass_with_null_psnr():
    exp = _expectation()
    v = judge(exp.image.copy(), exp)
    assert v.status == "passed" and v.metrics["psnr"] is None and v.metrics["ssim"] == 1.0
    assert v.metrics["failing_pixels"] == 0 and v.metrics["max_abs_error"] == 0.0


def test_differences_too_small_to_square_give_a_null_psnr_not_infinity():
    """pow(x, 1000) of a dim highlight leaves values near 1e-200 that float32 renders as 0: their squares underflow,
    and a PSNR of inf would make results.json invalid JSON."""
    exp = _expectation(value=0.0)
    exp.image[3, 3] = 1e-200
    v = judge(np.zeros_like(exp.image), exp)
    assert v.status == "passed" and v.metrics["psnr"] is None and v.metrics["max_abs_error"] == 1e-200


def test_one_bad_pixel_fails_and_is_named():
    exp = _expectation()
    rendered = exp.image.copy()
    rendered[1, 2] = [0.6, 0.5, 0.5]
    v = judge(rendered, exp)
    assert v.status == "failed"
    assert v.metrics["failing_pixels"] == 1  # mean 0.1 / 192 values; PSNR 10 log10(192 / 0.01)
    assert v.metrics["worst_pixel"]["row"] == 1 and v.metrics["worst_pixel"]["col"] == 2
    assert v.summary() == (
        "Does not conform: 1 pixels outside tolerance\n"
        "Mismatched pixels: 1 / 64 (1.56%)\n"
        "Masked pixels: 0 (0.00% of the object's pixels, cap 10%)\n"
        "Max abs error: 0.1, mean 0.000521, RMSE 0.00722, SSIM 0.93838, PSNR 42.83 dB\n"
        "Worst pixel (row 1, col 2): RENDERED [0.6, 0.5, 0.5], EXPECTED [0.5, 0.5, 0.5] +- [0.001, 0.001, 0.001]\n"
        "Largest mismatches (row, col), by error over tolerance: RENDERED vs EXPECTED +- TOLERANCE\n"
        "  (1, 2): [0.6, 0.5, 0.5] vs [0.5, 0.5, 0.5] +- [0.001, 0.001, 0.001]"
    )


def test_masked_pixels_are_not_judged_but_capped():
    exp = _expectation()
    exp.mask[:2, :] = 1  # silhouette: 16 of 64 pixels
    rendered = exp.image.copy()
    rendered[0, 0] = 0.0
    v = judge(rendered, exp, masked_share_cap=0.5)
    assert v.status == "passed" and v.metrics["masked_by_reason"] == {"silhouette": 16}
    v = judge(rendered, exp, masked_share_cap=0.2)
    assert v.status == "failed" and "masked share 25.0% is above the cap of 20%" in v.reason


def test_display_clamp_means_overexposure_is_not_an_error():
    exp = _expectation(value=1.3)
    v = judge(np.ones((8, 8, 3)), exp)
    assert v.status == "passed"


def test_nan_is_an_error_not_a_failure():
    exp = _expectation()
    rendered = exp.image.copy()
    rendered[3, 1, 2] = np.nan
    v = judge(rendered, exp)
    assert v.status == "error" and v.reason == "NaN or infinite output at 1 pixels, first at (row 3, col 1)"
    assert v.summary() == "Error: " + v.reason


def test_an_output_no_lighting_reaches_is_a_failure_that_absurd_output_finds():
    """A teacher's x / (s - s) wrote 1.3e36 on llvmpipe (a GPU gives infinity); an unnormalised view vector under
    pow writes 1e12, and is merely wrong. Both are failures, judged as such; absurd_output finds them for the
    diagnosis to say first."""
    exp = _expectation()
    rendered = exp.image.copy()
    rendered[2, 5, 0] = 1.3e36
    assert judge(rendered, exp).status == "failed"
    assert np.argwhere(absurd_output(rendered, float(exp.image.max()))).tolist() == [[2, 5]]
    rendered[2, 5, 0] = 1e5  # an unnormalised light vector in a large scene: within a million times
    assert absurd_output(rendered, float(exp.image.max())) is None


def test_small_images_have_no_ssim():
    exp = Expectation("mesh", np.zeros((4, 4, 3)), np.full((4, 4, 3), 1e-3), np.zeros((4, 4), np.uint8), np.ones((4, 4), bool))
    v = judge(np.zeros((4, 4, 3)), exp)
    assert v.status == "passed" and v.metrics["ssim"] is None and "SSIM n/a" in v.summary()


def test_wrong_shape_is_an_error():
    v = judge(np.zeros((2, 2, 3)), _expectation())
    assert v.status == "error" and "render at the case's width and height" in v.reason
    # a port engineer's width-first image: said to be transposed
    wide = Expectation("mesh", np.zeros((4, 6, 3)), np.full((4, 6, 3), 1e-3), np.zeros((4, 6), np.uint8), np.ones((4, 6), bool))
    v = judge(np.zeros((6, 4, 3)), wide)
    assert v.status == "error" and "it is transposed, width first; index the image [row, col]" in v.reason


def test_a_tolerance_that_is_not_finite_is_an_error_of_the_reference():
    exp = _expectation()
    exp.tolerance[2, 3, 1] = np.nan  # would pass anything: err > nan is False
    exp.tolerance[4, 4] = np.inf
    v = judge(exp.image.copy(), exp)
    assert v.status == "error" and "not finite at 2 judged pixels" in v.reason and "error model" in v.reason
    exp.mask[2, 3] = exp.mask[4, 4] = 1  # don't-care pixels are not judged: no error
    assert judge(exp.image.copy(), exp).status == "passed"


def test_a_case_whose_expectation_masks_more_than_the_cap_cannot_be_judged():
    exp = _expectation()
    exp.mask[:2] = 2  # 16 of 64 pixels: 25 %
    assert cannot_judge(exp, masked_share_cap=0.3) is None
    reason = cannot_judge(exp, masked_share_cap=0.2)
    assert reason.startswith("the case cannot be judged: its expectation alone leaves 25.0% of the object's 64 pixels "
                             "don't-care (edge 16), above the cap of 20%")  # fmt: skip
    exp.mask[:2] = 5  # cracks depend on the backend: not counted
    assert cannot_judge(exp, masked_share_cap=0.2) is None


def test_a_case_that_any_image_passes_tests_nothing():
    assert cannot_judge(_expectation(value=0.5, tol=1e-3)) is None
    assert cannot_judge(_expectation(value=0.0, tol=1e-6)) is None  # a dark object: it tests that nothing lights it
    wide = _expectation(value=0.3, tol=0.7)  # black and white both within tolerance
    assert "its tolerance (median 0.7 on the object) lets an all-black and an all-white image pass" in cannot_judge(wide)
    # white fails, but 0.6 is far above what a display tells apart: a wrong image passes (a port reviewer's eye 1e-5
    # above a sphere had a median of 0.89, and blinn-phong passed)
    assert "tolerance is above 1/64 (4 steps of an 8-bit display) on 100% of the object" in cannot_judge(
        _expectation(value=0.3, tol=0.6))
    assert cannot_judge(_expectation(value=0.3, tol=0.01)) is None
    assert cannot_judge(_expectation(value=0.3, tol=0.0), extra_tolerance=0.7) == cannot_judge(wide)
    hidden = Expectation("mesh", np.zeros((8, 8, 3)), np.full((8, 8, 3), 1e-6), np.zeros((8, 8), np.uint8),
                         np.zeros((8, 8), bool))  # fmt: skip
    assert "no pixel of the object is judged (no pixel centre lies on it: it is out of view" in cannot_judge(hidden)
    masked = replace(hidden, coverage=np.ones((8, 8), bool), mask=np.ones((8, 8), np.uint8))
    assert "no pixel of the object is judged (every pixel it covers is don't-care)" in cannot_judge(masked, 1.0)


def test_the_mismatches_listed_are_the_largest_first():
    exp = _expectation()
    rendered = exp.image.copy()
    rendered[0, 0] += 0.002  # just out
    rendered[3, 3] += 0.3  # far out
    v = judge(rendered, exp)
    assert [(m["row"], m["col"]) for m in v.mismatches] == [(3, 3), (0, 0)]


def test_the_tolerance_is_clamped_as_the_values_are():
    """A port reviewer's light of 1e6: expected 98 689 +- 6.8 passed a rendered 0.25, |clip(r) - clip(e)| being
    0.75 < 6.8. The interval [e - tol, e + tol] clamped to [0, 1] is what a display can show of it."""
    bright = _expectation(value=98689.0, tol=6.8)
    assert judge(np.full_like(bright.image, 0.25), bright).status == "failed"
    assert judge(np.ones_like(bright.image), bright).status == "passed"
    assert judge(np.full_like(bright.image, 5.0), bright).status == "passed"  # unclamped output: shown as 1
    # straddling 1: anything from e - tol up shows within it
    edge = _expectation(value=1.0005, tol=1e-3)
    assert judge(np.full_like(edge.image, 0.9996), edge).status == "passed"
    assert judge(np.full_like(edge.image, 0.9994), edge).status == "failed"
    # inside [0, 1], the tolerance itself, both ways
    mid = _expectation(value=0.5, tol=1e-3)
    assert judge(np.full_like(mid.image, 0.5009), mid).status == "passed"
    assert judge(np.full_like(mid.image, 0.4989), mid).status == "failed"
    v = judge(np.full_like(bright.image, 0.25), bright)
    assert v.metrics["worst_pixel"]["tolerance"] == [2.0**-20] * 3  # the tolerance as shown: none below 1
