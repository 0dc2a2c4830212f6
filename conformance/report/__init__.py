"""The conformance report: ``index.html`` and ``junit.xml``, pure functions of ``results.json``.

Both are rebuilt from a results file and the files it names (``conformance report``);
``conformance run`` calls the same code after the last render.
"""

from __future__ import annotations

from pathlib import Path

from conformance.report.html import render_report
from conformance.report.junit import write_junit

__all__ = ["render_report", "write_junit", "write_reports"]


def write_reports(results: dict, results_dir: Path, out_dir: Path | None = None) -> tuple[Path, Path]:
    """Write ``OUT/index.html`` and ``OUT/junit.xml`` (``OUT`` defaults to ``results_dir``)."""
    results_dir = Path(results_dir)
    out_dir = Path(out_dir) if out_dir is not None else results_dir
    html = render_report(results, results_dir, out_dir)
    junit = write_junit(results, out_dir / "junit.xml")
    return html, junit
