"""Render every case on every backend, judge it, and write the results as they come.

Data flows one way: case -> expectation -> render -> judge -> record -> results.json.
Each expectation is computed once per case, and only when some backend will be
judged against it.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from conformance.backends.base import Backend, BackendError
from conformance.cases import Case
from conformance.judge import SSIM_SETTINGS, Verdict, judge
from conformance.results import SCHEMA, base_environment, display_png, write_results
from reference_impl.expectation import expectation as compute_expectation
from reference_impl.tolerance import MASK_REASONS


def _record(case: Case, backend: Backend, kind: str) -> dict:
    return {
        "case": case.name,
        "case_hash": case.hash,
        "case_file": str(case.path),
        "description": case.description,
        "tags": list(case.tags),
        "shading": case.scene.shading,
        "backend": backend.name,
        "expectation": kind,
        "informational": kind in backend.informational,
        "status": "skipped",
        "reason": "",
        "metrics": None,
        "seconds": {},
        "images": {},
        "info": {},
    }


def _write_images(out_dir: Path, rec: dict, rendered, exp, verdict: Verdict | None) -> None:
    folder = Path("images") / rec["case"]
    stem = f"{rec['backend']}-{rec['expectation']}"
    expected_png = folder / f"expected-{rec['expectation']}.png"
    if not (out_dir / expected_png).exists():
        display_png(exp.image, out_dir / expected_png)
    rec["images"]["expected"] = str(expected_png)
    if rendered is None:
        return
    display_png(rendered, out_dir / folder / f"{stem}-rendered.png")
    rec["images"]["rendered"] = str(folder / f"{stem}-rendered.png")
    data = folder / f"{stem}.npz"
    np.savez_compressed(
        out_dir / data,
        rendered=rendered.astype(np.float32),
        expected=exp.image.astype(np.float32),
        tolerance=exp.tolerance.astype(np.float32),
        mask=exp.mask,
    )
    rec["images"]["data"] = str(data)


def run_cases(
    cases: list[Case], backends: list[Backend], out_dir: Path, quiet: bool = False, command: list[str] | None = None
) -> dict:
    out_dir = Path(out_dir)
    availability = {b.name: b.availability() for b in backends}
    environment = base_environment()
    for b in backends:
        environment[b.name] = b.environment() if availability[b.name].ok else {"unavailable": availability[b.name].reason}
    results = {
        "schema": SCHEMA,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "command": command or [],
        "environment": environment,
        "ssim_settings": SSIM_SETTINGS,
        "mask_reasons": {name: text for name, text in MASK_REASONS.values()},
        "records": [],
    }
    bar = tqdm(total=len(cases) * len(backends), disable=quiet, unit="render", desc="conformance")
    for case in cases:
        cache: dict[str, tuple] = {}
        for backend in backends:
            for kind in backend.expectations:
                rec = _record(case, backend, kind)
                results["records"].append(rec)
                if not availability[backend.name].ok:
                    rec["reason"] = f"backend unavailable: {availability[backend.name].reason}"
                    continue
                skip = backend.supports(case, kind)
                if skip:
                    rec["reason"] = skip
                    continue
                if kind not in cache:
                    t0 = time.perf_counter()
                    cache[kind] = (compute_expectation(case.scene, kind), time.perf_counter() - t0)
                exp, exp_seconds = cache[kind]
                rec["seconds"]["expectation"] = exp_seconds
                bar.set_postfix_str(f"{case.name} {backend.name}/{kind}")
                try:
                    render = backend.render(case, kind)
                except BackendError as exc:
                    rec["status"], rec["reason"] = "error", str(exc)
                    _write_images(out_dir, rec, None, exp, None)
                    continue
                rec["seconds"].update(render.seconds)
                rec["info"] = render.info
                t0 = time.perf_counter()
                verdict = judge(render.image, exp, case.masked_share_cap, case.extra_tolerance)
                rec["seconds"]["judge"] = time.perf_counter() - t0
                rec["status"], rec["reason"], rec["metrics"] = verdict.status, verdict.reason, verdict.metrics or None
                rec["mismatches"] = verdict.mismatches
                rec["summary"] = verdict.summary()
                _write_images(out_dir, rec, render.image, exp, verdict)
            bar.update(1)
        write_results(results, out_dir)  # after every case: a killed run keeps what finished
    bar.close()
    for b in backends:
        b.close()
    write_results(results, out_dir)
    return results
