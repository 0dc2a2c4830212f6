"""Results for report tests: a real reference run plus fabricated backend results.

The ``gl`` records are fabricated from the reference run: a display image perturbed the
way a known mistake would (sRGB output, a stray highlight, a local blob) and re-judged
with :func:`conformance.judge.judge`, so their metrics, mismatches and files are exactly
what the harness would write. An ``error`` record carries a compile log, and a shader
file name, that try to inject markup and script into the page.
"""

from __future__ import annotations

import copy
import shlex
from pathlib import Path

import numpy as np

from conformance.backends.base import create_backend
from conformance.cases import load_case, load_cases
from conformance.cli import DEFAULT_CASES
from conformance.harness import run_cases
from conformance.judge import judge
from conformance.results import display_png, write_results
from reference_impl.expectation import expectation as compute_expectation

CASES = ("05_sphere_phong", "09_light_behind_grazing_even", "13_texture_modulation", "14_mesh_torus")

SCRIPT = "<script>alert('pwned-script');window.__pwned=1</script>"
ONERROR = "<img src=x onerror=\"alert('pwned-onerror');window.__pwned=2\">"
EVIL_SHADER = f"shaders/{ONERROR}/phong.frag"
EVIL_LOG = (
    f"{EVIL_SHADER}:12: error: syntax error, unexpected IDENTIFIER near {SCRIPT}\n"
    f"{EVIL_SHADER}:13: error: '{ONERROR}' undeclared\n"
    "Fix: declare it before use\x1b[0m"  # a terminal escape from a compiler: XML cannot hold it
)
INJECTED = (SCRIPT, ONERROR, EVIL_SHADER)


def reference_run(out_dir: Path, cases=CASES) -> dict:
    found = load_cases(DEFAULT_CASES, list(cases))
    command = ["conformance", "run", "--backend", "reference", "--out", str(out_dir)] + [
        a for c in cases for a in ("--case", c)
    ]
    return run_cases(found, [create_backend("reference")], Path(out_dir), quiet=True, command=command)


def _srgb(img):
    return np.where(img <= 0.0031308, 12.92 * img, 1.055 * np.power(np.clip(img, 0, None), 1 / 2.4) - 0.055)


def _highlight(img):
    H, W, _ = img.shape
    yy, xx = np.mgrid[0:H, 0:W]
    blob = 0.7 * np.exp(-(((yy - 0.62 * H) / (0.08 * H)) ** 2 + ((xx - 0.45 * W) / (0.2 * W)) ** 2))
    return img + blob[..., None]


def _square(img):
    out = img.copy()
    H, W, _ = img.shape
    out[H // 3 : H // 3 + 24, W // 2 : W // 2 + 24] += 0.06
    return out


PERTURBATIONS = {
    "05_sphere_phong": ("sRGB encoding applied to the output", _srgb),
    "09_light_behind_grazing_even": ("a highlight where no light reaches (no ndl > 0 guard)", _highlight),
    "13_texture_modulation": ("a 24 x 24 block 0.06 too bright", _square),
}


def perturbed_record(out_dir: Path, rec: dict, backend: str, how) -> dict:
    """A copy of ``rec`` (a reference/mesh record) rendered as ``how(expected)`` and re-judged."""
    case = load_case(rec["case_file"])
    exp = compute_expectation(case.scene, rec["expectation"])
    rendered = how(exp.image).astype(np.float32)
    verdict = judge(rendered, exp, case.masked_share_cap, case.extra_tolerance)
    new = copy.deepcopy(rec)
    new.update(backend=backend, informational=False, status=verdict.status, reason=verdict.reason,
               metrics=verdict.metrics or None, mismatches=verdict.mismatches, summary=verdict.summary(),
               info={"shader": f"shaders/fabricated/{case.scene.shading}.frag", "fabricated": "perturbed from the reference"})  # fmt: skip
    folder = Path("images") / rec["case"]
    stem = f"{backend}-{rec['expectation']}"
    display_png(rendered, out_dir / folder / f"{stem}-rendered.png")
    np.savez_compressed(out_dir / folder / f"{stem}.npz", rendered=rendered, expected=exp.image.astype(np.float32),
                        tolerance=exp.tolerance.astype(np.float32), mask=exp.mask)  # fmt: skip
    new["images"] = {"expected": rec["images"]["expected"], "rendered": str(folder / f"{stem}-rendered.png"),
                     "data": str(folder / f"{stem}.npz")}  # fmt: skip
    new["seconds"] = {"expectation": 0.01, "compile": 0.004, "render": 0.012, "readback": 0.001, "judge": 0.03}
    return new


def fabricated_run(out_dir: Path, cases=CASES) -> dict:
    """A reference run with failing, broken (injecting) and skipped ``gl`` records added."""
    out_dir = Path(out_dir)
    results = reference_run(out_dir, cases)
    by_case = {r["case"]: r for r in results["records"] if r["expectation"] == "mesh"}
    added = []
    for name, (what, how) in PERTURBATIONS.items():
        if name in by_case:
            rec = perturbed_record(out_dir, by_case[name], "gl", how)
            rec["info"]["mistake"] = what
            if name == "05_sphere_phong":  # what the grader's diagnosis adds to a failed record
                rec["diagnosis"] = {
                    "mistakes": [{"id": "srgb-output", "description": "the output is sRGB-encoded",
                                  "fix": "write linear colour", "evidence": {"error_correct_model": 0.12,
                                  "error_this_mistake": 1e-7, "failing_pixels": 30000, "explained_pixels": 29990}}],
                    "terms": {"ambient": "ok", "diffuse": "wrong", "specular": "not in case"},
                    "sentence": f"It looks like the output is sRGB-encoded (srgb-output) {SCRIPT}",
                }  # fmt: skip
            added.append(rec)
    if "14_mesh_torus" in by_case:
        base = by_case["14_mesh_torus"]
        broken = copy.deepcopy(base)
        broken.update(backend="gl", status="error", reason=EVIL_LOG, metrics=None, mismatches=[], summary="",
                      info={"shader": EVIL_SHADER, "warnings": [f"{EVIL_SHADER}:3: {SCRIPT}", ONERROR]},
                      seconds={"compile": 0.003},
                      images={"expected": base["images"]["expected"],
                              "rendered": "../../../../etc/passwd",
                              "data": "javascript:alert('pwned-href')"})  # fmt: skip
        added.append(broken)
    skipped = copy.deepcopy(next(iter(by_case.values())))
    skipped.update(backend="gl", expectation="analytic", status="skipped", metrics=None, images={}, seconds={},
                   info={}, mismatches=[], summary="",
                   reason="the gl backend draws triangles: it is judged against the mesh expectation")  # fmt: skip
    skipped.pop("mismatches", None)
    added.append(skipped)
    results["records"].extend(added)
    results["environment"]["gl"] = {
        "GL_RENDERER": "llvmpipe (fabricated for a test)", "GL_VERSION": "4.5 (Core Profile) Mesa",
        "shaders": f"shaders/{ONERROR}",
    }  # fmt: skip
    results["submission"] = {"path": f"submissions/{ONERROR}"}
    results["rubric"] = {
        "ambient": {"judged": 4, "passed": 4, "score": 1.0, "feedback": ""},
        "specular": {"judged": 4, "passed": 1, "score": 0.25, "feedback": f"3 of 4 specular cases fail {SCRIPT}"},
        "directional light": {"judged": 0, "passed": 0, "score": None, "feedback": "no case tests it"},
    }
    results["command"] = shlex.split("conformance run --backend reference --backend gl --shaders") + [
        f"shaders/{ONERROR}"
    ]
    write_results(results, out_dir)
    return results
