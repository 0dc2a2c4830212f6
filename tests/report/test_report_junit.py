"""junit.xml: one testcase per record; failed, error, skipped and information mapped as documented."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from report_fabricate import SCRIPT

from conformance.report.junit import write_junit


def _cases(path):
    root = ET.parse(path).getroot()
    return root, [(s, c) for s in root.iter("testsuite") for c in s.iter("testcase")]


def test_one_testcase_per_record_with_the_right_outcome(fabricated, tmp_path):
    out, results, _ = fabricated
    root, cases = _cases(out / "junit.xml")  # written next to results.json
    records = results["records"]
    assert len(cases) == len(records) == int(root.get("tests"))
    by_key = {(c.get("classname"), c.get("name")): c for _, c in cases}
    for rec in records:
        case = by_key[(f"conformance.{rec['backend']}.{rec['expectation']}", rec["case"])]
        children = {child.tag for child in case}
        if rec["status"] == "skipped":
            assert "skipped" in children
        elif rec["informational"]:
            assert not children & {"failure", "error", "skipped"}
            assert case.find("system-out").text.startswith(f"information (never counted): {rec['status']}")
        elif rec["status"] == "failed":
            assert case.find("failure").get("message") == rec["reason"]
            assert "Mismatched pixels" in case.find("failure").text
        elif rec["status"] == "error":
            assert "error" in children
        else:
            assert not children & {"failure", "error", "skipped"}
    counted = [r for r in records if not r["informational"]]
    assert int(root.get("failures")) == sum(r["status"] == "failed" for r in counted) > 0
    assert int(root.get("errors")) == sum(r["status"] == "error" for r in counted) > 0
    assert int(root.get("skipped")) == sum(r["status"] == "skipped" for r in records) > 0
    assert sum(int(s.get("tests")) for s in root.iter("testsuite")) == len(records)


def test_logs_are_escaped_and_control_characters_replaced(fabricated, tmp_path):
    _, results, _ = fabricated
    path = write_junit(results, tmp_path / "junit.xml")
    raw = path.read_text(encoding="utf-8")
    assert "<script>" not in raw and "&lt;script&gt;" in raw and "\x1b" not in raw
    _, cases = _cases(path)
    error = next(c.find("error") for _, c in cases if c.find("error") is not None)
    assert SCRIPT in error.text and "\ufffd[0m" in error.text
