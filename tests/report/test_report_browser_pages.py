"""The report in a real browser (headless Chromium): it loads cleanly, every image decodes,
the summary has one row per record, injected text stays inert, flip and filter work
(the filter also without scripts). Screenshots go to the test's tmp_path (printed).
Skips, with the reason, where Chromium cannot be had."""

from __future__ import annotations

import json

import pytest
from report_fabricate import EVIL_SHADER, ONERROR, SCRIPT

from conformance.cli import main
from conformance.results import read_results

IMAGES_DECODED = """(async () => {
  const imgs = [...document.images];
  await Promise.all(imgs.map(i => i.decode().catch(() => null)));
  return {count: imgs.length, bad: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src'))};
})()"""


def _load(chromium, html, **kw):
    chromium.open(html.as_uri(), **kw)
    chromium.evaluate("document.fonts.ready.then(() => true)")
    chromium.pump(0.3)  # late console messages


def _check_clean_page(chromium, records):
    assert chromium.console_messages() == []
    assert chromium.dialogs() == []
    images = chromium.evaluate(IMAGES_DECODED)
    assert images["count"] > 0 and images["bad"] == [], images
    rows = chromium.evaluate("document.querySelectorAll('table.summary tbody tr').length")
    assert rows == len(records)


def test_fabricated_report_in_chromium(fabricated, chromium, tmp_path):
    _, results, html = fabricated
    _load(chromium, html)
    _check_clean_page(chromium, results["records"])
    assert chromium.evaluate("typeof window.__pwned") == "undefined"
    assert chromium.evaluate("document.querySelectorAll('[onerror], [onload], [onclick]').length") == 0
    assert chromium.evaluate("document.scripts.length") == 1
    body = chromium.evaluate("document.body.textContent")
    assert SCRIPT in body and ONERROR in body and EVIL_SHADER in body  # shown as text
    shot = chromium.screenshot(tmp_path / "report-fabricated.png", full_page=True)
    print(f"screenshot: {shot}")


def test_flip_and_failure_filter(fabricated, chromium, tmp_path):
    _, results, html = fabricated
    _load(chromium, html)
    centre = chromium.evaluate("""(() => { const r = document.querySelector('article.st-failed label.flip').getBoundingClientRect();
        scrollTo(0, r.top + scrollY - 100); const s = document.querySelector('article.st-failed label.flip').getBoundingClientRect();
        return [s.left + s.width / 2, s.top + s.height / 2]; })()""")
    visible = "getComputedStyle(document.querySelector('article.st-failed label.flip img.expected')).visibility"
    assert chromium.evaluate(visible) == "hidden"
    chromium.mouse_move(*centre)
    assert chromium.evaluate(visible) == "visible"  # hover: expected in place of rendered
    readout = chromium.evaluate(
        "document.querySelector('article.st-failed label.flip').closest('.strip').querySelector('output').textContent"
    )
    assert readout.startswith("row "), readout  # the optional script's pixel readout
    chromium.mouse_move(5, 5)
    assert chromium.evaluate(visible) == "hidden"
    chromium.click(*centre)
    chromium.mouse_move(5, 5)
    assert chromium.evaluate(visible) == "visible"  # click pins it

    bad = sum(1 for r in results["records"] if not r["informational"] and r["status"] in ("failed", "error"))
    shown = "[...document.querySelectorAll('table.summary tbody tr')].filter(r => r.offsetParent !== null).length"
    for scripts in (True, False):
        _load(chromium, html, scripts=scripts)
        assert chromium.evaluate(shown) == len(results["records"])
        chromium.evaluate("scrollTo(0, 0)")
        box = chromium.evaluate("(() => { const r = document.querySelector('label.filter').getBoundingClientRect();"
                                " return [r.left + r.width / 2, r.top + r.height / 2]; })()")  # fmt: skip
        chromium.click(*box)
        assert chromium.evaluate(shown) == bad
        sections = "[...document.querySelectorAll('section.case')].filter(s => s.offsetParent !== null).length"
        assert chromium.evaluate(sections) == len({r["case"] for r in results["records"]
                                                    if not r["informational"] and r["status"] in ("failed", "error")})  # fmt: skip
    chromium.screenshot(tmp_path / "report-only-failures.png")
    assert chromium.console_messages() == []


@pytest.fixture(scope="module")
def shipped_run(tmp_path_factory):
    """`conformance run --backend reference` over every shipped case."""
    out = tmp_path_factory.mktemp("shipped")
    assert main(["run", "--backend", "reference", "--out", str(out), "--quiet"]) == 0
    return out


def test_shipped_cases_report_in_chromium(shipped_run, chromium, tmp_path):
    html = shipped_run / "index.html"
    records = read_results(shipped_run / "results.json")["records"]
    _load(chromium, html)
    _check_clean_page(chromium, records)
    ids = chromium.evaluate(
        "JSON.stringify([...document.querySelectorAll('table.summary tbody tr')].map(r => +r.dataset.record))"
    )
    assert sorted(json.loads(ids)) == list(range(len(records)))
    shot = chromium.screenshot(tmp_path / "report-shipped.png", full_page=True)
    print(f"screenshot: {shot}")


def test_the_check_would_catch_markup_that_escaped(fabricated, chromium):
    """Negative control: the same page with the injection pasted in unescaped is caught."""
    out, _, html = fabricated
    tampered = out / "tampered-negative-control.html"
    tampered.write_text(html.read_text().replace("<main>", f"<main>{ONERROR}{SCRIPT}", 1))
    try:
        _load(chromium, tampered)
        messages = chromium.console_messages()
        assert any("Content Security Policy" in m for m in messages), messages  # blocked and reported
        assert chromium.evaluate("document.querySelectorAll('[onerror]').length") == 1
        assert chromium.evaluate("typeof window.__pwned") == "undefined"
    finally:
        tampered.unlink()
