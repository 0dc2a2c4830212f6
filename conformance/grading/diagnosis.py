"""Why is a render wrong? Name the known mistake that explains it, and the term that is off.

1. **Mistakes.** The reference renders the case under each known mistake
   (:data:`conformance.grading.variants.MISTAKES`, rasterised exactly like the
   correct expectation). A mistake is named when it explains the submission clearly
   better than the correct model: its mean error on the judged pixels is at most
   half the correct model's, and at least half the failing pixels fall within
   tolerance of it. Mistakes that give the same image as the best one (a wrong
   reflect sign and a wrong view-vector sign do) are named together.
2. **Terms.** The submission is rendered again with ``Ka``, ``Kd`` and ``Ks`` zeroed
   in turn; the difference is its ambient, diffuse or specular contribution, checked
   against the reference's own contribution (within twice the tolerance on all but
   :data:`TERM_OUTLIERS` of the pixels the term lights, and those within
   :data:`TERM_OUTLIER_FACTOR` times it).
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from conformance.grading.variants import MISTAKES, render_variant
from conformance.judge import absurd_output
from reference_impl.expectation import Expectation, mesh_expectation, mesh_raster

CLEARLY_BETTER = 0.5  # a mistake's error must be at most this share of the correct model's
EXPLAINED_SHARE = 0.5  # ... and explain at least this share of the failing pixels
TERMS = {"ambient": "Ka", "diffuse": "Kd", "specular": "Ks"}
# A term is ok within twice the tolerance (+ 1e-5) on all but this share of the pixels it lights, those within
# TERM_OUTLIER_FACTOR times that bound.
TERM_OUTLIERS = 1e-3
TERM_OUTLIER_FACTOR = 4.0


def _clip(image):
    return np.clip(np.nan_to_num(image, nan=0.0), 0.0, 1.0)


def _nan_pixels(image) -> np.ndarray:
    return ~np.all(np.isfinite(image), axis=-1)


def _failing_pixels(rendered: np.ndarray, expected: Expectation) -> np.ndarray:
    """(H, W) bool: the judged pixels where the clipped render is off by more than the tolerance."""
    off = np.any(np.abs(_clip(rendered) - np.clip(expected.image, 0.0, 1.0)) > expected.tolerance, axis=-1)
    return off & (expected.mask == 0)


def mistakes_shown(case, mistakes, expected: Expectation) -> list[str]:
    """The ids of those of ``mistakes`` whose image fails the case: a passing submission does not make them there."""
    raster = expected.raster or mesh_raster(case.scene)
    tells, shown = _Tellable(case, expected, raster), []
    for mistake in mistakes:
        if tells.known.get(mistake.id) is False:
            continue
        image = render_variant(case.scene, mistake, raster)
        nan = _nan_pixels(image)[expected.mask == 0].any()  # an error verdict, not a pass
        shows = bool(nan) or bool(_failing_pixels(image, expected).any())
        tells.note(mistake.id, shows or not np.isfinite(image).all())
        if shows:
            shown.append(mistake.id)
    tells.save()
    return shown


_TELLABLE: dict[str, dict[str, bool]] = {}  # per expectation (_Tellable.key): mistake id -> whether it can tell it
_TELLABLE_FOLDER: list[Path] = []  # where a batch's processes share them (remember_tellable_in)


def remember_tellable_in(folder: Path) -> None:
    """Share which mistakes each case can tell with the other processes that use ``folder`` (a batch's
    submissions, each graded in a process of its own)."""
    folder.mkdir(parents=True, exist_ok=True)
    _TELLABLE_FOLDER[:] = [folder]


@functools.cache
def _mistakes_code_digest() -> bytes:
    """A digest of the sources a mistake's image comes from: the variants and the reference they are built of."""
    here = Path(__file__).resolve()
    sources = [here.with_name("variants.py"), *sorted((here.parents[2] / "reference_impl").glob("*.py"))]
    return hashlib.blake2b(b"".join(p.read_bytes() for p in sources), digest_size=16).digest()


class _Tellable:
    """Which known mistakes one expectation can tell: a mistake cannot where its image holds no NaN and lies within
    tolerance of the expected image on every judged pixel, so that it explains no failure there and needs no
    render the next time. On the shipped cases 43 % of the pairs are such, and a batch's diagnoses render the same
    pairs for every submission: each expectation's answers are kept in the process (the test suite diagnoses 77
    folders), and in the folder :func:`remember_tellable_in` names (``conformance grade``'s processes).
    The key is the case's hash, a digest of the expected image, its tolerance, its mask and the raster, and one of
    the code that renders the mistakes (a folder given by hand outlives a change of it)."""

    def __init__(self, case, expected: Expectation, raster):
        digest = hashlib.blake2b(str(getattr(case, "hash", "")).encode() + _mistakes_code_digest(), digest_size=16)
        for a in (expected.image, expected.tolerance, expected.mask, raster.pix, raster.tri, raster.bary):
            digest.update(np.ascontiguousarray(a).view(np.uint8))
        self.key, self.new = digest.hexdigest(), False
        self.known = _TELLABLE.setdefault(self.key, {})
        if _TELLABLE_FOLDER and not self.known:
            try:
                self.known.update(json.loads((_TELLABLE_FOLDER[0] / f"{self.key}.json").read_text()))
            except (OSError, ValueError):
                pass  # not written yet, or being written: computed here

    def note(self, mistake_id: str, tells: bool) -> None:
        self.new = self.new or mistake_id not in self.known
        self.known[mistake_id] = bool(tells)

    def save(self) -> None:
        if not (self.new and _TELLABLE_FOLDER):
            return
        path = _TELLABLE_FOLDER[0] / f"{self.key}.json"
        part = path.with_suffix(f".{os.getpid()}.part")
        try:
            part.write_text(json.dumps(self.known))
            os.replace(part, path)  # whole or not at all, for a process reading it meanwhile
        except OSError:  # the folder removed, the file open elsewhere (Windows): only renders are lost
            part.unlink(missing_ok=True)
        self.new = False


NAN_OUTPUT = "unknown (NaN output)"  # a term's status where the render holds NaN or infinity


def nan_output(terms: dict) -> bool:
    """Whether every term of a diagnosis is unknown because the render holds NaN or infinity."""
    return bool(terms) and all(str(status) == NAN_OUTPUT for status in terms.values())


def mistake_record(mistake, evidence: dict) -> dict:
    """A known mistake as a diagnosis names it."""
    return {"id": mistake.id, "description": mistake.description, "fix": mistake.fix, "evidence": evidence}


def diagnose_mistakes(case, rendered: np.ndarray, expected: Expectation, could_tell: list | None = None,
                      graded: bool = False) -> list[dict]:  # fmt: skip
    """The known mistakes that explain ``rendered``, best first, each with its evidence.

    ``could_tell``, if given, receives the id of every mistake whose image fails the case: one the case can tell.
    ``graded``: a student's render, for which a port's own mistakes (``Variant.graded`` False) are not tried.
    """
    scene = case.scene
    judged = expected.mask == 0
    raster = expected.raster or mesh_raster(scene)  # the grading expectation carries it
    broken = _nan_pixels(rendered)
    # Every measure below is over the judged pixels: taken out once, (n, 3), in the images' order.
    R = _clip(rendered[judged])
    E = np.clip(expected.image[judged], 0.0, 1.0)
    tolerance = expected.tolerance[judged]
    err_correct = float(np.abs(R - E).mean())
    failing = np.any(np.abs(R - E) > tolerance, axis=-1)
    candidates = []
    tells = _Tellable(case, expected, raster)
    for mistake in (m for m in MISTAKES if m.graded or not graded):
        if tells.known.get(mistake.id) is False:
            continue  # its image is the expected one here, without NaN: it explains no failure
        image = render_variant(scene, mistake, raster)
        M = _clip(image[judged])  # clipped once: the candidates keep it
        tells.note(mistake.id, np.any(np.abs(M - E) > tolerance) or not np.isfinite(image).all())
        # an image moved by a pixel shows at its border what no render of the scene says (the background, another
        # edge's row, garbage): left out (a port's column shift on case 02, whose plane runs off the image, was
        # unexplained on the 85 pixels of column 0)
        seen = _not_exposed(mistake.id, judged)
        if broken.any():
            # NaN output: which mistake makes NaN at the same pixels?
            nan_m = _nan_pixels(image)
            overlap = float((broken & nan_m).sum()) / max(float((broken | nan_m).sum()), 1.0)
            if overlap >= 0.5:
                candidates.append((1.0 - overlap, mistake, {"nan_pixels": int(broken.sum()), "nan_overlap": overlap}, M))
            continue
        if not np.any(np.abs(M - E) > tolerance):  # the case cannot tell this mistake: it explains no failure
            continue  # (a teacher reviewer's near miss on case 12 had been named 15 mistakes that leave it as it is)
        if could_tell is not None:
            could_tell.append(mistake.id)
        diff = np.abs(R - M)
        err_m = float(diff[seen].mean())
        within = np.all(diff <= tolerance + 1e-6, axis=-1)
        explained = float(within[failing & seen].mean()) if (failing & seen).any() else 0.0
        if err_m <= CLEARLY_BETTER * err_correct and explained >= EXPLAINED_SHARE:
            evidence = {
                "error_correct_model": err_correct,
                "error_this_mistake": err_m,
                "failing_pixels": int(failing.sum()),
                "explained_pixels": int((within & failing).sum()),
            }
            candidates.append((err_m, mistake, evidence, M))
    tells.save()
    if not candidates:
        return []
    candidates.sort(key=lambda c: c[0])
    best_image = candidates[0][3]
    named = []
    for score, mistake, evidence, M in candidates:
        same = np.all(np.abs(M - best_image) <= tolerance + 1e-6, axis=-1).mean() >= 0.99
        if same or score <= 1.1 * candidates[0][0]:
            named.append(mistake_record(mistake, evidence))
    return named


_EXPOSED = {"image-one-column-right": (slice(None), 0), "image-one-column-left": (slice(None), -1),
            "image-one-row-down": (0, slice(None)), "image-one-row-up": (-1, slice(None))}


def _not_exposed(mistake_id: str, judged: np.ndarray) -> np.ndarray:
    """(n,) bool over the judged pixels: all but the border row or column an image moved by one pixel
    (``image-one-*``) exposes."""
    keep = np.ones(judged.shape, dtype=bool)
    if mistake_id in _EXPOSED:
        keep[_EXPOSED[mistake_id]] = False
    return keep[judged]


# The fitted exponents of the middle 90 % of pixels within this share of their median: an output curve's agree to
# float32 rounding (0.00000 measured on gamma applied twice), a wrong factor or offset's to 0.005-0.017 at best.
CURVE_SPREAD = 0.002
EXPONENT_SPREAD = 0.02  # the same for a highlight's exponent (fit_specular_power)


def _power_fit(value: np.ndarray, base: np.ndarray, spread: float) -> tuple[float, float, float] | None:
    """``(lo, median, hi)`` of the middle 90 % of ``k = ln(value) / ln(base)``, the exponent of ``value = base ** k``
    per element, where the bases span a factor of 3 at least (over a narrow range any monotone change looks like a
    power) and those ``k`` agree within ``spread`` of their median; else None."""
    log_base = np.log(base)
    if np.subtract(*np.percentile(log_base, [95, 5])) < np.log(3.0):
        return None
    lo, median, hi = np.percentile(np.log(value) / log_base, [5, 50, 95])
    return (lo, median, hi) if hi - lo <= spread * median else None


def diagnose_output_curve(rendered: np.ndarray, expected: Expectation) -> dict | None:
    """The mistake "an output curve": ``rendered = expected ** k`` for one ``k`` on every judged pixel.

    No fixed image names it (gamma applied twice is ``k = 1/4.84``, a decode instead of an encode
    ``k = 2.2``), so ``k`` is fitted: ``ln R / ln E`` per pixel where both lie well inside (0, 1). It
    is named when those agree (the middle 90 % within :data:`CURVE_SPREAD` of their median), the
    median is not 1, the colours span a factor of 3 at least, and the curve explains at least half
    of the failing pixels with half the correct model's error; :func:`diagnose` drops it where a
    term matches (a curve changes every term). A wrong factor (``0.5 E``) or offset gives exponents
    that vary with ``E``, and is not taken for a curve.
    """
    judged = expected.coverage & (expected.mask == 0)
    if _nan_pixels(rendered).any():
        return None
    R, E = _clip(rendered), np.clip(expected.image, 0.0, 1.0)
    r, e = R[judged].ravel(), E[judged].ravel()
    inside = (e > 0.05) & (e < 0.9) & (r > 1e-3) & (r < 0.999)
    if inside.sum() < 100:
        return None
    fit = _power_fit(r[inside], e[inside], CURVE_SPREAD)
    if fit is None or abs(fit[1] - 1) < 0.05:
        return None
    lo, median, hi = fit
    failing = np.any(np.abs(R - E) > expected.tolerance, axis=-1) & judged
    curve = np.abs(R - np.power(E, median))
    within = np.all(curve <= expected.tolerance + 2 * abs(hi - lo) * np.abs(np.log(np.maximum(E, 1e-3))) * E + 1e-6,
                    axis=-1)  # fmt: skip  the fitted k is known to hi - lo: dE^k/dk = E^k ln E
    err_correct, err_curve = float(np.abs(R - E)[judged].mean()), float(curve[judged].mean())
    if not failing.any() or within[failing].mean() < EXPLAINED_SHARE or err_curve > CLEARLY_BETTER * err_correct:
        return None
    hint = {k_: name for k_, name in ((1 / 4.84, "pow(colour, 1/2.2) twice"), (2.2, "pow(colour, 2.2)"))
            if abs(median - k_) < 0.03 * k_}  # fmt: skip
    return {"id": "output-curve",
            "description": f"the output is the expected colour raised to the power {median:.3g}"
                           + (f" ({next(iter(hint.values()))})" if hint else ""),
            "fix": "write the linear colour: no pow, gamma or sRGB encoding of the output",
            "evidence": {"error_correct_model": err_correct,
                         "error_this_mistake": err_curve, "failing_pixels": int(failing.sum()),
                         "explained_pixels": int((within & failing).sum()), "exponent": float(median)}}  # fmt: skip


def diagnose_output_cap(rendered: np.ndarray, expected: Expectation) -> dict | None:
    """The mistake "the output capped": ``rendered = min(expected, c)`` for one ``c < 1`` on every judged pixel.

    ``c`` is the brightest channel the render shows on the object. Named where five judged pixels or more are
    expected brighter than ``c`` beyond their tolerance and a tenth of them darker (which show it is a cap),
    ``min(E, c)`` is within tolerance of nine in ten of the failing pixels, and nine in ten of those are expected
    brighter than ``c``: the colours below it are right.
    A teacher reviewer's ``clamp(colour, 0.0, 0.9)`` was told "the ambient, diffuse and specular terms are
    wrong", on the few hundred pixels brighter than 0.9 of each failing case.
    """
    judged = expected.coverage & (expected.mask == 0)
    if _nan_pixels(rendered).any() or not judged.any():
        return None
    R, E = _clip(rendered), np.clip(expected.image, 0.0, 1.0)
    cap = float(R[judged].max())
    tolerance = expected.tolerance
    above = np.any(E > cap + tolerance, axis=-1) & judged
    below = np.all(E < cap - tolerance, axis=-1) & judged  # the colours that show a cap: an unlit image has none
    if not 0.05 < cap < 1.0 - 2 * DISPLAY_STEP or above.sum() < 5 or below.sum() < max(100, 0.1 * judged.sum()):
        return None
    failing = np.any(np.abs(R - E) > tolerance, axis=-1) & judged
    capped = np.all(np.abs(R - np.minimum(E, cap)) <= tolerance + 1e-6, axis=-1)
    # the colours below the cap right (a diff reviewer's unlit images were taken for a cap at their brightest)
    if not failing.any() or capped[failing].mean() < 0.9 or (failing & ~above).sum() > 0.1 * failing.sum():
        return None
    return {"id": "output-capped",
            "description": f"the output is cut off at {cap:.3g}: every colour brighter than that comes out as {cap:.3g} "
                           "(a clamp, min or cap on the colour below 1)",
            "fix": "write the colour as the model gives it: the output clamps to [0, 1] alone, so no clamp(..., 0, "
                   f"{cap:.3g}) or min(..., {cap:.3g})",
            "evidence": {"failing_pixels": int(failing.sum()), "explained_pixels": int((capped & failing).sum()),
                         "cap": cap}}  # fmt: skip


def diagnose_background(rendered: np.ndarray, expected: Expectation, background: np.ndarray) -> dict | None:
    """The port's mistake "background": the pixels off the object show one colour, not the case's background.

    Named where nine in ten of the judged pixels the object does not cover fail, all within 1e-3 of one colour
    (a port engineer's port cleared to black whatever the case said). Ask it before :func:`diagnose_outline`,
    which would take every such pixel for the object drawn there.
    """
    off = ~expected.coverage & (expected.mask == 0)
    if _nan_pixels(rendered).any() or off.sum() < 16:
        return None
    shown, bg = _clip(rendered)[off], np.clip(background, 0.0, 1.0)
    failing = np.any(np.abs(shown - bg) > expected.tolerance[off], axis=-1)
    colour = np.median(shown, axis=0)
    if failing.mean() < 0.9 or np.abs(shown - colour).max() > 1e-3:
        return None
    said = lambda c: "(" + ", ".join(f"{x:.3g}" for x in c) + ")"
    off_by = float(np.abs(colour - bg).max())
    # float16, 8 and 16 bits (a port reviewer's UNORM16 output was told (0.25, 0.3, 0.35) is not (0.25, 0.3, 0.35))
    rounded = [bg.astype(np.float16).astype(np.float64), np.round(bg * 255) / 255, np.round(bg * 65535) / 65535]
    if any(np.abs(colour - r).max() <= 1e-6 for r in rounded):  # the background, stored with less precision (a
        # case reviewer's float16 port was told that (0.25, 0.3, 0.35) is not (0.25, 0.3, 0.35))
        return {"id": "output-precision", "description": f"every pixel off the object shows the background "
                f"{said(bg)} off by {off_by:.2g}, as a float16, 8-bit or 16-bit image stores it",
                "fix": "hand back the image in float32 (32-bit floats per channel), not rounded to fewer bits",
                "evidence": {"failing_pixels": int(failing.sum()), "colour": colour.tolist()}}  # fmt: skip
    return {"id": "background", "description": f"every pixel off the object shows {said(colour)}, where the "
            f"case's background is {said(bg)}", "fix": "clear the image to the case's background colour "
            "(case.scene.background) before drawing", "evidence": {"failing_pixels": int(failing.sum()),
                                                                   "colour": colour.tolist()}}  # fmt: skip


def diagnose_outline(rendered: np.ndarray, expected: Expectation, background: np.ndarray) -> dict | None:
    """The pseudo-mistake "outline": the object is drawn where the background is expected.

    A shader cannot colour a pixel that no triangle covers, so judged background pixels that show
    something else (16 at least, and a tenth of the outline's length: a rasteriser's ties lie in the
    don't-care band along the outline) mean the vertices are placed otherwise. Then
    no lighting term can be judged from the image. Pixels of the object that show the background are
    counted too, as evidence only: lighting that comes out 0 on a black background shows the same.
    A known mistake of the geometry (``matrix-transposed``, ``image-flipped``, ...) is named before this.
    """
    if _nan_pixels(rendered).any():
        return None
    shown = _clip(rendered)
    # within half a display step of the background: a port's half-float target (0.1 reads 0.0999755) draws no object
    bg = np.all(np.abs(shown - background) <= np.maximum(expected.tolerance, DISPLAY_STEP / 2), axis=-1)
    judged = expected.mask == 0
    outside = judged & ~expected.coverage & ~bg
    missing = judged & expected.coverage & bg & np.any(np.abs(np.clip(expected.image, 0, 1) - background)
                                                        > expected.tolerance, axis=-1)  # fmt: skip
    c = expected.coverage
    rim = np.zeros_like(c)  # the object's pixels next to a background one: the outline's length in pixels
    rim[:, 1:] |= c[:, 1:] & ~c[:, :-1]
    rim[:, :-1] |= c[:, :-1] & ~c[:, 1:]
    rim[1:] |= c[1:] & ~c[:-1]
    rim[:-1] |= c[:-1] & ~c[1:]
    n = int(outside.sum())
    if n < max(16, 0.1 * int(rim.sum())):
        return None
    return {"id": "outline", "description": "the object is drawn elsewhere or in another shape: pixels where the "
            "background is expected show it",
            "fix": "place the vertices as the lab does, gl_Position = MVP * vec4(vs_in_pos, 1.0), with nothing "
            "added to the position; the lighting cannot be judged until the object is where it should be",
            "evidence": {"drawn_outside": n, "background_inside": int(missing.sum())}}  # fmt: skip


def _absurd_term(rendered: np.ndarray, expected: Expectation, contributions: dict) -> str | None:
    """The one term whose zeroed re-render has none of the image's absurd values (:func:`absurd_output`), if any."""
    image = np.asarray(rendered, dtype=np.float64)[..., :3]
    brightest = float(np.max(expected.image, initial=0.0))
    if not contributions or not np.all(np.isfinite(image)) or absurd_output(image, brightest) is None:
        return None
    with np.errstate(invalid="ignore", over="ignore"):
        clean = [t for t, (term, _) in contributions.items()
                 if np.all(np.isfinite(image - term)) and absurd_output(image - term, brightest) is None]  # fmt: skip
    return clean[0] if len(clean) == 1 else None


def diagnose_negative_output(rendered: np.ndarray, expected: Expectation) -> dict | None:
    """The pseudo-mistake "negative-output": the colour written is negative (below half a display step) on at least
    half of the object's judged pixels, which a display shows black (a teacher reviewer's ``-vec4(...)`` in flat.frag
    was told all three terms were wrong). The lighting is never negative: a sign is flipped."""
    judged = (expected.mask == 0) & expected.coverage
    image = np.asarray(rendered)[..., :3]
    if not judged.any() or not np.all(np.isfinite(image[judged])):
        return None
    negative = judged & np.any(image < -DISPLAY_STEP / 2, axis=-1)
    if negative.sum() < 0.5 * judged.sum():
        return None
    return {"id": "negative-output", "description": "the colour written is negative on most of the object's pixels, "
            "which a display shows black", "fix": "the lighting is never negative: look for a flipped sign, such as -vec4(...) or a "
            "subtraction the wrong way round, in what is written to the colour output",
            "evidence": {"negative_pixels": int(negative.sum()), "judged_pixels": int(judged.sum()),
                         "lowest": float(image[judged].min())}}  # fmt: skip


def diagnose_discarded(rendered: np.ndarray, expected: Expectation, background: np.ndarray,
                       references: dict) -> dict | None:  # fmt: skip
    """The pseudo-mistake "discarded": fragments of the object not drawn (a teacher's ``if (ndl <= 0) discard;``
    was told "the ambient term is wrong", which is true of nothing else in its image).

    Said with ``ndl <= 0`` where the failing pixels are the ones the light does not reach (the reference's diffuse
    term is 0 there and the ambient term is not: at least 90 % of each in the other) and a quarter of them at least
    show the background (the others show the far side of the object, drawn behind: there is no culling); else where
    the object shows the background colour on 90 % of its failing pixels at least (16 or more).
    """
    if _nan_pixels(rendered).any():
        return None
    shown, E = _clip(rendered), np.clip(expected.image, 0.0, 1.0)
    judged = (expected.mask == 0) & expected.coverage
    failing = judged & np.any(np.abs(shown - E) > expected.tolerance, axis=-1)
    holes = failing & np.all(np.abs(shown - background) <= np.maximum(expected.tolerance, DISPLAY_STEP / 2), axis=-1)
    n, f = int(holes.sum()), int(failing.sum())
    if n < 16:
        return None
    evidence = {"background_inside": n, "failing_pixels": f}
    diffuse, ambient = references.get("diffuse"), references.get("ambient")
    if ambient is not None:
        unlit = judged & np.any(ambient > 1e-4, axis=-1)
        if diffuse is not None:  # None: the light reaches no pixel of the object
            unlit &= ~np.any(np.abs(diffuse) > 1e-6, axis=-1)
        inside = int((failing & unlit).sum())
        if inside >= 0.9 * f and inside >= 0.9 * int(unlit.sum()) and n >= 0.25 * f:
            # the far side shows through only where they are discarded; the background alone, also where the ambient
            # term is left out of them (a teacher reviewer's ambient inside the ndl > 0 test had been told "discarded")
            how = ("are discarded: the far side of the object behind them shows through" if n < 0.9 * f else
                   "show the background colour: they are discarded, or their ambient term is left out (computed "
                   "inside the ndl > 0 test)")  # fmt: skip
            return {"id": "discarded", "description": f"the fragments the light does not reach (ndl <= 0) {how}",
                    "fix": "light every fragment with the ambient term (times the texture): where ndl <= 0 only the "
                    "diffuse and specular terms are 0, so no discard there, and the ambient term outside the test",
                    "evidence": evidence, "terms": ["ambient"]}  # fmt: skip
    if n < 0.9 * f:
        return None
    return {"id": "discarded", "description": "pixels of the object show the background colour: the fragment shader "
            "discards them or writes no colour there",
            "fix": "write the colour output for every fragment, and discard none (the model lights every pixel of "
            "the object, with the ambient term at least)", "evidence": evidence}  # fmt: skip


def _with_zeroed(case, term: str):
    """The case with the term's coefficient (Ka, Kd or Ks) set to 0."""
    return replace(case, scene=replace(case.scene, material=replace(case.scene.material, **{TERMS[term]: np.zeros(3)})))


def reference_terms(case, expected: Expectation) -> dict:
    """``term -> the reference's contribution image``, or ``None`` for a term the case does not light."""
    judged = expected.mask == 0
    E = mesh_expectation(case.scene).image
    out = {}
    for term in TERMS:
        contribution = E - mesh_expectation(_with_zeroed(case, term).scene).image
        out[term] = contribution if np.abs(contribution[judged]).max(initial=0.0) > 1e-4 else None
    return out


# Failing pixels, as a share of the object's, that rasterising differently can account for: a port snapping to 4
# sub-pixel bits fails 1-60 pixels of 13 000-56 000 on the shipped cases.
COVERAGE_SHARE = 0.01


# How far a port's error may be from the model's own in float16, either way, and still be said to be that: the
# rounding of one implementation is not another's (a float16 port's median and 99th percentile were 0.24-1.1 times
# the reference's in float16 on eight shipped cases, and 1e-13 times in float64).
HALF_PRECISION_FACTOR = 5.0


def diagnose_half_precision(case, rendered: np.ndarray, expected: Expectation) -> dict | None:
    """The pseudo-mistake "half-precision": the image is off from the model as much as the model computed in
    float16 is (the reference's own pipeline in ``np.float16``), its median and 99th-percentile error on the
    object's judged pixels each within :data:`HALF_PRECISION_FACTOR` of that one's. A port computing in half
    precision (a GLSL ES port with ``mediump``) had failed every case undiagnosed (a case reviewer's).
    """
    import warnings

    judged = (expected.mask == 0) & expected.coverage
    if _nan_pixels(rendered).any() or judged.sum() < 16:
        return None
    E = np.clip(expected.image, 0.0, 1.0)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        half = np.clip(mesh_expectation(case.scene, dtype=np.float16).image, 0.0, 1.0)
    err = np.abs(_clip(rendered) - E)[judged]
    err16 = np.abs(half - E)[judged]
    if not np.isfinite(err16).all():
        return None
    ours, theirs = np.percentile(err, (50, 99)), np.percentile(err16, (50, 99))
    if theirs[1] <= 0 or not all(t / HALF_PRECISION_FACTOR <= o <= t * HALF_PRECISION_FACTOR
                                 for o, t in zip(ours, theirs) if t > 0):  # fmt: skip
        return None
    return {"id": "half-precision", "description": f"the image is off from the model as much as the model "
            f"computed in float16 is (median error {ours[0]:.1e}, 99th percentile {ours[1]:.1e}; in float16 "
            f"{theirs[0]:.1e} and {theirs[1]:.1e})",
            "fix": "compute in float32 at least (a GLSL ES port: highp, not mediump): half precision rounds each "
            "step to 2^-11 of its value, and pow multiplies that by the exponent",
            "evidence": {"median_error": float(ours[0]), "p99_error": float(ours[1]),
                         "float16_median_error": float(theirs[0]), "float16_p99_error": float(theirs[1])}}  # fmt: skip


def diagnose_admissible(case, rendered: np.ndarray, expected: Expectation) -> dict | None:
    """A port's image that is one of the lab's admissible ways (:data:`~conformance.grading.variants.ADMISSIBLE`),
    which ``run`` judges strictly: said as such. Either a way whose image differs (the normal normalised per
    vertex too), or one whose image is the lab's but whose rounding is wider (``Variant.extra_tolerance``: the flat
    face normal from screen-space derivatives), which ``conformance grade`` adds to the tolerance.

    Named where the variant's image, within its tolerance, holds all but :data:`TERM_OUTLIERS` of the judged pixels
    and the lab's model fails more of them (a case reviewer's port failed case 12 on 20 938 pixels, undiagnosed; a
    second one's flat shader with the derivatives' normal failed 2850 pixels of a fine sphere, told a coverage gap).
    """
    from conformance.grading.variants import ADMISSIBLE

    if _nan_pixels(rendered).any():
        return None
    judged = expected.mask == 0
    R, E, tolerance = _clip(rendered[judged]), np.clip(expected.image[judged], 0.0, 1.0), expected.tolerance[judged]
    failing = int(np.any(np.abs(R - E) > tolerance, axis=-1).sum())
    raster = expected.raster or mesh_raster(case.scene)
    for variant in (v for v in ADMISSIBLE if v.changes_image or v.extra_tolerance is not None):
        if variant.changes_image:
            image, widened = np.clip(render_variant(case.scene, variant, raster)[judged], 0.0, 1.0), tolerance
        else:
            extra = variant.extra_tolerance(case.scene, replace(expected, raster=raster))[judged]
            image, widened = E, tolerance + extra
        off = int(np.any(np.abs(R - image) > widened, axis=-1).sum())
        if off <= TERM_OUTLIERS * len(R) and off < failing:
            said = "one of the ways the lab admits" if variant.changes_image else "the lab's, within the wider rounding of a way it admits"
            return {"id": variant.id, "description": f"the image is {said}: {variant.description} ({variant.why})",
                    "fix": "conformance grade accepts it; run judges a port against the lab's one model: to pass it, "
                    "do as the lab's shaders do", "evidence": {"failing_pixels": failing, "off_the_variant": off}}  # fmt: skip
    return None


def _edge_pixels(tri: np.ndarray, between_triangles: bool = False) -> np.ndarray:
    """(H, W) bool: the pixels whose visible triangle differs from a 4-neighbour's (an edge or the outline); with
    ``between_triangles``, only where both are covered (an edge between two triangles, not the outline)."""
    across, down = tri[:, 1:] != tri[:, :-1], tri[1:] != tri[:-1]
    if between_triangles:
        across &= (tri[:, 1:] >= 0) & (tri[:, :-1] >= 0)
        down &= (tri[1:] >= 0) & (tri[:-1] >= 0)
    edge = np.zeros(tri.shape, dtype=bool)
    edge[:, 1:] |= across
    edge[:, :-1] |= across
    edge[1:] |= down
    edge[:-1] |= down
    return edge


def diagnose_cracks(rendered: np.ndarray, expected: Expectation, background: np.ndarray) -> dict | None:
    """The port's mistake "cracks": every failing pixel lies on an edge between two triangles, inside the object,
    and shows the background: neither triangle drew it (a port reviewer's tie rule that gives a centre exactly on
    an edge to neither failed 1.35 % of a plane seen from above, more than :func:`diagnose_coverage` takes, and was
    told nothing)."""
    tri = expected.triangle
    if tri is None or _nan_pixels(rendered).any():
        return None
    R, E = _clip(rendered), np.clip(expected.image, 0.0, 1.0)
    failing = np.any(np.abs(R - E) > expected.tolerance, axis=-1) & (expected.mask == 0)
    # covered, beside a 4-neighbour covered by another triangle: on an edge between two (its end may touch the outline)
    between = _edge_pixels(tri, between_triangles=True)
    n = int(failing.sum())
    shows_background = np.all(np.abs(R - np.clip(background, 0.0, 1.0)) <= 1e-3, axis=-1)
    if n == 0 or not (between & shows_background)[failing].all():
        return None
    return {"id": "cracks", "description": f"every failing pixel ({n}) lies on an edge between two triangles and "
            "shows the background: neither triangle drew it",
            "fix": "give a pixel centre exactly on an edge to one of the two triangles (a tie rule such as "
            "OpenGL's top-left rule: E(x, y) > 0, or = 0 on a top or left edge), and snap both triangles' shared "
            "corners alike (docs/backends.md)", "evidence": {"failing_pixels": n}}  # fmt: skip


def diagnose_coverage(rendered: np.ndarray, expected: Expectation) -> dict | None:
    """The port's mistake "coverage": every failing pixel lies where the visible triangle changes.

    A pixel next to a triangle edge or the outline (its own triangle differs from a 4-neighbour's) is
    where another rasteriser may cover it otherwise; where every failing pixel is one, and they are
    few (:data:`COVERAGE_SHARE` of the object), the shading is right and the coverage is not: fewer
    than 8 sub-pixel bits, another tie rule, or vertices placed slightly elsewhere. A shading mistake
    fails pixels inside the triangles too; the few that fail only next to edges (an unclamped diffuse
    term on case 11) are named as themselves first, so this is asked only where no known mistake
    explains the image.
    """
    tri = expected.triangle
    if tri is None or _nan_pixels(rendered).any():
        return None
    R, E = _clip(rendered), np.clip(expected.image, 0.0, 1.0)
    failing = np.any(np.abs(R - E) > expected.tolerance, axis=-1) & (expected.mask == 0)
    n = int(failing.sum())
    if n == 0 or n > COVERAGE_SHARE * max(int((tri >= 0).sum()), 1):
        return None
    if not _edge_pixels(tri)[failing].all():  # the triangle changes between neighbours
        return None
    return {"id": "coverage", "description": f"every failing pixel ({n}) lies on a triangle's edge or the outline: "
            "the shading is right, the pixels each triangle covers are not",
            "fix": "rasterise as OpenGL does: vertices snapped to 1/256 pixel (8 sub-pixel bits), pixel centres at "
            "(x + 0.5, y + 0.5), one tie rule for a centre exactly on an edge (docs/backends.md)",
            "evidence": {"failing_pixels": n, "on_edges": n}}  # fmt: skip


def diagnose_terms(case, rendered: np.ndarray, expected: Expectation, rerender, contributions=None,
                   references: dict | None = None) -> dict:  # fmt: skip
    """``{"ambient": ..., "diffuse": ..., "specular": ...}``: each ``ok``, ``missing``, ``wrong`` or ``not in case``
    (its coefficient is 0). A term the case lights nowhere (a light behind the surface) is ``ok`` where the
    submission's stays dark too, and ``wrong`` where it does not.

    ``rerender(case)`` renders a modified case with the submission. ``contributions``, a dict, receives
    ``term -> (submission's, reference's)`` contribution images of the terms compared. ``references``, a dict,
    holds (or, when empty, receives) :func:`reference_terms` of the case.
    """
    if _nan_pixels(rendered).any():
        return {term: NAN_OUTPUT for term in TERMS}
    R = rendered.astype(np.float64)
    references = {} if references is None else references
    if not references:
        references.update(reference_terms(case, expected))
    out = {}
    for term, coefficient in TERMS.items():
        modified, reference_term = _with_zeroed(case, term), references[term]
        if reference_term is None and not np.any(np.asarray(getattr(case.scene.material, coefficient)) > 0):
            out[term] = "not in case"
            continue
        if reference_term is None:  # the case lights the term nowhere, and checks that it stays dark (case 09's
            reference_term = np.zeros_like(R)  # light behind: a teacher's unguarded highlight passed its item)
        try:
            submission_term = R - np.nan_to_num(rerender(modified).astype(np.float64))
        except Exception as exc:  # noqa: BLE001  the re-render broke: say so, do not guess
            out[term] = f"unknown ({exc})"
            continue
        if contributions is not None:
            contributions[term] = (submission_term, reference_term)
        out[term] = _term_status(submission_term, reference_term, expected, RENDER_ROUNDING * np.abs(R))
    return out


# Two float32 renders of one colour, each rounded to 2^-24 of it and computed in orders that may differ: their
# difference is off by a few steps of it. Below 1 it is under 2.4e-7, within the 1e-5 every bound has.
RENDER_ROUNDING = 2.0**-22


def _term_status(submission_term: np.ndarray, reference_term: np.ndarray, expected: Expectation,
                 rounding: np.ndarray | float = 0.0) -> str:  # fmt: skip
    """``ok``, ``missing`` or ``wrong``: the submission's contribution of a term against the reference's.

    ``rounding``: what the two float32 renders the contribution is the difference of may carry beyond the
    reference's tolerance, :data:`RENDER_ROUNDING` times their magnitude (a teacher reviewer's exp(s x) instead of
    pow made highlights of 8 000, whose float32 step, 5e-4, took the ambient and diffuse terms for wrong).
    """
    judged = expected.mask == 0
    err = np.abs(submission_term - reference_term)
    bound = 2 * expected.tolerance + 1e-5 + rounding
    off = np.any(err > bound, axis=-1) & judged
    # The difference of two renders carries the rounding of the submission's own values, which the
    # reference's tolerance does not bound where those are far off (a highlight 40 times too bright
    # made the ambient term off by 1.03x the bound on 1 pixel of 28 902): a few pixels a little over
    # are forgiven, none far over (an unclamped diffuse term is off on 22 pixels of case 11, by 0.03).
    lit = judged & np.any((np.abs(reference_term) > 1e-4) | (np.abs(submission_term) > 1e-4), axis=-1)
    far = np.any(err > TERM_OUTLIER_FACTOR * bound, axis=-1) & judged
    if not far.any() and off.sum() <= TERM_OUTLIERS * max(int(lit.sum()), 1):
        return "ok"
    if np.abs(submission_term[judged]).max(initial=0.0) <= 1e-4:
        return "missing"
    return "wrong"


def _other_coefficient_note(case, term: str, other: str, terms: dict, contributions: dict, references: dict,
                            expected: Expectation) -> str | None:  # fmt: skip
    """The note where ``term``'s light is written with ``other``'s coefficient, instead of its own or as well.

    Zeroing ``other``'s coefficient then takes ``term``'s light away too, and ``other`` is checked "wrong" when
    it is right once that light is counted (teachers' students were charged both items: the diffuse one for an
    ambient ``La * Kd`` or ``La * Ka * Kd``; the specular one, as kd-ks-swapped, for a diffuse ``Ld * Ks``):

    - *instead*: zeroing its own coefficient changes nothing ("missing"), and ``other``'s contribution is its
      own plus the reference's ``term`` light scaled by ``other``'s coefficient over its own;
    - *as well*: ``term``'s contribution is wrong, and ``other``'s, less it, is right.
    """
    if terms.get(other) != "wrong" or other not in contributions:
        return None
    own, coefficient = TERMS[term], TERMS[other]
    light = "L" + own[1:]  # Ka -> La
    K_own, K_other = (np.asarray(getattr(case.scene.material, k), dtype=np.float64) for k in (own, coefficient))
    submission_other, reference_other = contributions[other]
    if terms.get(term) == "not in case":
        # its coefficient is 0 here, and its light shows all the same, in the other's contribution: the term's
        # light with the other's coefficient (a teacher's Gouraud Ls * Kd was told "the diffuse term is wrong" on
        # case 15, whose Ks is 0)
        lit = replace(case, scene=replace(case.scene, material=replace(case.scene.material, **{own: K_other})))
        light_term = mesh_expectation(lit.scene).image - mesh_expectation(_with_zeroed(lit, term).scene).image
        if (np.abs(light_term[expected.mask == 0]).max(initial=0.0) > 1e-4
                and _term_status(submission_other, reference_other + light_term, expected) == "ok"):  # fmt: skip
            return f"The {term} light is {light} * {coefficient}: it is {light} * {own}, which is 0 in this case."
        return None
    if references.get(term) is None:
        return None
    if terms.get(term) == "missing":
        if (np.all(K_own > 0) and not np.allclose(K_own, K_other)
                and _term_status(submission_other, reference_other + references[term] * (K_other / K_own), expected)
                == "ok"):  # fmt: skip
            return f"The {term} light is {light} * {coefficient}: it is {light} * {own}."
    elif terms.get(term) == "wrong" and term in contributions:
        submission_term = contributions[term][0]
        if _term_status(submission_other - submission_term, reference_other, expected) == "ok":
            if _term_status(submission_term, references[term] * K_other, expected) == "ok":
                return f"The {term} light is {light} * {own} * {coefficient}: it is {light} * {own}."
            return f"The {term} light changes with {coefficient} too: it is {light} * {own}, without {coefficient}."
    return None


def _charge_the_term_written_with_another_coefficient(case, pairs, terms, contributions, references, expected,
                                                      notes: list) -> None:  # fmt: skip
    """For each ``(term, other)`` of ``pairs`` that :func:`_other_coefficient_note` explains: ``term`` wrong,
    ``other`` ok, and the note added."""
    for term, other in pairs:
        note = _other_coefficient_note(case, term, other, terms, contributions, references, expected)
        if note:
            terms.update({term: "wrong", other: "ok"})
            notes.append(note)


def fit_specular_power(scene, submission_term: np.ndarray, reference_term: np.ndarray, judged,
                       expected: Expectation | None = None) -> float | None:  # fmt: skip
    """The exponent the submission's highlight has, where it is one power of the reference's and another exponent.

    The specular term is ``Ls Ks x^s``; where the submission's is ``Ls Ks x^s'`` (an exponent off by one,
    truncated to an integer, halved), ``ln(sub) / ln(ref) = s' / s`` on every pixel. Fitted like
    :func:`diagnose_output_curve` (the middle 90 % within :data:`EXPONENT_SPREAD` of the median, over
    values that span a factor of 3), on untextured Phong and flat cases. Gouraud interpolates the powers
    (and a texture multiplies them), so there the exponent is searched for (:func:`_search_gouraud_power`,
    which needs the case's ``expected``).
    """
    if scene.shading == "gouraud":
        return None if expected is None else _search_gouraud_power(scene, submission_term, judged, expected)
    if not scene.texture.is_white:
        return None
    ls_ks = np.asarray(scene.light.Ls) * np.asarray(scene.material.Ks)
    channels = ls_ks > 1e-3
    if not channels.any():
        return None
    ref = reference_term[judged][:, channels] / ls_ks[channels]
    sub = submission_term[judged][:, channels] / ls_ks[channels]
    use = (ref > 1e-3) & (ref < 0.9) & (sub > 1e-4) & (sub < 0.999)
    fit = _power_fit(sub[use], ref[use], EXPONENT_SPREAD) if use.sum() >= 50 else None
    if fit is None or abs(fit[1] - 1) < 0.005:
        return None
    return float(scene.material.specular_power * fit[1])


def _search_gouraud_power(scene, submission_term: np.ndarray, judged, expected: Expectation) -> float | None:
    """The exponent ``s'`` whose Gouraud highlight the submission's specular contribution is, if there is one.

    The reference's contribution with exponent ``s'`` (the case with ``Ka = Kd = 0``) is, per pixel, a blend of
    the corners' ``x_j^s'``, each of which falls as ``s'`` grows, so its squared distance on the ``judged``
    pixels to a highlight made with one exponent has one minimum: golden-section search over ``ln s'`` from
    ``s / 64`` to ``64 s``, to 1e-4 relative. The exponent found is told only where its highlight then matches the
    submission's as :func:`_term_status` asks of a term (a teacher's student changed the exponent in the Gouraud
    shader alone and was told only that the specular term is wrong).
    """
    s = float(scene.material.specular_power)
    if not judged.any() or s <= 0:
        return None
    # the specular light alone, on a black background: the contribution of the term, as diagnose_terms takes it
    alone = replace(scene, material=replace(scene.material, Ka=np.zeros(3), Kd=np.zeros(3)), background=np.zeros(3))
    sub = submission_term[judged]

    def highlight(power: float) -> np.ndarray:
        scaled = replace(alone, material=replace(alone.material, specular_power=power))
        return mesh_expectation(scaled).image

    def distance(log_power: float) -> float:
        return float(np.sum((highlight(np.exp(log_power))[judged] - sub) ** 2))

    lo, hi = np.log(s) - np.log(64.0), np.log(s) + np.log(64.0)
    golden = (np.sqrt(5.0) - 1) / 2
    a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
    fa, fb = distance(a), distance(b)
    while hi - lo > 1e-4:
        if fa <= fb:
            hi, b, fb = b, a, fa
            a = hi - golden * (hi - lo)
            fa = distance(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + golden * (hi - lo)
            fb = distance(b)
    fitted = float(np.exp((lo + hi) / 2))
    if abs(fitted / s - 1) < 0.005 or abs(np.log(fitted / s)) > np.log(64.0) - 1e-3:  # the model's, or no minimum
        return None
    fitted = float(np.round(fitted)) if abs(fitted - np.round(fitted)) < 1e-3 * fitted else fitted
    return fitted if _term_status(submission_term, highlight(fitted), expected) == "ok" else None


FACTOR_SPREAD = 0.01  # a term's ratio to the model's: the middle 90 % within this share of its median


def fit_term_factor(submission_term: np.ndarray, reference_term: np.ndarray, rendered: np.ndarray, judged) -> float | None:
    """The factor the submission's term is of the model's, where it is one factor everywhere and not 1.

    A teacher's student divided the diffuse light by pi, another multiplied the highlight by (s + 2) / (2 pi), as
    physically based shading does; both were told only that the term is wrong. Over the judged channels where the
    model's term is above 1e-3 and the render is not clipped, the middle 90 % of ``sub / ref`` must lie within
    :data:`FACTOR_SPREAD` of their median, on at least 50 values, and the model's term must vary by 1.5x over them
    (on a plane under a directional light it is one value, and any wrong term would fit: a diff reviewer's). The
    caller fits untextured cases only, where that variation is the lighting's.
    """
    use = _unclipped(rendered, judged)
    ref, sub = reference_term[use], submission_term[use]
    per_pixel = ref.sum(axis=-1)  # over the pixels, not the channels (whose Kd differ)
    lit = per_pixel[per_pixel > 3e-3]
    if not lit.size or np.percentile(lit, 95) < 1.5 * np.percentile(lit, 5):  # the same everywhere (a plane under a
        return None  # directional light)
    median = _steady_ratio(sub, ref)
    return None if median is None or abs(median - 1) < 0.02 else median


def fit_constant_offset(rendered: np.ndarray, expected: Expectation, judged) -> np.ndarray | None:
    """The colour a submission adds to the model's everywhere on the object (per channel), where it is one.

    A teacher reviewer's ``La * Ka + 0.05`` scored 0 %, every term told right (zeroing ``Ka`` keeps the 0.05) and
    nothing named. Over the judged pixels where neither the render nor the model is clipped, the offset is the
    median difference; it is said where it is above 1e-3 and 3 times the median tolerance in some channel, and where
    the render less it is the model's within tolerance on 99 % of those pixels, on at least 50 of them and half
    the judged ones, none of which is NaN or infinite.
    """
    raw = np.asarray(rendered, dtype=np.float64)[judged]
    if not np.all(np.isfinite(raw)):  # NaN or inf somewhere: not one colour added everywhere (a teacher reviewer's
        return None  # exp instead of pow, inf in its highlight, was told "the model's plus a constant")
    shown, model = _clip(raw), np.asarray(expected.image, np.float64)[judged]
    tolerance = expected.tolerance[judged]
    inside = np.all((shown > 1e-3) & (shown < 1 - 1e-3) & (model > 0) & (model < 1), axis=-1)
    if inside.sum() < max(50, inside.size // 2):  # most of the object, or "everywhere" is not said
        return None
    difference = shown[inside] - model[inside]
    offset = np.median(difference, axis=0)
    if not np.any((np.abs(offset) > 1e-3) & (np.abs(offset) > 3 * np.median(tolerance[inside], axis=0))):
        return None
    within = np.all(np.abs(difference - offset) <= tolerance[inside] + 1e-6, axis=-1)
    return offset if within.mean() >= 0.99 else None


def _whole_lighting_factor(terms: dict, contributions: dict, rendered, judged) -> float | None:
    """The factor every term is of the model's, where two terms at least are wrong and none is right or missing,
    each is one factor everywhere (:func:`_steady_ratio`: the ambient too, which is the same everywhere), the same to
    2 %, and one of them varies enough for :func:`fit_term_factor` to fit it."""
    wrong = [t for t, status in terms.items() if status == "wrong" and t in contributions]
    if len(wrong) < 2 or any(status in ("ok", "missing") for status in terms.values()):
        return None
    use = _unclipped(rendered, judged)
    ratios = [_steady_ratio(contributions[t][0][use], contributions[t][1][use]) for t in wrong]
    if None in ratios or max(ratios) > 1.02 * min(ratios) or abs(np.median(ratios) - 1) < 0.02:
        return None
    if all(fit_term_factor(*contributions[t], rendered, judged) is None for t in wrong):
        return None
    return float(np.median(ratios))


def _unclipped(rendered: np.ndarray, judged: np.ndarray) -> np.ndarray:
    """The judged pixels whose render is not clipped at 1 in any channel (a ratio there says nothing)."""
    return judged & ~np.any(np.asarray(rendered, dtype=np.float64) >= 0.999, axis=-1)


def _steady_ratio(sub: np.ndarray, ref: np.ndarray) -> float | None:
    """The median of ``sub / ref`` where ``ref`` > 1e-3, if there are 50 such values at least and their middle 90 %
    lies within :data:`FACTOR_SPREAD` of it (one factor everywhere); else None."""
    keep = ref > 1e-3
    if keep.sum() < 50:
        return None
    low, median, high = np.percentile(sub[keep] / ref[keep], [5, 50, 95])
    return None if median <= 0 or high - low > 2 * FACTOR_SPREAD * median else float(median)


_LIGHT_COLOURS = {"ambient": ("La", "Ka"), "diffuse": ("Ld", "Kd"), "specular": ("Ls", "Ks")}


def fit_light_channel(submission_term: np.ndarray, reference_term: np.ndarray, rendered: np.ndarray, judged,
                      light_colour) -> list[int]:  # fmt: skip
    """The channels ``k`` of a coloured light whose value the submission's term takes in every channel, if it does
    (two where they hold the same value: Ld = (0.9, 0.9, 0.85) cannot tell Ld.r from Ld.g).

    A term is linear in its light's colour ``L`` channel by channel, so one written with ``L.r`` (a float where
    the lab multiplies by the vec3) is ``L[k] / L[c]`` times the model's in channel ``c``, whatever the texture
    (a teacher's ``Ls.r * Ks`` passed every case while the lights were grey). As :func:`fit_term_factor`: per
    channel, the middle 90 % of ``sub / ref`` within :data:`FACTOR_SPREAD` of its median, on 50 values at least,
    the render not clipped; each median within 2 % of ``L[k] / L[c]``.
    """
    colour = np.asarray(light_colour, dtype=np.float64)
    if colour.min() <= 0 or np.ptp(colour) < 0.05 * colour.max():  # grey: any channel is the colour
        return []
    medians = _channel_ratios(submission_term, reference_term, rendered, judged)
    if medians is None:
        return []
    return [k for k in range(3) if all(abs(m / (colour[k] / colour[c]) - 1) < 0.02 for c, m in enumerate(medians))]


def _channel_ratios(submission_term: np.ndarray, reference_term: np.ndarray, rendered: np.ndarray, judged
                    ) -> list[float] | None:  # fmt: skip
    """Per channel, the :func:`_steady_ratio` of the submission's term to the model's on the unclipped judged
    pixels; None where a channel has none."""
    use = _unclipped(rendered, judged)
    medians = [_steady_ratio(submission_term[use][:, c], reference_term[use][:, c]) for c in range(3)]
    return None if None in medians else medians


def fit_written(submission_term: np.ndarray, reference_term: np.ndarray, rendered: np.ndarray, judged,
                candidates: list[tuple[str, np.ndarray]]) -> list[str]:  # fmt: skip
    """The forms among ``candidates`` (a form, and its ratio to the model's term in each channel) the submission's
    term is written in: each channel's median ratio to the model's (as :func:`fit_light_channel`: the middle 90 %
    within :data:`FACTOR_SPREAD` of it, the render not clipped) within 2 % of the form's. Only a ratio that differs
    between the channels tells a form (one that does not is any factor: :func:`_factor_said` names it). The medians
    are taken once for all the forms a term is tried in (:func:`other_lights`, :func:`swizzles`,
    :func:`extra_lights`)."""
    candidates = [(form, ratio) for form, ratio in candidates if np.ptp(ratio) > 0.05 * ratio.max()]
    medians = _channel_ratios(submission_term, reference_term, rendered, judged) if candidates else None
    if medians is None:
        return []
    return [form for form, ratio in candidates if all(abs(m / ratio[c] - 1) < 0.02 for c, m in enumerate(medians))]


def other_lights(light, term: str) -> list[tuple[str, np.ndarray]]:
    """The other light colours (``La``, ``Ld``, ``Ls``) a ``term`` may be written with, for :func:`fit_written`: a
    term is linear in its light's colour, so one written with another light (a teacher reviewer's ambient ``Ka *
    Ld``, a specular ``Ld * Ks``) is ``L'[c] / L[c]`` times the model's in channel ``c``. A light of (1, 1, 1) is the
    light left out as well (a diff reviewer's), not told. Tried before the channel fit, which it would otherwise
    meet by chance (``Ka * Ld`` had been told "La.g", case 01's Ld being its La's green)."""
    own = np.asarray(getattr(light, _LIGHT_COLOURS[term][0]), dtype=np.float64)
    if own.min() <= 0:
        return []
    colours = {name: np.asarray(getattr(light, name), dtype=np.float64) for name in ("La", "Ld", "Ls")}
    return [(name, colour / own) for name, colour in colours.items()
            if name != _LIGHT_COLOURS[term][0] and not np.allclose(colour, 1)]  # fmt: skip


_SWIZZLES = [p for p in itertools.permutations(range(3)) if p != (0, 1, 2)]


def swizzles(light, material, term: str) -> list[tuple[str, np.ndarray]]:
    """The products with one factor's channels reordered (``Ls.bgr * Ks``, ``Ls * Ks.gbr``), for :func:`fit_written`:
    a term is linear in each factor's channels, so one written with ``L.bgr`` is ``L[2 - c] / L[c]`` times the
    model's in channel ``c``. A teacher reviewer's ``Ls.bgr * Ks`` was told ``Ld * Ks`` on the one case whose Ld is
    its Ls reversed, and only that the specular term is wrong on the two others with a coloured Ls."""
    light_name, coefficient_name = _LIGHT_COLOURS[term]
    factors = {light_name: np.asarray(getattr(light, light_name), dtype=np.float64),
               coefficient_name: np.asarray(getattr(material, coefficient_name), dtype=np.float64)}  # fmt: skip
    if min(f.min() for f in factors.values()) <= 0:
        return []
    found = []
    for name, factor in factors.items():
        for order in _SWIZZLES:
            swizzled = f"{name}.{''.join('rgb'[k] for k in order)}"
            form = f"{swizzled} * {coefficient_name}" if name == light_name else f"{light_name} * {swizzled}"
            found.append((form, factor[list(order)] / factor))
    return found


def extra_lights(light, term: str) -> list[tuple[str, np.ndarray]]:
    """The products with another light's colour multiplied in as well (``Ld * Ls * Ks``), for :func:`fit_written`:
    the term is then that colour times the model's, channel by channel. A teacher reviewer's ``Ld * Ls * Ks`` was
    asked whether Ld stood for Ls, which its grey cases rule out. (Another coefficient multiplied in is
    :func:`_other_coefficient_note`'s.)"""
    colours = {name: np.asarray(getattr(light, name), dtype=np.float64) for name in ("La", "Ld", "Ls")}
    return [(f"{name} * {' * '.join(_LIGHT_COLOURS[term])}", colour) for name, colour in colours.items()
            if name not in _LIGHT_COLOURS[term] and colour.min() > 0]  # fmt: skip


def _other_light_said(term: str, written: list[str]) -> str:
    """``written``: the products the term may be written with (``Ld * Ks``, ``Ls.bgr * Ks``, ``Ld * Ls * Ks``)."""
    light, coefficient = _LIGHT_COLOURS[term]
    which = " or ".join(written)
    if all("." in form for form in written):
        return f"The {term} light is {which}: it is {light} * {coefficient}, each channel its own."
    if all(form.count("*") == 2 for form in written):
        return f"The {term} light is {which}: it is {light} * {coefficient}."
    return f"The {term} light is {which}: it is {light} * {coefficient}, the {term} light's own colour."


def _light_channel_said(term: str, channels: list[int], colour=None) -> str:
    light, coefficient = _LIGHT_COLOURS[term]
    which = " or ".join(f"{light}.{'rgb'[k]}" for k in channels)
    # a channel of 1 is the light left out as well (a diff reviewer's ambient = Ka on case 01 was told La.b)
    left_out = (colour is not None and any(abs(float(colour[k]) - 1) < 1e-6 for k in channels))
    also = f", or {light} left out ({which} is 1)" if left_out else ""
    return (f"The {term} light is the same in every channel, {which}{also}: {light} is a colour, multiply by the "
            f"whole vec3 ({light} * {coefficient}).")


def _factor_said(term: str, factor: float, specular_power: float, light=None, material=None) -> str:
    known = {1 / np.pi: "1/pi: physically based shading divides diffuse light by pi",
             (specular_power + 2) / (2 * np.pi): "(s + 2) / (2 pi): the normalisation of physically based Phong",
             np.pi: "pi"}  # fmt: skip
    name = next((said for value, said in known.items() if abs(factor / value - 1) < FACTOR_SPREAD), None)
    if name:
        return (f"The {term} light is {factor:.3g} times the model's everywhere ({name}; the lab's model has no "
                "such factor): drop it.")  # fmt: skip
    own = _LIGHT_COLOURS[term][0]
    others = [] if light is None else [  # grey lights: another light's colour in its place is one factor too
        other for other in ("La", "Ld", "Ls") if other != own and np.allclose(
            np.asarray(getattr(light, other), dtype=np.float64), factor * np.asarray(getattr(light, own)), rtol=0.02)]
    # ... or multiplied in as well (a teacher reviewer's Ld * Ls * Ks had been asked whether Ld stood for Ls)
    also = [] if light is None else [name for name in ("La", "Ld", "Ls") if name != own
                                     and np.allclose(np.asarray(getattr(light, name), dtype=np.float64), factor, rtol=0.02)]  # fmt: skip
    if others or also:
        which = [f"{o} / {own}" for o in others] + also
        asked = [f"with {' or '.join(others)} instead of {own}"] if others else []
        asked += [f"with {' or '.join(also)} multiplied in as well ({also[0]} * {' * '.join(_LIGHT_COLOURS[term])})"] if also else []
        return (f"The {term} light is {factor:.3g} times the model's everywhere, which is {' or '.join(which)}: is it "
                f"written {', or '.join(asked)}? Else look for what scales it.")  # fmt: skip
    # a grey light colour or coefficient left out of the product: a teacher reviewer's Ks * si (Ls = 0.9) was told
    # "1.11 times the model's: ... a vector that is not of unit length"
    left_out = [name for name, source in zip(_LIGHT_COLOURS[term], (light, material)) if source is not None
                and np.allclose(factor * np.asarray(getattr(source, name), dtype=np.float64), 1.0, rtol=0.02)]
    if left_out:
        return (f"The {term} light is {factor:.3g} times the model's everywhere, which is 1 / {left_out[0]}: is "
                f"{left_out[0]} left out of the {term} term ({' * '.join(_LIGHT_COLOURS[term])} * ...)? Else look for "
                "what scales it.")  # fmt: skip
    return (f"The {term} light is {factor:.3g} times the model's everywhere: look for what scales it (a factor the "
            "lab's model does not have, a vector that is not of unit length).")  # fmt: skip


# The terms the diagnoses that are no Variant blame: none for what changes the whole output or places the object
# elsewhere, or for fragments not drawn; a diagnosis that says its own ("terms") overrides: the ambient term for
# unlit fragments not drawn, which have no other light (a teacher reviewer's discarded dark texels, lit ones, had
# cost the ambient item).
_PSEUDO_MISTAKE_TERMS = {"output-curve": (), "output-capped": (), "outline": (), "negative-output": (), "discarded": ()}


def blamed_terms(diagnosis: dict) -> set[str] | None:
    """The lighting terms a failure is attributed to, or ``None`` when it spoils every one.

    A mistake outside the lighting (a flipped image, a wrong texture lookup, an output curve) blames none: the
    terms may be right, and a student whose mistake is named loses no more than one whose mistake is not.
    """
    by_id = {m.id: m for m in MISTAKES}
    named = [by_id[m["id"]].terms for m in diagnosis.get("mistakes", []) if m["id"] in by_id]
    named += [tuple(m.get("terms", _PSEUDO_MISTAKE_TERMS[m["id"]])) for m in diagnosis.get("mistakes", [])
              if m["id"] in _PSEUDO_MISTAKE_TERMS]  # fmt: skip
    terms = diagnosis.get("terms", {})
    checked = bool(terms) and not any(str(status).startswith("unknown") for status in terms.values())
    off = {t for t, status in terms.items() if status in ("missing", "wrong")} if checked else None
    if named:
        # Named together means the same image: the term-specific explanation is the one to act on.
        specific = [terms for terms in named if terms is not None]
        if not specific:
            return None
        blamed = set().union(*specific)
        # of them, the ones this case's own term checks find off, where they find any (a teacher reviewer's view
        # vector from the model-space position was named model-space-position on two flat cases whose diffuse term
        # checked right, and lost the diffuse item for them)
        return blamed & off if off and blamed & off else blamed
    if checked:
        # possibly none: every term matches on its own, so the difference is not one of theirs
        return off
    return None


DISPLAY_STEP = 1 / 255  # one step of an 8-bit display


def sentence(mistakes: list[dict], terms: dict, nothing_drawn: bool = False, max_error: float | None = None,
             specular_power: dict | None = None) -> str:
    """One sentence of feedback for a student.

    ``nothing_drawn``: every pixel of the object shows the background; ``max_error``: the
    largest difference on judged pixels, which when no mistake or term explains the image
    says whether anyone could see it; ``specular_power``: the exponent a highlight was
    fitted (:func:`fit_specular_power`).
    """
    if nothing_drawn:
        # the shipped backgrounds are black, so a lighting that comes out 0 everywhere looks the same (a reviewer's
        # ambient-only case with the ambient term left out)
        return ("Nothing of the object was drawn, or all of it came out in the background colour (every pixel shows "
                "the background): check that the fragment shader writes its colour output and does not discard, "
                "that the vertex shader sets gl_Position, and that the lighting is not 0 everywhere.")
    if mistakes:
        if len(mistakes) == 1:
            m = mistakes[0]
            return f"It looks like {m['description']} ({m['id']}): {m['fix']}."
        ids = " or ".join(f"{m['description']} ({m['id']})" for m in mistakes)
        fixes = list(dict.fromkeys(m["fix"] for m in mistakes))  # each alternative's own, once
        return f"It looks like {ids}: {'; or '.join(fixes)}."
    bad = [t for t, status in terms.items() if status in ("missing", "wrong")]
    if bad:
        said = _terms_said(terms)
        if specular_power:  # the fitted exponent of the highlight
            relation = exponent_relation([specular_power])
            fitted = exponent_said(specular_power["fitted"]) + (f", which is {relation}" if relation else "")
            said += (f" The highlight looks like pow(..., {fitted}) where specular_power is "
                     f"{specular_power['case']:g}: use the exponent as it is given.")  # fmt: skip
        return said
    if nan_output(terms):
        # a teacher reviewer's NaN stripes had this beside "NaN or infinite output at 733 pixels": "differs" said
        return ("No known mistake makes NaN or infinity at these pixels: look for a division by 0, normalize() of "
                "a zero vector, pow() of a negative base, or sqrt() or log() of a negative value.")
    if max_error is not None and max_error < DISPLAY_STEP / 2:
        return (f"The image differs from the expected one by at most {max_error:.1e}, less than half a step of an "
                "8-bit display, and no known mistake or term explains it. A formula that is equal in exact "
                "arithmetic but loses precision in float32 does this (a difference of nearby values; a "
                "trigonometric function, which GLSL lets be off by 2^-11), and so does a small change of the "
                "model that this case barely shows (a vector interpolated where the lab computes it per "
                "fragment): compare the shaders with the lab's, and look at the other failing cases.")  # fmt: skip
    return "The image differs from the expected one, but no single known mistake or term explains it."


# What students write instead of specular_power, as a function of it (a hard-coded exponent is told apart where
# cases of different exponents fit the same one).
_EXPONENT_SLIPS = {"specular_power + 1": lambda s: s + 1, "specular_power - 1": lambda s: s - 1,
                   "2 x specular_power": lambda s: 2 * s, "specular_power / 2": lambda s: s / 2,
                   "1 / specular_power": lambda s: 1 / s}  # fmt: skip


def exponent_said(power: float) -> str:
    """An exponent as a student wrote it: whole where it is (1502, not 1.5e+03), else to 4 digits."""
    return f"{round(power)}" if abs(power - round(power)) <= 1e-3 * max(1.0, abs(power)) else f"{power:.4g}"


def exponent_relation(fits: list[dict]) -> str | None:
    """How the fitted exponents (``{"case": s, "fitted": s'}`` of each case) follow from ``specular_power``, to 1 %:
    ``"specular_power + 1"``, ``"1 / specular_power"``, ..., ``"32 whatever specular_power is"``; else None, and
    None where two slips fit alike (at s = 2 a halved exponent is s - 1 too: a diff reviewer's)."""
    def near(fitted, value, said):  # to 1 %, and a slip of one to a quarter (at 1501, 1502 is not 1500)
        relative = 0.01 * abs(value)
        return abs(fitted - value) <= (min(0.25, relative) if said.endswith(("+ 1", "- 1")) else relative)

    fitting = [said for said, slip in _EXPONENT_SLIPS.items() if all(near(f["fitted"], slip(f["case"]), said)
                                                                      for f in fits)]  # fmt: skip
    if fitting:
        return fitting[0] if len(fitting) == 1 else None
    first = fits[0]["fitted"]
    if len({f["case"] for f in fits}) > 1 and all(abs(f["fitted"] - first) <= 0.01 * first for f in fits):
        return f"{exponent_said(first)} whatever specular_power is"
    return None


def listed(names: list[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``."""
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _terms_said(terms: dict) -> str:
    """The terms' statuses in one sentence: 'The diffuse term is missing and the specular term is wrong; the
    ambient term matches.'"""
    def group(status):
        names = [t for t, s in terms.items() if s == status]
        return f"{listed(names)} term{'s are' if len(names) > 1 else ' is'} {status}" if names else ""

    said = "The " + " and the ".join(g for g in (group("missing"), group("wrong")) if g)
    ok = [t for t, s in terms.items() if s == "ok"]
    return said + (f"; the {listed(ok)} term{'s match' if len(ok) > 1 else ' matches'}." if ok else ".")


def _terms_contradict(case, mistake_id: str, expected: Expectation, observed: dict, references: dict) -> bool:
    """Whether the submission's term check contradicts a named mistake: the mistake's model, put through the same
    check, finds a term ok that the submission's is not, or the other way round (the white image of pow(s, x)
    is the image of "no lighting", but its ambient and diffuse terms check ok; "no lighting" has neither)."""
    mistake = next((m for m in MISTAKES if m.id == mistake_id), None)
    if mistake is None:  # the output curve: handled by diagnose
        return False
    raster = expected.raster or mesh_raster(case.scene)
    model = render_variant(case.scene, mistake, raster)
    predicted = diagnose_terms(case, model, expected, lambda modified: render_variant(modified.scene, mistake, raster),
                               references=references)  # fmt: skip  (filled by the submission's own check)
    for term, seen in observed.items():
        said = predicted.get(term, "unknown")
        comparable = not ({seen, said} & {"not in case"} or seen.startswith("unknown") or said.startswith("unknown"))
        if comparable and (seen == "ok") != (said == "ok"):
            return True
    return False


def _drawn_in_background_colour(case, expected: Expectation, rerender) -> bool:
    """Whether an object that shows the background everywhere is drawn after all, in the background's colour:
    re-rendered on another background, its pixels keep their colour (a missing ambient term on an ambient-only
    case draws the object black on black; the suite's own mutant was told to check discard and gl_Position)."""
    other = np.array([1.0, 0.0, 1.0]) if np.asarray(case.scene.background).max() < 0.5 else np.zeros(3)
    try:
        image = _clip(np.asarray(rerender(replace(case, scene=replace(case.scene, background=other))), float))
    except Exception:  # noqa: BLE001  the re-render broke: no conclusion
        return False
    shown, around = image[expected.coverage & (expected.mask == 0)], image[~expected.coverage & (expected.mask == 0)]
    honoured = bool(around.size) and np.allclose(around, other, rtol=0, atol=1e-6)  # else the re-render tells nothing
    return honoured and bool(shown.size) and not np.allclose(shown, other, rtol=0, atol=1e-6)


def _lighting_right_untextured(case, rerender, failing: np.ndarray) -> bool:
    """Whether the submission passes the case with its texture made white: then its lighting is right and the
    texture is what differs, whatever the term check of the textured render says (a teacher's flat uv spoilt one
    textured case and charged all three terms). Not where most of the textured render's ``failing`` pixels (H, W)
    are lit to 1 or more with the white texture: the framebuffer clips the lighting there, and the pass says nothing
    of it (a teacher reviewer's highlight capped, clamp(dot(e, r), 0.0, 0.99), was told the texture differs)."""
    from conformance.grading.variants import grading_expectation
    from conformance.judge import judge
    from reference_impl.scene import Texture

    white = replace(case, scene=replace(case.scene, texture=Texture(None)))
    exact = mesh_expectation(white.scene)
    if failing.any() and np.any(exact.image >= 1.0, axis=-1)[failing].mean() > 0.5:
        return False
    try:
        image = rerender(white)
    except Exception:  # noqa: BLE001  the re-render broke: no conclusion
        return False
    return judge(image, grading_expectation(white.scene, exact), case.masked_share_cap, case.extra_tolerance).status == "passed"


def diagnose(case, rendered, expected: Expectation, rerender=None) -> dict:
    judged = expected.coverage & (expected.mask == 0)
    shown = _clip(np.asarray(rendered, dtype=np.float64))
    background = np.clip(np.asarray(case.scene.background, dtype=np.float64), 0.0, 1.0)
    # the background as a float32 framebuffer holds it (0.2 reads back as 0.2000000030)
    nothing_drawn = bool(judged.any()) and bool(np.allclose(shown[expected.coverage], background, rtol=0, atol=1e-6))
    if nothing_drawn and rerender is not None and _drawn_in_background_colour(case, expected, rerender):
        nothing_drawn = False  # drawn, and lit to the background's colour: the lighting is what to look at
    max_error = float(np.abs(shown - np.clip(expected.image, 0.0, 1.0))[judged].max(initial=0.0))
    # A mistake never explains an empty image better than "nothing was drawn" does, nor a negative one (drawn black).
    could_tell = []
    negative = diagnose_negative_output(rendered, expected)
    nothing_drawn = nothing_drawn and negative is None
    mistakes = ([negative] if negative else [] if nothing_drawn
                else diagnose_mistakes(case, rendered, expected, could_tell, graded=True))  # fmt: skip
    curve = None if mistakes or nothing_drawn else diagnose_output_curve(rendered, expected)
    curve = curve or (None if mistakes or nothing_drawn else diagnose_output_cap(rendered, expected))
    mistakes = [curve] if curve else mistakes
    outline = None if mistakes or nothing_drawn else diagnose_outline(rendered, expected, background)
    mistakes = [outline] if outline else mistakes
    contributions, references = {}, {}
    terms = diagnose_terms(case, rendered, expected, rerender, contributions, references) if rerender is not None else {}
    notes = []
    culprit = _absurd_term(rendered, expected, contributions)
    if culprit:  # the absurd values are that term's: what its clipped image looks like says nothing more (a teacher
        # reviewer's highlight times 1e38 was told no-lighting, and charged the ambient and diffuse terms too)
        mistakes, terms = [], {**terms, culprit: "wrong"}
        # the others judged where the colour is one a lighting of the case can give: beyond it, float32 lost them
        # under the culprit's values (7e37 + 0.1 is 7e37; 100 + 0.1 is off by 8e-6)
        bright = np.any(np.abs(np.asarray(rendered, dtype=np.float64)[..., :3])
                        > 2 * max(float(np.max(expected.image, initial=0.0)), 1.0), axis=-1)  # fmt: skip
        sane = replace(expected, mask=np.where(bright, np.uint8(1), expected.mask))
        terms.update({t: _term_status(*contributions[t], sane) for t in contributions if t != culprit})
        notes.append(f"With {TERMS[culprit]} = 0 the absurd values are gone: they are the {culprit} term's.")
    # before the mistakes are filtered: a diffuse Ld * Ks is kd-ks-swapped, whose specular term would contradict it
    _charge_the_term_written_with_another_coefficient(case, [("diffuse", "specular")], terms, contributions, references,
                                                      expected, notes)  # fmt: skip
    # A term that is there but off is not missing, whatever image the "missing" mistake comes closest to.
    mistakes = [m for m in mistakes if not (m["id"].startswith("missing-") and terms.get(m["id"][8:]) == "wrong")]
    if any(not str(status).startswith("unknown") for status in terms.values()):
        # a mistake whose own terms would check otherwise does not explain the submission
        mistakes = [m for m in mistakes if not _terms_contradict(case, m["id"], expected, terms, references)]
    if curve and curve["id"] == "output-curve" and "ok" in terms.values():  # a curve changes every term: one that
        # matches rules it out (a cap spares the colours below it)
        mistakes = []
    if not mistakes and not nothing_drawn and references:
        discarded = diagnose_discarded(rendered, expected, background, references)
        mistakes = [discarded] if discarded else mistakes
    others = [(t, o) for t in TERMS for o in TERMS if t != o and (t, o) != ("diffuse", "specular")]
    _charge_the_term_written_with_another_coefficient(case, others, terms, contributions, references, expected, notes)
    texture_only = False
    if (not mistakes and not nothing_drawn and rerender is not None and not case.scene.texture.is_white
            and any(status in ("missing", "wrong") for status in terms.values())
            and _lighting_right_untextured(case, rerender, _failing_pixels(rendered, expected))):  # fmt: skip
        terms = {t: "ok" if status in ("missing", "wrong") else status for t, status in terms.items()}
        notes = [("With a white texture the case passes: the lighting is right and the texture is what differs "
                  "(sample it per fragment with the uv the vertex attribute gives, and multiply the lighting by it "
                  "once).")]  # fmt: skip
        texture_only = True  # the note is the sentence
    found = {"mistakes": mistakes, "terms": terms, **({"nothing_drawn": True} if nothing_drawn else {}),
             **({"notes": notes} if notes else {})}
    # the mistakes this case could tell and did not name: the rubric weighs a mistake over every case
    found["ruled_out"] = sorted(set(could_tell) - {m["id"] for m in mistakes})
    if not mistakes and terms.get("specular") == "wrong" and "specular" in contributions:
        power = fit_specular_power(case.scene, *contributions["specular"], judged, expected)
        if power is not None:
            found["specular_power"] = {"case": float(case.scene.material.specular_power), "fitted": power}
    fitting = not mistakes and not texture_only
    # untextured cases only (the factor fits): a texture varies a term that is the same everywhere without it (a plane
    # under a directional light), and any wrong value of it would fit
    whole = _whole_lighting_factor(terms, contributions, rendered, judged) if (
        fitting and case.scene.texture.is_white) else None  # fmt: skip
    if whole is not None:  # a teacher reviewer's (ambient + diffuse + specular) / 3.0 was told term by term
        found["lighting_factor"] = whole
        notes.append(f"The whole lighting is {whole:.3g} times the model's, every term alike: look for what scales "
                     "the sum (a factor or a division on ambient + diffuse + specular, or on the output).")
        found["notes"] = notes
    fitting = fitting and whole is None
    written_with = {}
    for term, status in terms.items() if fitting else ():
        if status == "wrong" and term in contributions:
            light, coefficient = case.scene.light, _LIGHT_COLOURS[term][1]
            forms = ([(f"{name} * {coefficient}", ratio) for name, ratio in other_lights(light, term)]
                     + swizzles(light, case.scene.material, term) + extra_lights(light, term))  # fmt: skip
            if written := fit_written(*contributions[term], rendered, judged, forms):
                written_with[term] = written
    if written_with:
        found["other_light"] = written_with
        notes += [_other_light_said(t, written) for t, written in written_with.items()]
        found["notes"] = notes
    channels = {}
    for term, status in terms.items() if fitting else ():
        if status == "wrong" and term in contributions and term not in written_with:
            light = getattr(case.scene.light, _LIGHT_COLOURS[term][0])
            if found_channels := fit_light_channel(*contributions[term], rendered, judged, light):
                channels[term] = found_channels
    if channels:
        found["light_channel"] = {term: "".join("rgb"[k] for k in ks) for term, ks in channels.items()}
        notes += [_light_channel_said(t, k, getattr(case.scene.light, _LIGHT_COLOURS[t][0])) for t, k in channels.items()]
        found["notes"] = notes
    factors = {}
    for term, status in terms.items() if fitting and case.scene.texture.is_white else ():
        if status == "wrong" and term in contributions and term not in channels and term not in written_with and not (
                term == "specular" and "specular_power" in found):  # fmt: skip
            factor = fit_term_factor(*contributions[term], rendered, judged)
            if factor is not None:
                factors[term] = factor
    if factors:
        found["term_factors"] = factors
        notes += [_factor_said(t, f, float(case.scene.material.specular_power), case.scene.light, case.scene.material)
                  for t, f in factors.items()]  # fmt: skip
        found["notes"] = notes
    # only where every term checks right (then no fit above applied): a term the same everywhere that is off (Ka
    # without La) is a constant too, and its own sentence says more
    untold = fitting and case.scene.texture.is_white and not any(s in ("missing", "wrong") for s in terms.values())
    offset = fit_constant_offset(rendered, expected, judged) if untold else None
    if offset is not None:
        found["constant_offset"] = [float(c) for c in offset]
        said_offset = ", ".join(f"{c:+.3g}" for c in offset)
        notes.append(f"The colour is the model's plus a constant, ({said_offset}), everywhere on the object: look "
                     "for a number added to a term or to the output (the ambient light is La * Ka alone).")  # fmt: skip
        found["notes"] = notes
    said = [] if texture_only or offset is not None else [
        sentence(mistakes, terms, nothing_drawn, max_error, found.get("specular_power"))]
    lead = []
    image = np.asarray(rendered)[..., :3]
    huge = absurd_output(image, float(np.max(expected.image, initial=0.0))) if np.all(np.isfinite(image)) else None
    if huge is not None:  # what to look at first (a teacher's x / (s - s) was told only that the ambient term is off)
        found["absurd_output"] = float(np.abs(image).max())
        lead = [(f"The output reaches {found['absurd_output']:.3g} at {int(huge.sum())} pixels, a million times "
                 "more than any lighting of this case: a division by (almost) zero (on a GPU often infinity), or a "
                 "vector left unnormalised under pow?")]  # fmt: skip
    found["sentence"] = " ".join([*lead, *said, *notes])
    return found
