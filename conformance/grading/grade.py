"""Grade one submission: the `gl` backend against the admissible range, a diagnosis for
every failure, and a score per rubric item.

``python -m conformance.grading.grade SUBMISSION --out DIR`` grades one submission in
its own process; ``conformance grade`` runs many of those side by side
(:mod:`conformance.grading.batch`).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

from conformance.backends.base import BackendError
from conformance.backends.gl import GLBackend
from conformance.cases import Case, load_cases
from conformance.grading.diagnosis import blamed_terms, diagnose
from conformance.grading.variants import grading_expectation
from conformance.harness import Run
from conformance.results import write_results
from reference_impl.expectation import expectation as strict_expectation

RUBRIC = (  # item, case tag
    ("ambient", "ambient"), ("diffuse", "diffuse"), ("specular", "specular"),
    ("point light", "point"), ("directional light", "directional"),
    ("Phong", "phong"), ("Gouraud", "gouraud"), ("flat", "flat"),
)  # fmt: skip


def grading_run(backend: GLBackend, out_dir: Path, command=None) -> Run:
    """A :class:`Run` that judges against the admissible range and diagnoses failures."""

    def expectation(case: Case, kind: str):
        return grading_expectation(case.scene, strict_expectation(case.scene, kind))

    def on_failure(case, _backend, render, exp, verdict):
        def rerender(modified):
            return backend.render(modified, "mesh").image

        try:
            return {"diagnosis": diagnose(case, render.image, exp, rerender)}
        except BackendError as exc:
            return {"diagnosis": {"mistakes": [], "terms": {}, "sentence": f"diagnosis impossible: {exc}"}}

    return Run([backend], out_dir, command, expectation=expectation, on_failure=on_failure)


def rubric(records: list[dict]) -> dict:
    """Per rubric item: cases judged, passed, score, and one sentence per failed item."""
    out = {}
    for item, tag in RUBRIC:
        judged = [r for r in records if tag in r["tags"] and r["status"] in ("passed", "failed", "error")]
        if not judged:
            skipped = [r for r in records if tag in r["tags"]]
            out[item] = {"judged": 0, "passed": 0, "score": None,
                         "feedback": skipped[0]["reason"] if skipped else "no case tests it"}  # fmt: skip
            continue
        failed = [r for r in judged if _fails_item(r, tag)]
        passed = len(judged) - len(failed)
        entry = {"judged": len(judged), "passed": passed, "score": passed / len(judged), "feedback": ""}
        if failed:
            entry["feedback"] = _feedback(item, failed, len(judged))
        out[item] = entry
    if _only_the_light_vector_explains(records):
        out["point light"]["feedback"] += (" Every directional-light case passes, so look at the light vector "
                                           "normalize(light_pos - position) (a NaN there may come out as no light "
                                           "at all).")  # fmt: skip
    return out


def _only_the_light_vector_explains(records: list[dict]) -> bool:
    """Point-light cases fail, no known mistake explains them, no directional case fails, and some failing one has
    a passing directional twin (same shading mode, textured or not): only the light vector differs between them."""

    def kind(r):
        return r.get("shading"), "texture" in r["tags"]

    failing = [r for r in records if "point" in r["tags"] and _fails_item(r, "point")]
    passing = {kind(r) for r in records if "directional" in r["tags"] and r["status"] == "passed"}
    directional_fails = any("directional" in r["tags"] and _fails_item(r, "directional") for r in records)
    return (bool(failing) and not directional_fails and not any(r.get("diagnosis", {}).get("mistakes") for r in failing)
            and any(kind(r) in passing for r in failing))  # fmt: skip


def _fails_item(record: dict, tag: str) -> bool:
    """Whether a record counts against a rubric item: a failed case counts against the
    ambient, diffuse or specular item only when the diagnosis blames that term."""
    if record["status"] == "passed":
        return False
    if tag not in ("ambient", "diffuse", "specular"):
        return True
    blamed = blamed_terms(record.get("diagnosis", {}))
    return blamed is None or tag in blamed


def _feedback(item: str, failed: list[dict], judged: int) -> str:
    prefix = f"{len(failed)} of {judged} {item} cases fail"
    mistakes = Counter(m["id"] for r in failed for m in r.get("diagnosis", {}).get("mistakes", [])[:1])
    if mistakes:
        top = mistakes.most_common(1)[0][0]
        sentence = next(r["diagnosis"]["sentence"] for r in failed if (r.get("diagnosis", {}).get("mistakes") or [{}])[0].get("id") == top)
        return f"{prefix}. {sentence}"
    term = {"ambient": "ambient", "diffuse": "diffuse", "specular": "specular"}.get(item)
    if term:
        statuses = Counter(r.get("diagnosis", {}).get("terms", {}).get(term) for r in failed)
        for status in ("missing", "wrong"):
            if statuses.get(status):
                return f"{prefix}: the {term} term is {status}."
    errors = [r for r in failed if r["status"] == "error"]
    if len(errors) == len(failed):
        return f"{prefix}: {reason_headline(errors[0]['reason'])}"
    first = failed[0]
    return f"{prefix}; e.g. {first['case']}: {first.get('diagnosis', {}).get('sentence') or first['reason']}"


def reason_headline(reason: str) -> str:
    """The first line of a reason, with the line after it when the first only announces it ("compile error:")."""
    lines = [line for line in reason.splitlines() if line.strip()] or [reason]
    return f"{lines[0]} {lines[1]}" if lines[0].endswith(":") and len(lines) > 1 else lines[0]


def grade_submission(folder: Path, cases: list[Case], out_dir: Path, profile="elte", timeout=20.0, command=None) -> dict:
    """Grade one submission folder; writes ``out_dir/results.json`` (as it goes) and the report."""
    from conformance.report import write_reports

    backend = GLBackend(shaders=folder, timeout=timeout, profile=profile)
    run = grading_run(backend, out_dir, command)
    if not backend.availability().ok:
        run.results["submission"] = {"path": str(folder), "error": backend.availability().reason}
    for case in cases:
        run.case(case)
    results = run.close()
    results["submission"] = {"path": str(folder), **results.get("submission", {})}
    results["rubric"] = rubric(results["records"])
    write_results(results, out_dir)
    write_reports(results, out_dir)
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Grade one submission (used by `conformance grade`).")
    parser.add_argument("submission")
    parser.add_argument("--out", required=True)
    parser.add_argument("--cases", required=True)
    parser.add_argument("--case", action="append")
    parser.add_argument("--profile", default="elte")
    parser.add_argument("--timeout", type=float, default=20.0)
    args = parser.parse_args(argv)
    cases = load_cases(args.cases, args.case)
    # what regrades this one submission into this folder, runnable as it stands (the summary is left alone)
    command = [sys.executable, "-m", "conformance.grading.grade", *(sys.argv[1:] if argv is None else argv)]
    grade_submission(Path(args.submission), cases, Path(args.out), args.profile, args.timeout, command)
    return 0


if __name__ == "__main__":
    sys.exit(main())
