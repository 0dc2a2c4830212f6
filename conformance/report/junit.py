"""``junit.xml``: the results for CI systems (GitLab, Jenkins, GitHub test reporters).

One ``<testsuite>`` per (backend, expectation), one ``<testcase>`` per record:

- ``failed`` -> ``<failure message=REASON>`` with the verdict text (mismatch summary);
- ``error`` -> ``<error message=FIRST LINE>`` with the whole reason (e.g. a compile log);
- ``skipped`` -> ``<skipped message=REASON>``;
- informational records (``record["informational"]``, e.g. the reference's tessellation
  error against the analytic surface) never count: they are written as passed test cases
  whose ``<system-out>`` starts with ``information (never counted): STATUS`` and holds the
  verdict text; an informational record that was skipped stays ``<skipped>``.

Text from outside (compile logs, file names) is escaped by ElementTree; characters that
XML 1.0 cannot hold (control characters from a log) are replaced by U+FFFD.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

from conformance.results import reason_headline

_NOT_XML = re.compile("[^\t\n\r\u0020-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def _x(text) -> str:
    return _NOT_XML.sub("\ufffd", str(text if text is not None else ""))


def _seconds(rec: dict) -> float:
    return sum(v for v in (rec.get("seconds") or {}).values() if isinstance(v, (int, float)))


def _images(rec: dict) -> str:
    images = rec.get("images") or {}
    return "\n".join(f"{k}: {v}" for k, v in images.items() if v)


def junit_tree(results: dict) -> ET.ElementTree:
    root = ET.Element("testsuites", name="shading conformance")
    suites: dict[tuple, ET.Element] = {}
    totals = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0, "time": 0.0}
    env = results.get("environment") or {}
    for rec in results.get("records") or []:
        key = (str(rec.get("backend", "?")), str(rec.get("expectation", "?")))
        suite = suites.get(key)
        if suite is None:
            suite = suites[key] = ET.SubElement(root, "testsuite", name=_x(f"conformance.{key[0]}.{key[1]}"))
            suite.attrib.update({"tests": "0", "failures": "0", "errors": "0", "skipped": "0", "time": "0"})
            if results.get("created"):
                suite.set("timestamp", _x(results["created"]))
            props = ET.SubElement(suite, "properties")
            for k, v in env.items():
                if not isinstance(v, dict):
                    ET.SubElement(props, "property", name=_x(k), value=_x(v))
            for k, v in (env.get(key[0]) or {}).items() if isinstance(env.get(key[0]), dict) else ():
                ET.SubElement(props, "property", name=_x(f"{key[0]}.{k}"), value=_x(v))
            if results.get("command"):
                ET.SubElement(props, "property", name="command", value=_x(" ".join(map(str, results["command"]))))
        seconds = _seconds(rec)
        case = ET.SubElement(suite, "testcase", name=_x(rec.get("case", "?")),
                             classname=_x(f"conformance.{key[0]}.{key[1]}"), time=f"{seconds:.6f}")  # fmt: skip
        if rec.get("case_file"):
            case.set("file", _x(rec["case_file"]))
        status, reason = rec.get("status", "error"), str(rec.get("reason") or "")
        body = "\n".join(s for s in (rec.get("summary") or "", _images(rec)) if s)
        kind = None
        if status == "skipped":
            ET.SubElement(case, "skipped", message=_x(reason))
            kind = "skipped"
        elif rec.get("informational"):
            ET.SubElement(case, "system-out").text = _x(f"information (never counted): {status}: {reason}\n{body}")
        elif status == "failed":
            ET.SubElement(case, "failure", message=_x(reason), type="nonconforming").text = _x(body)
            kind = "failures"
        elif status == "error":
            ET.SubElement(case, "error", message=_x(reason_headline(reason) if reason else "error"),
                          type="error").text = _x(reason + ("\n" + _images(rec) if _images(rec) else ""))  # fmt: skip
            kind = "errors"
        elif body:
            ET.SubElement(case, "system-out").text = _x(body)
        for counter in (suite.attrib, totals):
            counter["tests"] = int(counter["tests"]) + 1
            counter["time"] = float(counter["time"]) + seconds
            if kind:
                counter[kind] = int(counter[kind]) + 1
    for suite in suites.values():
        suite.attrib.update({k: (f"{float(suite.get(k)):.6f}" if k == "time" else str(suite.get(k)))
                             for k in ("tests", "failures", "errors", "skipped", "time")})  # fmt: skip
    root.attrib.update({k: (f"{v:.6f}" if k == "time" else str(v)) for k, v in totals.items()})
    return ET.ElementTree(root)


def write_junit(results: dict, path: Path) -> Path:
    """Write the JUnit XML for ``results`` to ``path`` (atomically); return ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tree = junit_tree(results)
    ET.indent(tree)
    tmp = path.with_suffix(".xml.tmp")
    tree.write(tmp, encoding="utf-8", xml_declaration=True)
    tmp.replace(path)
    return path
