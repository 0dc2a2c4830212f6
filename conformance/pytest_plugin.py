"""pytest plugin: ``pytest --conformance-shaders DIR`` grades a folder of shaders, one test per case.

Registered through the ``pytest11`` entry point. Without ``--conformance-shaders``
(or the ini option ``conformance_shaders``) it stays out of the way; with it, only
the conformance tests run, and each one compares: a test cannot pass without a
render judged against the reference.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import pytest

OPTIONS = {
    "shaders": "folder of GLSL shaders to grade (phong.vert + phong.frag, optionally gouraud.*, flat.*)",
    "profile": "binding profile name or TOML file (default: elte)",
    "report": "folder for results.json, the HTML report and images (default: reports/pytest)",
    "cases": "folder of case files (default: the shipped cases)",
    "timeout": "wall-clock limit per render in seconds (default: 20)",
}


def pytest_addoption(parser):
    group = parser.getgroup("conformance", "shading conformance suite")
    for name, text in OPTIONS.items():
        group.addoption(f"--conformance-{name}", dest=f"conformance_{name}", default=None, help=text)
        parser.addini(f"conformance_{name}", text)


_PATHS = ("shaders", "report", "cases", "profile")  # options that name files or folders


def _option(config, name: str):
    """A command-line option as given, else the ini file's, whose relative paths start at the ini file's folder
    (as a student's repository reads, from wherever pytest starts in it)."""
    given = config.getoption(f"conformance_{name}")
    if given:
        return given
    value = config.getini(f"conformance_{name}") or None
    if value and name in _PATHS and config.inipath is not None and not Path(value).is_absolute():
        beside = config.inipath.parent / value
        # a profile may be a shipped one's name ("elte"), which is no path
        if name != "profile" or beside.suffix or beside.exists():
            return str(beside)
    return value


class ConformanceFailure(Exception):
    """A case the shaders do not pass; carries the labelled verdict."""


class _Grader:
    """The session's one GL backend and run, created on first use."""

    def __init__(self, config):
        self.config = config
        self.run = None
        self.out_dir = Path(_option(config, "report") or "reports/pytest")

    def grade(self, case) -> dict:
        if self.run is None:
            from conformance.backends.gl import GLBackend
            from conformance.grading.grade import grading_run

            backend = GLBackend(
                shaders=_option(self.config, "shaders"),
                profile=_option(self.config, "profile") or "elte",
                timeout=float(_option(self.config, "timeout") or 20),
            )
            availability = backend.availability()
            if availability.fatal:
                raise pytest.UsageError(f"conformance: {availability.reason}")
            self.run = grading_run(backend, self.out_dir, ["pytest", "--conformance-shaders", _option(self.config, "shaders")])
        return self.run.case(case)[0]

    def finish(self):
        if self.run is None:
            return None
        from conformance.grading.grade import rubric
        from conformance.report import write_reports

        results = self.run.close()
        results["rubric"] = rubric(results["records"], _option(self.config, "profile") or "elte")
        html, _ = write_reports(results, self.out_dir)
        return html


class ConformanceCollector(pytest.Collector):
    def __init__(self, *, cases, grader, **kwargs):
        super().__init__(**kwargs)
        self.cases, self.grader = cases, grader

    def collect(self):
        for case in self.cases:
            yield ConformanceItem.from_parent(self, name=case.name, case=case, grader=self.grader)


class ConformanceItem(pytest.Item):
    def __init__(self, *, case, grader, **kwargs):
        super().__init__(**kwargs)
        self.case, self.grader = case, grader

    def runtest(self):
        record = self.grader.grade(self.case)
        if record["status"] == "skipped":
            pytest.skip(record["reason"])
        if record["status"] != "passed":
            raise ConformanceFailure(format_failure(record, self.grader.out_dir))

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, ConformanceFailure):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style)

    def reportinfo(self):
        return self.case.path, None, f"conformance case {self.case.name}"


def format_failure(record: dict, out_dir: Path) -> str:
    """The verdict in labelled lines: what the case catches, the numbers, the likely mistake, the images."""
    from conformance.results import reason_headline

    m = record.get("metrics") or {}
    lines = [
        f"case:      {record['case']} ({record['case_file']}, hash {record['case_hash']})",
        f"catches:   {' '.join(record['description'].split())}",
        f"verdict:   {record['status']}: {reason_headline(record['reason']) if record['reason'] else ''}",
    ]
    if m:
        lines.append(
            f"metrics:   failing pixels {m['failing_pixels']} (must be 0), masked {100 * m['masked_share']:.2f}% "
            f"(cap {100 * m['masked_share_cap']:.0f}%), max |error| {m['max_abs_error']:.3g}, "
            f"SSIM {m['ssim'] if m['ssim'] is None else round(m['ssim'], 4)} (information only)"
        )
    detail = record.get("summary") or record["reason"]
    lines += ["summary:   " + line if i == 0 else "           " + line for i, line in enumerate(detail.splitlines())]
    diagnosis = record.get("diagnosis") or {}
    for i, mistake in enumerate(diagnosis.get("mistakes", [])):
        label = "mistake:   " if i == 0 else "           "
        ev = mistake["evidence"]
        why = (f"mean error {ev['error_this_mistake']:.3g} against {ev['error_correct_model']:.3g} for the correct model; "
               f"explains {ev['explained_pixels']} of {ev['failing_pixels']} failing pixels") if "error_this_mistake" in ev else (
               f"NaN at the same pixels ({100 * ev['nan_overlap']:.0f}% overlap)")  # fmt: skip
        lines.append(f"{label}{mistake['id']}: {mistake['description']} ({why})")
    if diagnosis.get("terms"):
        lines.append("terms:     " + ", ".join(f"{t} {s}" for t, s in diagnosis["terms"].items()))
    if diagnosis.get("sentence"):
        lines.append(f"feedback:  {diagnosis['sentence']}")
    for i, (kind, rel) in enumerate(record.get("images", {}).items()):
        lines.append(f"{'images:    ' if i == 0 else '           '}{kind}: {out_dir / rel}")
    return "\n".join(lines)


@pytest.hookimpl(tryfirst=True)
def pytest_load_initial_conftests(early_config, parser, args):
    """Grading runs no conftest.py: pytest imports those of the folder it starts in, of the folders above and of
    its test* subfolders before collecting, and a reviewer's in another student's folder swapped the shaders
    being graded (``--noconftest``, set here before pytest reads them)."""
    namespace = early_config.known_args_namespace
    if getattr(namespace, "conformance_shaders", None) or early_config.getini("conformance_shaders"):
        namespace.noconftest = True


def pytest_ignore_collect(collection_path, config):
    """Grading collects nothing from the folders: their test files are never imported."""
    return True if _option(config, "shaders") else None


def pytest_collection_modifyitems(session, config, items):
    shaders = _option(config, "shaders")
    if not shaders:
        return
    from conformance.cases import CaseError, case_folder_problem, load_cases
    from conformance.cli import DEFAULT_CASES, positive_seconds
    from conformance.grading.profiles import load_profile
    from conformance.grading.submission import SubmissionError, load_submission

    # What the whole session needs is checked once, here: inside a test it would be a traceback per case.
    problem = case_folder_problem(_option(config, "cases") or DEFAULT_CASES, option="--conformance-cases", pick="-k")
    if problem:
        raise pytest.UsageError(f"conformance: {problem}")
    try:
        positive_seconds(str(_option(config, "timeout") or 20))
    except argparse.ArgumentTypeError as exc:
        raise pytest.UsageError(f"conformance: --conformance-timeout: {exc}") from None
    try:
        cases = load_cases(_option(config, "cases") or DEFAULT_CASES)
        load_profile(_option(config, "profile") or "elte")
        load_submission(Path(shaders))
    except CaseError as exc:
        raise pytest.UsageError(f"conformance: bad case file: {exc}") from None
    except (ValueError, SubmissionError) as exc:
        raise pytest.UsageError(f"conformance: {exc}") from None
    if items:  # grading a submission: the folder's own tests are not what was asked for
        config.hook.pytest_deselected(items=list(items))
    grader = _Grader(config)
    config._conformance_grader = grader
    name = f"conformance[{Path(shaders).name}]"
    # nodeid given: under the session it would start with "::"
    collector = ConformanceCollector.from_parent(session, name=name, nodeid=name, cases=cases, grader=grader)
    # Collected through the public hooks, so that the terminal counts these items ("collected 21 items" for the 21 shipped cases).
    report = config.hook.pytest_make_collect_report(collector=collector)
    config.hook.pytest_collectreport(report=report)
    items[:] = report.result


def pytest_sessionfinish(session):
    grader = getattr(session.config, "_conformance_grader", None)
    if grader is not None:
        html = grader.finish()
        if html:
            session.config._conformance_report = html


def pytest_terminal_summary(terminalreporter, config):
    grader = getattr(config, "_conformance_grader", None)
    if grader is not None and grader.run is not None:
        # Skips are easy to miss without -rs: a submission without a mode passes where its cases are skipped.
        from conformance.results import reason_headline

        reasons = Counter(reason_headline(r["reason"] or "no reason given") for r in grader.run.results["records"]
                          if r["status"] == "skipped")  # fmt: skip
        for reason, n in sorted(reasons.items(), key=lambda item: -item[1]):
            terminalreporter.write_line(f"conformance: {n} case{'s' if n > 1 else ''} skipped: {reason}")
    html = getattr(config, "_conformance_report", None)
    if html:
        terminalreporter.write_line(f"conformance report: {html}")
