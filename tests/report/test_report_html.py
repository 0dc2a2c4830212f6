"""The HTML report as a pure function of results.json: structure, escaping, offline use, speed."""

from __future__ import annotations

import base64
import copy
import hashlib
import re
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from report_fabricate import EVIL_SHADER, INJECTED, ONERROR, SCRIPT
from report_htmlscan import Page

from conformance.report import render_report


def _page(html: Path) -> Page:
    return Page(html.read_text(encoding="utf-8"))


def _rows(page: Page) -> list[dict]:
    return page.find("tr", "rec")


def test_summary_has_one_row_per_record_failures_first(fabricated):
    _, results, html = fabricated
    rows = _rows(_page(html))
    assert len(rows) == len(results["records"])
    assert sorted(int(r["data-record"]) for r in rows) == list(range(len(results["records"])))
    statuses = [results["records"][int(r["data-record"])] for r in rows]
    bad = [not r["informational"] and r["status"] in ("failed", "error") for r in statuses]
    assert any(bad) and bad == sorted(bad, reverse=True), "every failure or error comes before everything else"
    assert statuses[0]["status"] == "error"  # errors lead, then failures


def test_every_image_and_link_is_local_and_exists(fabricated):
    out, _, html = fabricated
    page = _page(html)
    text = html.read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:|//)""", text), "nothing may be fetched from the network"
    srcs = [a["src"] for a in page.find("img")]
    hrefs = [a["href"] for a in page.find("a") if not a["href"].startswith("#")]
    assert len(srcs) > 10 and any(h.endswith(".npz") for h in hrefs)
    for url in srcs + hrefs:
        assert ":" not in url and not url.startswith("/"), url
        assert (out / url).is_file(), url
    anchors = {a["id"] for _, a in page.tags if "id" in a}
    assert all(a["href"][1:] in anchors for a in page.find("a") if a["href"].startswith("#"))


def test_injected_markup_and_script_stay_text(fabricated):
    out, _, html = fabricated
    text = html.read_text()
    for raw in INJECTED:
        assert raw not in text, f"unescaped: {raw}"
    assert "&lt;script&gt;alert(" in text and "&lt;img src=x onerror=" in text
    page = _page(html)
    assert SCRIPT in page.text and ONERROR in page.text and EVIL_SHADER in page.text  # shown, as text
    assert len(page.find("script")) == 1, "the page's own script only"
    for tag, attrs in page.tags:
        assert not any(name.startswith("on") for name in attrs), (tag, attrs)
        for name in ("src", "href"):
            assert "javascript" not in (attrs.get(name) or "").lower(), (tag, attrs)
    # the traversal and javascript: names in the broken record are reported, neither linked nor copied
    assert "../../../../etc/passwd" in page.text and not (out.parent / "etc").exists()


def test_the_only_script_is_the_one_the_policy_allows(fabricated):
    _, _, html = fabricated
    page = _page(html)
    csp = next(a["content"] for a in page.find("meta") if a.get("http-equiv") == "Content-Security-Policy")
    digest = base64.b64encode(hashlib.sha256(page.script_bodies[0].encode()).digest()).decode()
    assert f"script-src 'sha256-{digest}'" in csp and "default-src 'none'" in csp


def test_information_is_not_shown_as_failure(fabricated, tmp_path):
    out, results, _ = fabricated
    reference_only = copy.deepcopy(results)
    reference_only["records"] = [r for r in results["records"] if r["backend"] == "reference"]
    assert any(r["informational"] and r["status"] == "failed" for r in reference_only["records"])
    html = render_report(reference_only, out, tmp_path / "ref")
    page = _page(html)
    rows = _rows(page)
    for row in rows:
        rec = reference_only["records"][int(row["data-record"])]
        classes = row["class"].split()
        assert "bad" not in classes
        if rec["informational"] and rec["status"] != "skipped":
            assert "st-info" in classes
    assert "Conforms: every counted result passed" in page.text
    assert not page.find("section", "bad") and not page.find("article", "bad")


def test_failing_record_shows_diagnostics(fabricated):
    out, results, html = fabricated
    idx, rec = next(
        (i, r) for i, r in enumerate(results["records"]) if r["backend"] == "gl" and r["case"] == "05_sphere_phong"
    )
    assert rec["status"] == "failed"
    page = _page(html)
    text = html.read_text()
    article = text[text.index(f'id="r{idx}"') :]
    article = article[: article.index("</article>")]
    srcs = re.findall(r'src="([^"]+)"', article)
    heat, exceed, dontcare = (
        next(s for s in srcs if s.endswith(k)) for k in ("-error.png", "-exceed.png", "-dontcare.png")
    )
    red = np.all(np.asarray(Image.open(out / exceed)) == (255, 30, 30), axis=-1)
    assert red.sum() == rec["metrics"]["failing_pixels"]
    assert Image.open(out / heat).size == (256, 256) and Image.open(out / dontcare).size == (256, 256)
    w = rec["metrics"]["worst_pixel"]
    assert f"Worst pixel (row {w['row']}, col {w['col']})" in article
    assert f"{w['rendered'][0]:.7g}" in article and f"{w['expected'][0]:.7g}" in article
    for name in rec["metrics"]["masked_by_reason"]:
        assert f"<b>{name}</b>" in article
    assert 'class="cbar"' in article and "linear scale" in article
    assert rec["images"]["data"] in article and "Largest mismatches" in article
    assert 'class="flip pix"' in article  # rendered and expected flip in place
    assert any(a.get("id") == f"r{idx}" for a in page.find("article"))


def test_case_parameters_description_environment_and_command(fabricated):
    _, results, html = fabricated
    page = _page(html)
    text = page.text
    rec = next(r for r in results["records"] if r["case"] == "09_light_behind_grazing_even")
    assert rec["description"].split()[0] in text and "What it is there to catch." in text
    assert "specular_power" in text and "[light]" in text  # from the case TOML
    assert "llvmpipe (fabricated for a test)" in text and "GL_RENDERER" in text
    assert "conformance run --backend reference --backend gl --shaders" in text
    for r in results["records"]:
        assert r["case_hash"] in text
    assert results["environment"]["cpu"] in text and "win_size" in text


def test_copied_report_is_self_contained(fabricated, tmp_path):
    out, results, _ = fabricated
    dest = tmp_path / "elsewhere"
    html = render_report(results, out, dest)
    page = _page(html)
    urls = [a["src"] for a in page.find("img")] + [a["href"] for a in page.find("a") if not a["href"].startswith("#")]
    assert urls
    for url in urls:
        assert (dest / url).is_file(), url


def test_missing_or_damaged_files_degrade_gracefully(fabricated, tmp_path):
    _, results, _ = fabricated
    broken = copy.deepcopy(results)
    src = tmp_path / "src"
    (src / "images").mkdir(parents=True)
    (src / "images" / "bad.npz").write_bytes(b"not a zip file")
    first = next(r for r in broken["records"] if r["metrics"])
    first["images"] = {"expected": "images/nowhere.png", "rendered": "images/nowhere2.png", "data": "images/bad.npz"}
    first["case_file"] = "/no/such/case.toml"
    for r in broken["records"][1:]:
        r["images"] = {}
    html = render_report(broken, src, tmp_path / "out")
    page = _page(html)
    assert not [a for a in page.find("img") if "images/" in a["src"]]
    assert "the data file could not be read" in page.text and "images/nowhere.png" in page.text
    assert len(_rows(page)) == len(broken["records"])


def test_no_records(tmp_path):
    html = render_report({"schema": "conformance-results/1", "records": []}, tmp_path, tmp_path)
    assert "Nothing was judged" in _page(html).text


def test_rebuild_is_deterministic(fabricated, tmp_path):
    out, results, _ = fabricated
    a = render_report(results, out, tmp_path / "a").read_bytes()
    b = render_report(results, out, tmp_path / "b").read_bytes()
    assert a == b


@pytest.mark.parametrize("n", [100])
def test_a_hundred_records_render_quickly(fabricated, tmp_path, n):
    out, results, _ = fabricated
    many = copy.deepcopy(results)
    judged = [r for r in results["records"] if r.get("metrics")]
    many["records"] = []
    for i in range(n):
        r = copy.deepcopy(judged[i % len(judged)])
        r["backend"] = f"{r['backend']}{i // len(judged)}"
        many["records"].append(r)
    t0 = time.perf_counter()
    render_report(many, out, tmp_path / "many")
    seconds = time.perf_counter() - t0
    print(f"{n} records at 256x256: report in {seconds:.2f} s")
    assert seconds < 30, f"{n} records took {seconds:.1f} s"


def test_diagnosis_submission_and_rubric_are_shown(fabricated):
    _, results, html = fabricated
    page = _page(html)
    text = page.text
    rec = next(r for r in results["records"] if r.get("diagnosis"))
    assert "Likely cause." in text and rec["diagnosis"]["sentence"] in text  # the injected part as text
    assert "likely: srgb-output" in text and "diffuse: wrong" in text and "Fix: write linear colour" in text
    assert "Rubric" in text and "25%" in text and "3 of 4 specular cases fail" in text
    assert results["submission"]["path"] in text


def test_a_relative_case_file_is_found_from_the_runs_working_folder(fabricated, tmp_path, monkeypatch):
    """A reviewer rebuilt a report from another folder: every case said "the case file is not available here",
    because case files and the command are relative to the folder the run started in."""
    out, results, _ = fabricated
    moved = copy.deepcopy(results)
    rec = next(r for r in moved["records"] if r["case"] == "09_light_behind_grazing_even")
    case_file = Path(rec["case_file"]).resolve()
    moved["working_dir"] = str(case_file.parent.parent)
    for r in moved["records"]:
        r["case_file"] = str(Path(r["case_file"]).resolve().relative_to(case_file.parent.parent))
    monkeypatch.chdir(tmp_path)  # rebuilt from another folder
    text = _page(render_report(moved, out, tmp_path / "out")).text
    assert "the case file is not available here" not in text and "specular_power" in text
    assert f"cd {case_file.parent.parent} &amp;&amp; conformance run" in text or \
        f"cd {case_file.parent.parent} && conformance run" in text


def test_a_mistake_the_sentence_tells_is_not_told_twice(fabricated, tmp_path):
    """A case reviewer's "Likely cause" box said the coverage sentence, then the same words again as the mistake's
    line: where the sentence holds the mistake's description and fix, its line keeps the id and the evidence."""
    out, results, _ = fabricated
    told = copy.deepcopy(results)
    rec = next(r for r in told["records"] if r.get("diagnosis", {}).get("mistakes"))
    m = rec["diagnosis"]["mistakes"][0]
    rec["diagnosis"]["mistakes"] = [m]
    rec["diagnosis"]["sentence"] = f"It looks like {m['description']} ({m['id']}): {m['fix']}."
    text = _page(render_report(told, out, tmp_path / "told")).text
    assert text.count(m["fix"]) == 1 and m["id"] in text


def test_a_mistake_the_other_cases_rule_out_is_said_aside(fabricated, tmp_path):
    """A case whose image alone fits a mistake that the submission's other cases rule out keeps it aside: not in
    the likely column nor with its fix, but said to fit this image alone."""
    out, results, _ = fabricated
    told = copy.deepcopy(results)
    rec = next(r for r in told["records"] if r.get("diagnosis", {}).get("mistakes"))
    m = rec["diagnosis"]["mistakes"][0]
    rec["diagnosis"].update(mistakes=[m], ruled_out_by_other_cases=[m["id"]], sentence="The diffuse term is wrong.")
    text = _page(render_report(told, out, tmp_path / "ruled")).text
    assert f"likely: {m['id']}" not in text and m["fix"] not in text
    assert f"This case's image alone would also fit {m['id']}, which more of these shaders' other cases" in text
