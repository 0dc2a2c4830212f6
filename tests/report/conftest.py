"""Fixtures for the report tests: a fabricated run (real reference results plus failing,
broken and skipped ``gl`` records) rendered once per session, and a headless Chromium."""

from __future__ import annotations

import pytest
from report_browser import BrowserError, Chromium, find_chromium
from report_fabricate import fabricated_run

from conformance.report import write_reports


@pytest.fixture(scope="session")
def fabricated(tmp_path_factory):
    """(results folder, results dict, index.html path); the report is written next to results.json."""
    out = tmp_path_factory.mktemp("fabricated")
    results = fabricated_run(out)
    html, _ = write_reports(results, out)
    return out, results, html


@pytest.fixture(scope="session")
def chromium():
    exe = find_chromium()
    if exe is None:
        pytest.skip("no Chromium: install Debian's chromium (scripts/setup.sh does) or set $CHROMIUM")
    try:
        browser = Chromium(exe)
    except (BrowserError, OSError) as exc:
        pytest.skip(f"Chromium at {exe} could not be started: {exc}")
    yield browser
    browser.close()


def pytest_report_header(config):
    exe = find_chromium()
    return f"report browser tests: {exe or 'no Chromium found (they skip)'}"
