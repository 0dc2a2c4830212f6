"""The one comparison engine: a rendered image against an expectation -> a :class:`Verdict`.

Everything that reports on a comparison (the CLI, ``results.json``, the HTML report,
the pytest plugin) reads the verdict built here, the way numpy builds every
``assert_allclose`` message on one engine.

A pixel conforms when every channel satisfies ``|rendered - expected| <= tolerance``
after both are clamped to [0, 1] (SPEC §5). Don't-care pixels are not judged; a case
passes when no judged pixel fails and the masked share of the object's pixels stays
at or under the cap, so masking cannot make a case pass. SSIM, PSNR and the error
statistics explain a verdict; they never make it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from reference_impl.expectation import Expectation
from reference_impl.tolerance import ABS_FLOOR, MASK_CODES, MASK_REASONS

# Fixed and recorded in every results.json, so SSIM values are comparable across runs.
SSIM_SETTINGS = {"data_range": 1.0, "channel_axis": 2, "win_size": 7, "gaussian_weights": False}
LISTED_MISMATCHES = 5


@dataclass
class Verdict:
    status: str  # "passed" | "failed" | "error"
    reason: str
    metrics: dict = field(default_factory=dict)
    mismatches: list = field(default_factory=list)  # the failing pixels furthest out of tolerance, furthest first

    def summary(self) -> str:
        """A numpy-style mismatch summary; its wording is pinned by a test."""
        m = self.metrics
        if self.status == "error":
            return f"Error: {self.reason}"
        total = m["pixels"]
        lines = [
            f"{'Conforms' if self.status == 'passed' else 'Does not conform'}: {self.reason}",
            f"Mismatched pixels: {m['failing_pixels']} / {total} ({100 * m['failing_pixels'] / total:.2f}%)",
            (f"Masked pixels: {m['masked_pixels']} ({100 * m['masked_share']:.2f}% of the object's pixels, "
             f"cap {100 * m['masked_share_cap']:.0f}%{', cracks not counted' if 'crack' in m['masked_by_reason'] else ''})")
            + (": " + ", ".join(f"{k} {v}" for k, v in m["masked_by_reason"].items()) if m["masked_by_reason"] else ""),
            (f"Max abs error: {m['max_abs_error']:.3g}, mean {m['mean_abs_error']:.3g}, RMSE {m['rmse']:.3g}, "
             f"SSIM {'n/a' if m['ssim'] is None else format(m['ssim'], '.5f')}, "
             f"PSNR {'inf' if m['psnr'] is None else format(m['psnr'], '.2f')} dB"),
        ]
        w = m.get("worst_pixel")
        if w:
            lines.append(
                f"Worst pixel (row {w['row']}, col {w['col']}): RENDERED {_rgb(w['rendered'])}, "
                f"EXPECTED {_rgb(w['expected'])} +- {_rgb(w['tolerance'])}"
            )
        if self.mismatches:
            lines.append("Largest mismatches (row, col), by error over tolerance: RENDERED vs EXPECTED +- TOLERANCE")
            for x in self.mismatches:
                lines.append(
                    f"  ({x['row']}, {x['col']}): {_rgb(x['rendered'])} vs {_rgb(x['expected'])} +- {_rgb(x['tolerance'])}"
                )
        return "\n".join(lines)


def _rgb(v) -> str:
    return "[" + ", ".join(f"{c:.6g}" for c in v) + "]"


def _pixel(row, col, rendered, expected, tolerance) -> dict:
    return {
        "row": int(row),
        "col": int(col),
        "rendered": [float(c) for c in rendered[row, col]],
        "expected": [float(c) for c in expected[row, col]],
        "tolerance": [float(c) for c in tolerance[row, col]],
    }


def image_problem(rendered, shape: tuple[int, ...] | None = None) -> str | None:
    """Why ``rendered`` is not an image the judge can compare (type, dtype, shape), with the fix; None if it is.

    ``shape`` is the expected (H, W, 3); an alpha channel is allowed beside it.
    """
    if not isinstance(rendered, np.ndarray) or not np.issubdtype(rendered.dtype, np.floating):
        what = type(rendered).__name__ if not isinstance(rendered, np.ndarray) else f"an array of {rendered.dtype}"
        return (f"the image is {what}; a backend returns a float array (H, W, 3) of linear values in [0, 1], "
                "rendered in float (integers, 8-bit or 16-bit, cannot hold the precision judged, about 1e-6)")  # fmt: skip
    if isinstance(rendered, np.ma.MaskedArray):  # the judge's arithmetic would skip its masked pixels: a pass
        return ("the image is a numpy.ma.MaskedArray, whose masked pixels NumPy leaves out of the comparison: give "
                "a plain array (np.ma.filled(image, np.nan) makes them an error, as a pixel left unrendered is)")  # fmt: skip
    if rendered.dtype == np.float16:
        return ("the image is float16, whose 11 significant bits (about 5e-4 of a value) are coarser than the "
                "tolerances judged (about 1e-6): give float32 or float64")  # fmt: skip
    if rendered.ndim == 2:
        return (f"the image has shape {rendered.shape}, with no colour axis: give (H, W, 3) linear RGB (a grey "
                "image repeated in the three channels)")  # fmt: skip
    if rendered.ndim == 3 and rendered.shape[0] in (3, 4) and rendered.shape[-1] not in (3, 4):
        return (f"the image has shape {rendered.shape}, channels first: give (H, W, 3), channels last "
                "(np.moveaxis(image, 0, -1))")  # fmt: skip
    if rendered.ndim == 3 and rendered.shape[-1] not in (3, 4):
        return f"the image has {rendered.shape[-1]} channels: give 3 (RGB) or 4 (RGBA, the alpha is not judged)"
    if shape is not None and rendered.ndim == 3 and rendered.shape[:2] == tuple(shape[1::-1]) != tuple(shape[:2]):
        return (f"image has shape {rendered.shape}, expected {tuple(shape)} (H, W, 3): it is transposed, width "
                "first; index the image [row, col] (np.swapaxes(image, 0, 1))")  # fmt: skip
    if shape is not None and (rendered.ndim != 3 or rendered.shape[:2] != tuple(shape[:2])):
        return (f"image has shape {rendered.shape}, expected {tuple(shape)} (H, W, 3): render at the case's width "
                "and height")  # fmt: skip
    return None


# Beyond this many times the case's brightest expected colour (and 1), an output is no lighting of the model: a
# division by (almost) zero (llvmpipe wrote 1.3e36 for x / (s - s), where a GPU gives infinity), or a vector left
# unnormalised under pow (pow(3, 25) = 8e11). It is a wrong render, judged as one; the diagnosis says so first.
ABSURD_OUTPUT = 1e6


def absurd_output(rendered: np.ndarray, brightest: float = 1.0) -> np.ndarray | None:
    """The (H, W) pixels of an image beyond ``ABSURD_OUTPUT`` times ``max(brightest, 1)``, or None if none."""
    huge = np.any(np.abs(rendered) > ABSURD_OUTPUT * max(float(brightest), 1.0), axis=-1)
    return huge if huge.any() else None


def non_finite_error(rendered: np.ndarray) -> Verdict | None:
    """An ``error`` verdict when the image holds NaN or infinity (a broken shader, not a wrong one)."""
    bad = ~np.all(np.isfinite(rendered), axis=-1)
    if not bad.any():
        return None
    r, c = np.argwhere(bad)[0]
    return Verdict("error", f"NaN or infinite output at {int(bad.sum())} pixels, first at (row {r}, col {c})")


# Cracks are not counted against a case's cap, but a verdict on under half of the object is none.
CRACKED_SHARE_CAP = 0.5


def masked_share(expected: Expectation) -> tuple[float, np.ndarray, int]:
    """The share of the object's pixels (covered or masked) that the cap is on, the pixels counted, and the object's.

    The cap is on the case's ambiguities; cracks are what one kind of backend is allowed, so they are not counted.
    """
    masked = expected.mask != 0
    footprint = int(np.count_nonzero(expected.coverage | masked))
    capped = masked & (expected.mask != MASK_CODES["crack"])
    return float(capped.sum()) / max(footprint, 1), capped, footprint


# What to change in a case that its own don't-care pixels leave unjudgeable, by the commonest reason.
# Far from the origin or scaled far from 1, float32 coordinates widen the bands themselves (error model item 8b): a
# case reviewer's sphere 1e6 from the origin was told to move the light, a plane scaled 1e-12 to show it larger.
_FAR = "or, if the scene lies far from the origin or is scaled far from 1, bring it nearer (float32 rounding widens it)"
_UNJUDGEABLE_FIXES = {
    "silhouette": f"show the object larger (more pixels inside its outline); {_FAR}",
    "edge": "show the object larger, or tessellate it more coarsely",
    "ndl-guard": f"move the light off the surface's plane; {_FAR}",
    "texel-boundary": "use larger texels, or the linear filter",
    "depth-tie": "move coincident or intersecting surfaces apart, or the near plane farther",
    "light-at-surface": "move the point light off the surface",
    # a port reviewer's far / near of 1e12 was told to move the planes away, which makes it worse
    "clip-plane": "keep the object well between the near and the far plane, and far / near small (below about "
                  "1e6: float32 depth is coarse when it is large; raise near first)",
    "clip-sliver": "move the camera a little, so that no edge passes a corner of the image",
    # a port reviewer's plane 1e-4 wide, whose triangles have area 0.5 in object space, was told to remove them
    "degenerate": "remove the mesh's triangles of zero area (three corners on one line), and show none so thin or so "
                  "edge-on that its corners snap onto one line in the window (1/256 px)",
}


def cannot_judge(expected: Expectation, masked_share_cap: float = 0.10, extra_tolerance: float = 0.0) -> str | None:
    """Why no render can be told right or wrong against ``expected``, or None when one can.

    Three things make a case unjudgeable whatever is rendered: don't-care pixels of the
    expectation itself above the cap (every render then fails, the reference's own
    included); no judged pixel on the object (none covered, or all don't-care); and tolerances so
    wide that an all-black and an all-white image both pass on every judged pixel of the
    object (a backend could show anything there). A dark object on a dark background is
    not among them: it tests that nothing lights it. Cracks are left out, as in
    :func:`judge`: they depend on the backend; but where they and the case's own don't-care
    pixels leave more than :data:`CRACKED_SHARE_CAP` of the object unjudged, the case cannot
    be judged on that backend.
    """
    mask, coverage = expected.mask, expected.coverage
    share, capped, footprint = masked_share(expected)
    if share > masked_share_cap:
        codes, counts = np.unique(mask[capped], return_counts=True)
        reasons = ", ".join(f"{MASK_REASONS[c][0]} {n}" for c, n in zip(codes, counts))
        fix = _UNJUDGEABLE_FIXES.get(MASK_REASONS[codes[np.argmax(counts)]][0], "show the object larger")
        return (f"the case cannot be judged: its expectation alone leaves {100 * share:.1f}% of the object's "
                f"{footprint} pixels don't-care ({reasons}), above the cap of {100 * masked_share_cap:.0f}%, so "
                f"every render would fail. Fix the case: {fix}; or, if that is what the case is for, raise "
                "[tolerance] masked_share_cap and write down why")  # fmt: skip
    cracks = int(np.count_nonzero(mask == MASK_CODES["crack"]))
    if cracks and np.count_nonzero(mask != 0) > CRACKED_SHARE_CAP * footprint:
        return (f"the case cannot be judged on this backend: with the {cracks} pixels where its rays may slip "
                f"between triangles (crack), {100 * np.count_nonzero(mask != 0) / footprint:.1f}% of the object's "
                f"{footprint} pixels are don't-care, more than {100 * CRACKED_SHARE_CAP:.0f}%: a verdict would be on "
                "the rest alone. Cracks widen with the world coordinates' size over the view depth (error model "
                "item 8b), and cover an image whose pixels lie along the triangles' edges (a one-pixel column "
                "on a meridian). Fix the case: larger triangles, the scene nearer the origin, or another image "
                "size; or judge the backend on the analytic expectation")  # fmt: skip
    on_object = coverage & (mask == 0)
    if not on_object.any():
        where = ("no pixel centre lies on it: it is out of view, beyond the near or far plane, smaller than a pixel, "
                 "or between the pixel centres of an image one pixel high or wide"
                 if not coverage.any() else "every pixel it covers is don't-care")  # fmt: skip
        return (f"the case tests nothing: no pixel of the object is judged ({where}). Fix the case: bring the "
                "object into view, between the near and far planes, large enough to cover pixels")  # fmt: skip
    e = expected.image[on_object].astype(np.float64)
    tol = expected.tolerance[on_object] + extra_tolerance
    if np.all((e - tol <= 0.0) & (e + tol >= 1.0)):  # black and white within the shown interval (shown_tolerance)
        return (f"the case tests nothing: its tolerance (median {np.median(tol):.3g} on the object) lets an all-black "
                "and an all-white image pass. Fix the case: avoid what swamps the colours with rounding: a scale far "
                "from uniform (the analytic expectation), a scene far from the origin, texture coordinates far from "
                "[0, 1]")  # fmt: skip
    # the widest a display shows of each pixel's interval, either way (shown_tolerance)
    shown = np.maximum(*_shown_interval(e, tol))
    swamped = float(np.mean(shown.max(axis=-1) > SWAMPED_TOLERANCE))
    if swamped > SWAMPED_SHARE:
        return (f"the case cannot be judged: its tolerance is above 1/64 (4 steps of an 8-bit display) on "
                f"{100 * swamped:.0f}% of the object's judged pixels (median {np.median(shown.max(axis=-1)):.3g}), more "
                f"than {100 * SWAMPED_SHARE:.0f}%, so a wrong image passes there (a missing highlight, Blinn-Phong's). "
                "Fix the case: move the eye back from the surface, bring the scene nearer the origin and scale it to "
                "about 1, or lower an exponent in the thousands")  # fmt: skip
    return None


# A case whose shown tolerance exceeds SWAMPED_TOLERANCE on more than SWAMPED_SHARE of the object's judged pixels
# cannot be judged: a port reviewer's eye 1e-5 above a sphere had a tolerance of 0.89 (median; all its pixels over
# 1/64), and seven mistakes passed it, blinn-phong up to an eye 1e-4 above (all over 1/64 too); one of
# random-cases --extreme's (seed 2425, 56 % over) passed blinn-phong and missing-specular. The shipped cases have
# at most 0.1 % of their pixels above it, the test suite's sphere at x = 10 000 (which judges its outline) 10-14 %.
SWAMPED_TOLERANCE = 1 / 64
SWAMPED_SHARE = 0.25


def _clipped(rendered: np.ndarray, expected: Expectation) -> tuple[np.ndarray, np.ndarray]:
    """``rendered`` and the expected image clamped to [0, 1] in float64, as they are compared (SPEC §5)."""
    return np.clip(rendered[..., :3].astype(np.float64), 0.0, 1.0), np.clip(expected.image.astype(np.float64), 0.0, 1.0)


def _outside(abs_err: np.ndarray, tolerance: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return np.any(abs_err > tolerance, axis=-1) & (mask == 0)


def shown_tolerance(r: np.ndarray, expected: Expectation, tolerance: np.ndarray) -> np.ndarray:
    """The tolerance of each channel as a display shows it: the expected value's interval ``[e - tol, e + tol]``
    clamped to [0, 1], on the side of ``clip(e)`` that the clamped rendered value ``r`` lies (at least
    ``ABS_FLOOR``).

    The error model bounds the unclamped value, and clamping is monotonic, so a value within tolerance shows within
    the clamped interval: ``clip(e - tol) <= clip(r) <= clip(e + tol)``. Comparing ``|clip(r) - clip(e)|`` with
    ``tol`` itself let an expected 98 689 +- 6.8 pass a rendered 0.25 (a port reviewer's light of 1e6: every
    judged pixel within a tolerance larger than the display's range). Within [0, 1] it is ``tol`` itself.
    """
    e = expected.image.astype(np.float64)
    below, above = _shown_interval(e, tolerance)
    return np.maximum(np.where(r < np.clip(e, 0.0, 1.0), below, above), ABS_FLOOR)


def _shown_interval(e: np.ndarray, tolerance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """How far below and above ``clip(e)`` the interval ``[e - tol, e + tol]`` reaches, clamped to [0, 1]."""
    shown = np.clip(e, 0.0, 1.0)
    return shown - np.clip(e - tolerance, 0.0, 1.0), np.clip(e + tolerance, 0.0, 1.0) - shown


def outside_tolerance(rendered: np.ndarray, expected: Expectation, tolerance: np.ndarray) -> np.ndarray:
    """(H, W) bool: judged pixels where a channel of ``rendered`` is off ``expected`` by more than ``tolerance``, both
    clamped to [0, 1] and compared in float64 (SPEC §5; the tolerance clamped too, :func:`shown_tolerance`). A render
    with NaN has no such pixels: it is an error."""
    r, e = _clipped(rendered, expected)
    return _outside(np.abs(r - e), shown_tolerance(r, expected, tolerance), expected.mask)


def judge(
    rendered: np.ndarray,
    expected: Expectation,
    masked_share_cap: float = 0.10,
    extra_tolerance: float = 0.0,
) -> Verdict:
    """Judge ``rendered`` (H, W, 3) against ``expected`` pixel by pixel.

    Parameters
    ----------
    rendered : ndarray
        Linear RGB (an alpha channel is ignored), row 0 at the top; any float dtype.
    expected : Expectation
        Colour, per-pixel tolerance and don't-care mask.
    masked_share_cap : float
        Largest share of the object's pixels (covered or masked) that may be masked.
    extra_tolerance : float
        A case's written-down widening of every pixel's tolerance (default none).
    """
    problem = image_problem(rendered, expected.image.shape)
    if problem:
        return Verdict("error", problem)
    rendered = rendered[..., :3]  # alpha: never judged (SPEC §5)
    broken = non_finite_error(rendered)
    if broken:
        return broken
    tol = expected.tolerance + extra_tolerance
    if not np.all(np.isfinite(tol[expected.mask == 0])):  # such a pixel would pass whatever it shows
        n = int(np.count_nonzero(~np.all(np.isfinite(tol), axis=-1) & (expected.mask == 0)))
        return Verdict("error", f"the reference's tolerance is not finite at {n} judged pixels: "
                       "a bug of the error model, not of the render; please report it with the case")  # fmt: skip
    r, e = _clipped(rendered, expected)
    abs_err = np.abs(r - e)
    judged = expected.mask == 0
    tol = shown_tolerance(r, expected, tol)  # what a display can show of it
    failing = _outside(abs_err, tol, expected.mask)

    H, W = expected.mask.shape
    masked = ~judged
    share = masked_share(expected)[0]
    by_reason = {
        MASK_REASONS[code][0]: int(n)
        for code, n in zip(*np.unique(expected.mask[masked], return_counts=True))
    }
    err_judged = abs_err[judged]
    # Headroom on the object's judged pixels: the background would always show the floor.
    on_object = judged & expected.coverage if np.any(judged & expected.coverage) else judged
    headroom = (tol - abs_err)[on_object]
    # Identical images, or differences below ~1e-154 (pow(x, 1000) of a dim highlight) that square to 0: no PSNR.
    with np.errstate(divide="ignore"):
        psnr = peak_signal_noise_ratio(e, r, data_range=1.0)
    psnr = psnr if np.isfinite(psnr) else None
    metrics = {
        # SSIM needs the 7 x 7 window inside the image; null for smaller images.
        "ssim": float(structural_similarity(e, r, **SSIM_SETTINGS)) if min(H, W) >= SSIM_SETTINGS["win_size"] else None,
        "psnr": None if psnr is None else float(psnr),  # null: identical (to float64 squares)
        "max_abs_error": float(err_judged.max()) if err_judged.size else 0.0,
        "mean_abs_error": float(err_judged.mean()) if err_judged.size else 0.0,
        "rmse": float(np.sqrt(np.mean(err_judged**2))) if err_judged.size else 0.0,
        "min_headroom": float(headroom.min()) if headroom.size else 0.0,  # object pixels
        "max_error_over_tolerance": float((abs_err / tol)[judged].max()) if err_judged.size else 0.0,
        "failing_pixels": int(failing.sum()),
        "masked_pixels": int(masked.sum()),
        "masked_share": share,
        "masked_share_cap": masked_share_cap,
        "masked_by_reason": by_reason,
        "covered_pixels": int(expected.coverage.sum()),
        "pixels": H * W,
        "worst_pixel": None,
    }
    if judged.any():
        ratio = np.where(judged, (abs_err / tol).max(axis=-1), -1.0)
        row, col = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        metrics["worst_pixel"] = _pixel(row, col, r, e, tol)
    # The failing pixels furthest out of tolerance first: the first ones in row order are often
    # barely out, and say less (two reviewers).
    worst_first = np.argwhere(failing)
    if len(worst_first):
        order = np.argsort(-ratio[failing], kind="stable")[:LISTED_MISMATCHES]
        worst_first = worst_first[order]
    mismatches = [_pixel(row, col, r, e, tol) for row, col in worst_first]
    if failing.any():
        status, reason = "failed", f"{int(failing.sum())} pixels outside tolerance"
    elif share > masked_share_cap:
        status = "failed"
        reason = f"masked share {100 * share:.1f}% is above the cap of {100 * masked_share_cap:.0f}%"
    else:
        status, reason = "passed", "every judged pixel is within tolerance"
    return Verdict(status, reason, metrics, mismatches)
