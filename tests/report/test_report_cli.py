"""`conformance run` writes the report; `conformance report` rebuilds it from results.json alone."""

from __future__ import annotations

import shutil

from report_htmlscan import Page

from conformance.cli import main
from conformance.results import read_results


def test_run_writes_index_and_junit(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "--backend", "reference", "--case", "01_*", "--case", "14_*", "--out", str(out), "--quiet"])
    assert code == 0
    assert (out / "index.html").is_file() and (out / "junit.xml").is_file()
    assert f"report: {out / 'index.html'}" in capsys.readouterr().out
    rows = Page((out / "index.html").read_text()).find("tr", "rec")
    assert len(rows) == len(read_results(out / "results.json")["records"])


def test_report_rebuilds_from_results_alone(fabricated, tmp_path, capsys):
    src, results, _ = fabricated
    copy = tmp_path / "copy"
    shutil.copytree(src, copy, ignore=shutil.ignore_patterns("index.html", "junit.xml", "report-assets"))
    assert main(["report", str(copy / "results.json")]) == 0  # default: next to results.json
    assert (copy / "index.html").is_file() and (copy / "junit.xml").is_file()
    other = tmp_path / "other"
    assert main(["report", str(copy / "results.json"), "--out", str(other)]) == 0
    assert (other / "index.html").is_file() and (other / "junit.xml").is_file()
    page = Page((other / "index.html").read_text())
    assert len(page.find("tr", "rec")) == len(results["records"])
    assert all((other / a["src"]).is_file() for a in page.find("img"))
    # the shared folder is whole: it rebuilds from its own results.json (a reviewer's named the original's path)
    assert (other / "results.json").read_text() == (copy / "results.json").read_text()
    assert "conformance report results.json" in (other / "index.html").read_text()
    assert "junit:" in capsys.readouterr().out


def test_report_rejects_what_is_not_a_results_file(tmp_path, capsys):
    bad = tmp_path / "results.json"
    bad.write_text('{"schema": "something-else"}')
    assert main(["report", str(bad)]) == 2
    assert "schema" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "missing.json")]) == 2
