"""Which known mistakes each case catches: a case author's check, with no shader and no GPU.

``conformance catches`` renders each case under every known mistake a student's shaders can make
(:data:`conformance.grading.variants.MISTAKES`, the reference's own model of each) and judges the image against
the expectation grading uses (the admissible ways allowed): a mistake is caught where its image fails the case,
by a pixel beyond tolerance or a NaN. A case reviewer's exponent of 1e5 let Blinn-Phong pass, its highlight smaller
than a pixel, and nothing said that the case could not tell it. It is the model's answer, which llvmpipe's
mutation test (``tests/backends/test_gl.py``, ``shaders/mistakes/README.md``) confirms for the shipped cases.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from conformance.grading.diagnosis import mistakes_shown
from conformance.grading.grade import _expectation
from conformance.grading.variants import MISTAKES
from conformance.judge import judge
from reference_impl.raster import TooManyFragments


def what_cases_catch(cases, progress: bool = True) -> dict:
    """``{"cases": {name: {"caught": [...], "missed": [...]} or {"skipped": reason}}, "caught_by_none": [...]}``
    over the graded mistakes, in :data:`MISTAKES` order."""
    graded = [m for m in MISTAKES if m.graded]
    found, caught_anywhere = {}, set()
    for case in tqdm(cases, desc="cases", unit="case", disable=not progress, leave=False):
        try:
            expected = _expectation(case, "mesh")
        except TooManyFragments as exc:  # grading skips it too
            found[case.name] = {"skipped": str(exc)}
            continue
        itself = judge(expected.image, expected, case.masked_share_cap, case.extra_tolerance)
        if itself.status == "skipped":  # grading skips it too: it catches nothing
            found[case.name] = {"skipped": itself.reason}
            continue
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # a mistake's NaN is its image
            caught = set(mistakes_shown(case, graded, expected))
        caught_anywhere |= caught
        found[case.name] = {"caught": [m.id for m in graded if m.id in caught],
                            "missed": [m.id for m in graded if m.id not in caught]}  # fmt: skip
    return {"mistakes": len(graded), "cases": found,
            "caught_by_none": [m.id for m in graded if m.id not in caught_anywhere]}  # fmt: skip


def said(found: dict) -> str:
    """The table a case author reads: per case, how many mistakes it catches and which of them no other case
    given catches (what the case adds), and for up to three cases which it misses (else in the JSON); then the
    mistakes no case catches."""
    total, lines = found["mistakes"], []
    width = max((len(name) for name in found["cases"]), default=0)
    catching = {}  # mistake id -> the cases that catch it
    for name, each in found["cases"].items():
        for mistake in each.get("caught", ()):
            catching.setdefault(mistake, []).append(name)
    for name, each in found["cases"].items():
        if "skipped" in each:
            lines.append(f"{name:<{width}}  skipped: {each['skipped'].splitlines()[0]}")
            continue
        alone = [m for m in each["caught"] if catching[m] == [name]]
        lines.append(f"{name:<{width}}  catches {len(each['caught']):>3} of {total}"
                     + (f"; no other case here: {', '.join(alone)}" if alone and len(found["cases"]) > 1 else ""))  # fmt: skip
        if len(found["cases"]) <= 3:  # a few cases: which they miss, too
            lines.append(f"{'':<{width}}  misses: {', '.join(each['missed']) or 'none'}")
    none = found["caught_by_none"]
    lines.append(f"caught by no case here ({len(none)} of {total}): {', '.join(none) or 'none'}")
    return "\n".join(lines)


def write(found: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(found, indent=1) + "\n", encoding="utf-8")
