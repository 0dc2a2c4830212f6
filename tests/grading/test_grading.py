"""Grading: never fail a correct shader, never pass a wrong one, and name the mistake."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from conformance.backends.gl import GLBackend
from conformance.cases import load_cases
from conformance.grading.batch import grade_batch, likely_mistakes
from conformance.grading.diagnosis import diagnose_mistakes, mistakes_shown
from conformance.grading.glsl import DISCARDS
from conformance.grading.grade import grading_run, rubric
from conformance.grading.variants import ADMISSIBLE, MISTAKES, Variant, grading_expectation, render_variant
from conformance.judge import judge
from reference_impl.expectation import mesh_expectation

ROOT = Path(__file__).resolve().parents[2]
CASES = load_cases(ROOT / "cases")
MISTAKE_DIRS = sorted(p for p in (ROOT / "shaders" / "mistakes").iterdir() if p.is_dir())
CORRECT_DIRS = [ROOT / "shaders" / "reference", *sorted((ROOT / "shaders" / "admissible").iterdir())]


def _gl(folder, **kw) -> GLBackend:
    backend = GLBackend(shaders=folder, **kw)
    if not backend.availability().ok:
        backend.close()
        pytest.skip(f"gl backend unavailable: {backend.availability().reason}")
    return backend


def _grade(folder, tmp_path, cases=CASES, terms=False):
    """Grade in this process; the term re-renders are optional to keep the suite fast."""
    backend = _gl(folder)
    run = grading_run(backend, tmp_path / folder.name)
    if not terms:
        from conformance.grading import diagnosis

        run.on_failure = lambda case, b, render, exp, verdict: {
            "diagnosis": {"mistakes": diagnosis.diagnose_mistakes(case, render.image, exp), "terms": {}}
        }
    for case in cases:
        run.case(case)
    return run.close()


def test_default_variant_is_the_reference():
    for case in CASES:
        image = render_variant(case.scene, Variant("reference", "the lab's solution"))
        assert np.array_equal(np.clip(image, 0, 1), np.clip(mesh_expectation(case.scene).image, 0, 1)), case.name


def test_every_mistake_id_has_a_folder_and_a_fix():
    assert {p.name for p in MISTAKE_DIRS} == {m.id for m in MISTAKES if m.in_glsl}
    table = (ROOT / "shaders" / "mistakes" / "README.md").read_text(encoding="utf-8")
    assert {p.name for p in MISTAKE_DIRS} == set(re.findall(r"^\| `([a-z0-9-]+)` \|", table, re.MULTILINE)), "the README's table"
    assert all(m.fix and m.description for m in MISTAKES)
    assert all(v.why for v in ADMISSIBLE)


def test_reflect_and_view_sign_give_the_same_image():
    case = next(c for c in CASES if c.name == "05_sphere_phong")
    a = render_variant(case.scene, next(m for m in MISTAKES if m.id == "reflect-sign"))
    b = render_variant(case.scene, next(m for m in MISTAKES if m.id == "view-vector-sign"))
    assert np.allclose(a, b, atol=1e-12)


# Mistakes that change the cases of one light kind only because of the shipped cases, not by their nature
# (no directional case has what they change): not Variant.light_kind_only.
ONE_KIND_BY_THE_CASES = {"no-ndl-guard", "gouraud-light-clamped-per-fragment", "texture-wrap-swapped",
                         "texture-half-texel"}  # fmt: skip


def test_a_mistake_of_one_light_kind_draws_the_other_kinds_cases_as_the_lab_does():
    """``Variant.light_kind_only`` rules a mistake out where the other light's cases fail alike
    (``grade._fails_the_other_light_alike``): it must leave every case of the other kind as the lab draws it and
    change one of its own; a mistake that changes the cases of one kind only is marked so, or its case set says why
    (light-vector-sign had been left unmarked)."""
    from reference_impl.expectation import mesh_raster

    lab = {c.name: np.clip(mesh_expectation(c.scene).image, 0, 1) for c in CASES}
    rasters = {c.name: mesh_raster(c.scene) for c in CASES}
    for mistake in MISTAKES:
        unchanged = {kind: all(np.allclose(np.clip(np.nan_to_num(render_variant(c.scene, mistake, rasters[c.name])), 0, 1),
                                           lab[c.name], atol=1e-9) for c in CASES if c.scene.light.kind == kind)
                     for kind in ("point", "directional")}  # fmt: skip
        kind = mistake.light_kind_only
        if kind is not None:
            other = "point" if kind == "directional" else "directional"
            assert unchanged[other] and not unchanged[kind], (mistake.id, unchanged)
        else:
            assert unchanged["point"] == unchanged["directional"] or mistake.id in ONE_KIND_BY_THE_CASES, (mistake.id,
                                                                                                          unchanged)


@pytest.mark.parametrize("folder", CORRECT_DIRS, ids=[p.name for p in CORRECT_DIRS])
def test_correct_submissions_pass_every_case(folder, tmp_path):
    results = _grade(folder, tmp_path)
    bad = [(r["case"], r["status"], r["reason"]) for r in results["records"] if r["status"] != "passed"]
    assert not bad, bad
    assert len(results["records"]) == len(CASES)


_FAR_EYE = """description = "A telephoto view of the sphere from 1000 away (a case reviewer's)."
tags = ["sphere", "point", "phong", "ambient", "diffuse", "specular"]
shading = "phong"
[camera]
eye = [0.0, 187.5, 1000]
target = [0.0, 0.0, 0.0]
fov_y = 0.149
width = 96
height = 96
near = 500.0
far = 2000
[object]
kind = "sphere"
slices = 32
stacks = 16
[material]
Ka = [0.15, 0.1, 0.1]
Kd = [0.7, 0.35, 0.25]
Ks = [0.6, 0.8, 0.6]
specular_power = 25.0
[light]
kind = "point"
position = [2.0, 2.5, 3.0]
La = [0.6, 0.6, 0.6]
Ld = [0.9, 0.9, 0.9]
Ls = [0.9, 0.9, 0.9]
"""


def test_view_space_lighting_of_a_far_eye_is_graded_within_its_own_rounding(tmp_path):
    """A case reviewer's eye 1000 away: the view-space shaders' light vector is a difference of two points that far
    out, and they failed by twice the lab's tolerance. Run judges them strictly and fails them still; grading adds
    the bound of that rounding (view_space_tolerance) and passes them, and the lab's shaders either way."""
    (tmp_path / "far.toml").write_text(_FAR_EYE)
    cases = load_cases(tmp_path)
    view_space = ROOT / "shaders" / "admissible" / "view-space"
    strict = _verdicts_of(view_space, cases)
    assert strict["far"].status == "failed", strict["far"].reason
    graded = _grade(view_space, tmp_path, cases)["records"]
    assert [r["status"] for r in graded] == ["passed"], graded[0]["reason"]
    lab = _grade(ROOT / "shaders" / "reference", tmp_path, cases)["records"]
    assert [r["status"] for r in lab] == ["passed"]


def _verdicts_of(folder, cases):
    backend = _gl(folder)
    try:
        return {case.name: judge(backend.render(case, "mesh").image, mesh_expectation(case.scene)) for case in cases}
    finally:
        backend.close()


def test_strict_run_keeps_exactness(tmp_path):
    """The admissible range is for grading only: `conformance run` judges one variant."""
    backend = _gl(ROOT / "shaders" / "admissible" / "vertex-normalized")
    case = next(c for c in CASES if c.name == "12_nonuniform_scale")
    verdict = judge(backend.render(case, "mesh").image, mesh_expectation(case.scene))
    backend.close()
    assert verdict.status == "failed" and 1e-4 < verdict.metrics["max_abs_error"] < 1e-2


def _corner_clipped_pixels(scene) -> np.ndarray:
    """(H, W) bool: the pixels of triangles reaching beyond two or more of the viewport's sides.

    llvmpipe clips such a triangle to the viewport, and the clipped polygon's vertex at the viewport's corner
    gets its noperspective varyings off: the clipper's screen-space ``t`` divides along a side where the
    screen coordinate it divides is constant (Mesa's draw module; GL 4.6 section 13.7 asks for values linear
    in screen space). Measured on the shipped planes: every pixel off is on such a triangle, and every pixel of
    the others is exact. A driver with a guard band (a GPU) does not clip there."""
    from reference_impl.expectation import clip_positions, drawn_mesh, mesh_raster

    x, y, _, w = np.moveaxis(clip_positions(scene)[drawn_mesh(scene).triangles], -1, 0)
    sides = (x < -w).any(1).astype(int) + (x > w).any(1) + (y < -w).any(1) + (y > w).any(1)
    raster, H, W = mesh_raster(scene), scene.camera.height, scene.camera.width
    out = np.zeros(H * W, bool)
    out[raster.pix[sides[raster.tri] >= 2]] = True
    return out.reshape(H, W)


@pytest.mark.parametrize("folder", MISTAKE_DIRS, ids=[p.name for p in MISTAKE_DIRS])
def test_each_mistakes_model_renders_what_its_glsl_does(folder):
    """The diagnosis names a mistake by rendering its model (:func:`render_variant`); that model must be the
    image its GLSL folder draws, on every case the folder has shaders for, or the name would go to the
    wrong submissions. Both evaluate the same formula, in float32 on the driver and float64 here: a
    highlight's pow amplifies float32 rounding to a few 1e-5 at most (measured up to 3e-4 at single pixels
    of steep highlights), while the smallest mistake moves thousands of pixels by more than 1e-3.
    A NaN (no-specular-clamp) must be NaN in both."""
    backend = _gl(folder)
    mistake = next(m for m in MISTAKES if m.id == folder.name)
    compared = []
    try:
        for case in CASES:
            if backend.supports(case, "mesh"):
                continue
            drawn = np.clip(backend.render(case, "mesh").image.astype(np.float64), 0, 1)
            model = np.clip(render_variant(case.scene, mistake), 0, 1)
            assert np.array_equal(np.isnan(drawn), np.isnan(model)), f"{case.name}: NaN in one image only"
            diff = np.nan_to_num(np.abs(drawn - model)).max(axis=-1)
            if mistake.noperspective:  # the driver's own deviation there, not the model's (see the helper)
                diff[_corner_clipped_pixels(case.scene)] = 0.0
            far = int((diff > 1e-3).sum())
            assert far <= 1e-3 * diff.size and np.quantile(diff, 0.999) <= 1e-4, (
                f"{case.name}: {far} pixels differ by more than 1e-3 (at most {diff.max():.2g})")
            compared.append(case.name)
    finally:
        backend.close()
    assert compared, "the folder has shaders for no case"


@pytest.mark.parametrize("folder", MISTAKE_DIRS, ids=[p.name for p in MISTAKE_DIRS])
def test_each_mistake_is_failed_and_diagnosed(folder, tmp_path):
    results = _grade(folder, tmp_path)
    failed = [r for r in results["records"] if r["status"] in ("failed", "error")]
    assert failed, "the mistake passed every case"
    named = likely_mistakes(results["records"])
    assert folder.name in named, f"diagnosed as {named}"
    # Another mistake may be named beside it only where it gives the very same image
    # (reflect-sign and view-vector-sign always do; normal-world-matrix and
    # normal-translated do on an object without translation), or where more of the passing cases rule it out than
    # failures name it, as grading's own pass over them does (_rule_out_by_passes; not run here, to keep this fast)
    by_id = {m.id: m for m in MISTAKES}
    cases = {c.name: c for c in CASES}
    for other in set(named) - {folder.name}:
        naming = [r for r in failed if other in [m["id"] for m in r.get("diagnosis", {}).get("mistakes", [])]]
        same = all(np.allclose(np.nan_to_num(render_variant(cases[r["case"]].scene, by_id[folder.name])),
                               np.nan_to_num(render_variant(cases[r["case"]].scene, by_id[other])), atol=1e-9)
                   for r in naming)  # fmt: skip
        if not same:
            modes = {r.get("shading") for r in naming}
            passes = [cases[r["case"]] for r in results["records"] if r["status"] == "passed" and r.get("shading") in modes]
            ruling = sum(bool(mistakes_shown(c, [by_id[other]], grading_expectation(c.scene, mesh_expectation(c.scene))))
                         for c in passes)  # fmt: skip
            assert ruling > len(naming), (other, [r["case"] for r in naming])


def test_terms_tell_which_term_is_wrong(tmp_path):
    cases = [c for c in CASES if c.name in ("04_specular_plane", "05_sphere_phong")]
    results = _grade(ROOT / "shaders" / "mistakes" / "blinn-phong", tmp_path, cases, terms=True)
    for record in results["records"]:
        terms = record["diagnosis"]["terms"]
        assert terms["ambient"] == "ok" and terms["diffuse"] == "ok" and terms["specular"] == "wrong", terms
        assert record["diagnosis"]["sentence"].startswith("It looks like Blinn-Phong's half vector")
    scores = rubric(results["records"])
    assert scores["ambient"]["score"] == 1.0 and scores["diffuse"]["score"] == 1.0
    assert scores["specular"]["score"] == 0.0 and "blinn-phong" in scores["specular"]["feedback"]


def test_a_correct_render_names_no_mistake():
    case = next(c for c in CASES if c.name == "11_high_exponent_sphere")
    exp = mesh_expectation(case.scene)
    assert diagnose_mistakes(case, exp.image.astype(np.float32), exp) == []


def test_what_a_case_cannot_tell_is_rendered_once_and_shared_through_a_folder(tmp_path, monkeypatch):
    """The diagnosis renders a mistake the case cannot tell (its image the expected one, without NaN) once per
    expectation, in the process and for the processes of a batch through a folder; what it names is the same."""
    from conformance.grading import diagnosis

    case = next(c for c in CASES if c.name == "05_sphere_phong")
    exp = mesh_expectation(case.scene)
    rendered = render_variant(case.scene, next(m for m in MISTAKES if m.id == "missing-specular"), exp.raster)
    renders = []
    counted = lambda scene, v, raster=None: renders.append(v.id) or render_variant(scene, v, raster)
    monkeypatch.setattr(diagnosis, "render_variant", counted)
    monkeypatch.setattr(diagnosis, "_TELLABLE", {})
    monkeypatch.setattr(diagnosis, "_TELLABLE_FOLDER", [])
    diagnosis.remember_tellable_in(tmp_path / "shared")
    first = diagnose_mistakes(case, rendered, exp)
    every, renders[:] = list(renders), []
    assert "missing-specular" in [m["id"] for m in first] and len(every) == len(MISTAKES)
    untellable = {m for m, tells in next(iter(diagnosis._TELLABLE.values())).items() if not tells}
    assert untellable and "missing-specular" not in untellable
    assert diagnose_mistakes(case, rendered, exp) == first and set(renders) == set(every) - untellable
    # another process of the batch: nothing in its memory, the folder's file read
    monkeypatch.setattr(diagnosis, "_TELLABLE", {})
    renders[:] = []
    assert diagnose_mistakes(case, rendered, exp) == first and set(renders) == set(every) - untellable
    assert len(list((tmp_path / "shared").glob("*.json"))) == 1


HANG_FRAG = (ROOT / "shaders" / "reference" / "phong.frag").read_text().replace(
    "void main()",
    "float burn(vec2 s)\n{\n\tfloat a = 0.0;\n"
    + "".join(f"\tfor (int i = 0; i < 60000; i++) a += sin(s.x * float(i) + {n}.0) * cos(s.y * float(i) + a);\n" for n in range(8))
    + "\treturn a;\n}\n\nvoid main()",
).replace("fs_out_col = vec4(", "fs_out_col = vec4(vec3(burn(vs_out_tex0) * 1e-30) + ")


def test_a_batch_completes_around_a_hang_and_a_compile_error(tmp_path, monkeypatch):
    _gl(ROOT / "shaders" / "reference").close()  # skip early where there is no GL
    hang = tmp_path / "subs" / "hangs"
    broken = tmp_path / "subs" / "does-not-compile"
    for folder, frag in ((hang, HANG_FRAG), (broken, "#version 330 core\nout vec4 fs_out_col;\nvoid main() { oops }\n")):
        folder.mkdir(parents=True)
        (folder / "phong.vert").write_text((ROOT / "shaders" / "reference" / "phong.vert").read_text())
        (folder / "phong.frag").write_text(frag)
    mistakes = [ROOT / "shaders" / "mistakes" / m for m in
                ("blinn-phong", "missing-ambient", "no-ndl-guard", "normal-world-matrix", "no-texture", "reflect-sign")]  # fmt: skip
    subs = [*CORRECT_DIRS, *mistakes, hang, broken]
    assert len(subs) >= 12
    out = tmp_path / "grades"
    globs = ["04_*", "09_*", "12_*", "13_*"]
    status = grade_batch(subs, out, ROOT / "cases", globs, jobs=2, timeout=3, quiet=True)
    assert status == 0
    rows = {r["submission"]: r for r in csv.DictReader((out / "summary.csv").open())}
    assert len(rows) == len(subs)
    for folder in CORRECT_DIRS:
        assert rows[folder.name]["score"] == "1.000", rows[folder.name]
    for m in mistakes:
        assert m.name in rows[m.name]["mistakes"].split(), rows[m.name]
    assert rows["hangs"]["score"] == "0.000" and "timeout" in rows["hangs"]["feedback"]
    assert rows["does-not-compile"]["score"] == "0.000" and "compile error" in rows["does-not-compile"]["feedback"]
    hang_results = json.loads((out / "hangs" / "results.json").read_text())
    assert all(r["reason"].startswith("timeout") for r in hang_results["records"] if r["status"] == "error")
    page = (out / "summary.html").read_text()
    assert page.count("<tr>") == len(subs) + 1 and "blinn-phong" in page
    # graded on a snapshot of the cases taken when the batch began (a reviewer's edit mid-batch split the summary)
    assert {p.name for p in (out / ".cases").glob("*.toml")} == {p.name for p in (ROOT / "cases").glob("*.toml")}
    assert {r["case_file"] for r in hang_results["records"]} <= {str(p) for p in (out / ".cases").glob("*.toml")}
    # regrading one submission into the same folder keeps the others in the summary (a reviewer lost them);
    # started beside a student's folder called numpy, its processes import nothing from there (a reviewer's ran)
    (tmp_path / "subs" / "numpy").mkdir()
    (tmp_path / "subs" / "numpy" / "__init__.py").write_text("raise SystemExit('imported from the cwd')\n")
    monkeypatch.chdir(tmp_path / "subs")
    assert grade_batch([ROOT / "shaders" / "reference"], out, ROOT / "cases", globs, jobs=1, timeout=3, quiet=True) == 0
    again = {r["submission"]: r for r in csv.DictReader((out / "summary.csv").open())}
    assert again.keys() == rows.keys() and again["hangs"]["score"] == "0.000" and again["reference"]["score"] == "1.000"
    assert (out / "summary.html").read_text().count("earlier batch</small>") == len(subs) - 1


def _pytest(args, cwd, timeout=600):
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args], check=False, cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)  # fmt: skip


def test_pytest_plugin_passes_the_reference(tmp_path):
    _gl(ROOT / "shaders" / "reference").close()
    # Grading runs no conftest.py and collects nothing from the folders: a reviewer's conftest.py in another
    # student's folder swapped the shaders being graded (pytest reads those of test* folders before collecting).
    for folder in ("mallory", "testmallory", "."):
        (tmp_path / folder).mkdir(exist_ok=True)
        (tmp_path / folder / "conftest.py").write_text(f"open({str(tmp_path / 'imported')!r}, 'w').close()\n")
    (tmp_path / "mallory" / "test_x.py").write_text("def test_x():\n    pass\n")
    proc = _pytest(["--conformance-shaders", str(ROOT / "shaders" / "reference"), "--conformance-report",
                    str(tmp_path / "report"), "-q"], tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stdout[-3000:]
    assert f"{len(CASES)} passed" in proc.stdout
    assert (tmp_path / "report" / "results.json").is_file() and (tmp_path / "report" / "index.html").is_file()
    assert not (tmp_path / "imported").exists()
    # The terminal counts the cases as collected, and node ids name the folder (they began with "::").
    proc = _pytest(["--collect-only", "-q", f"--conformance-shaders={ROOT / 'shaders' / 'reference'}"], tmp_path)
    assert f"{len(CASES)} tests collected" in proc.stdout, proc.stdout[-2000:]
    assert "\nconformance[reference]::05_sphere_phong\n" in proc.stdout
    proc = _pytest(["-v", "-k", "05_sphere", f"--conformance-shaders={ROOT / 'shaders' / 'reference'}",
                    "--conformance-report", str(tmp_path / "report")], tmp_path)  # fmt: skip
    assert f"collected {len(CASES)} items / {len(CASES) - 1} deselected / 1 selected" in proc.stdout
    assert "\nconformance[reference]::05_sphere_phong PASSED" in proc.stdout, proc.stdout[-2000:]


def test_pytest_plugin_names_the_mistake_from_the_ini_file(tmp_path):
    _gl(ROOT / "shaders" / "reference").close()
    (tmp_path / "pytest.ini").write_text(
        f"[pytest]\nconformance_shaders = {ROOT / 'shaders' / 'mistakes' / 'normal-world-matrix'}\n"
        f"conformance_report = {tmp_path / 'report'}\n"
    )
    proc = _pytest(["-q"], tmp_path)
    assert proc.returncode == 1
    out = proc.stdout
    assert "FAILED" in out and "12_nonuniform_scale" in out
    assert "mistake:   normal-world-matrix" in out
    for label in ("case:", "catches:", "verdict:", "metrics:", "summary:", "feedback:", "images:"):
        assert label in out
    assert "Traceback" not in out and "def runtest" not in out  # the verdict, not our stack


def test_pytest_plugin_reads_the_ini_files_paths_from_its_folder(tmp_path):
    """A student's repository: pytest started in a subfolder finds pytest.ini above, and its relative paths
    start there (a reviewer's resolved them from where pytest started: not found, one failure per case)."""
    import shutil

    _gl(ROOT / "shaders" / "reference").close()
    repo = tmp_path / "repo"
    shutil.copytree(ROOT / "shaders" / "reference", repo / "shaders")
    (repo / "cases").mkdir()
    shutil.copy(ROOT / "cases" / "05_sphere_phong.toml", repo / "cases")
    (repo / "pytest.ini").write_text("[pytest]\nconformance_shaders = shaders\nconformance_cases = cases\n"
                                     "conformance_report = report\n")  # fmt: skip
    proc = _pytest(["-q"], repo / "shaders")
    assert proc.returncode == 0 and "1 passed" in proc.stdout, proc.stdout[-2000:]
    for name in ("phong.vert", "phong.frag"):  # a repository without Phong shaders
        (repo / "shaders" / name).unlink()
    shutil.copy(ROOT / "cases" / "06_sphere_gouraud.toml", repo / "cases")
    proc = _pytest(["-q"], repo)
    assert "conformance: 1 case skipped: " in proc.stdout and "1 passed, 1 skipped" in proc.stdout, proc.stdout[-2000:]
    assert (repo / "report" / "results.json").is_file()


def test_pytest_plugin_says_once_what_the_whole_session_lacks(tmp_path):
    """A bad profile or shader folder is one usage error, not a traceback in every test (13 831 lines)."""
    (tmp_path / "repo").mkdir()
    (tmp_path / "repo" / "pytest.ini").write_text(f"[pytest]\nconformance_shaders = {ROOT / 'shaders' / 'reference'}\n"
                                                  "conformance_profile = course.toml\n")  # fmt: skip
    proc = _pytest(["-q"], tmp_path / "repo")
    assert proc.returncode == 4, proc.stdout[-2000:]  # pytest's usage error
    assert proc.stderr.count("binding profile") == 1 and "course.toml" in proc.stderr and "Traceback" not in proc.stderr
    empty = tmp_path / "elsewhere" / "empty"
    empty.mkdir(parents=True)
    proc = _pytest(["-q", "--conformance-shaders", str(empty)], empty.parent)  # no ini file there
    assert proc.returncode == 4 and proc.stderr.count("no shaders found") == 1


def test_pytest_plugin_stays_out_of_the_way(tmp_path):
    (tmp_path / "test_x.py").write_text("def test_x():\n    assert True\n")
    proc = _pytest(["-q"], tmp_path)
    assert proc.returncode == 0 and "1 passed" in proc.stdout


@pytest.mark.parametrize("mistake, case_name", [("provoking-first", "07_sphere_flat"),
                                                ("half-pixel-shift", "05_sphere_phong"),
                                                ("half-pixel-shift-top-left", "02_diffuse_directional_plane"),
                                                ("half-pixel-shift-x", "13_texture_modulation"),
                                                ("half-pixel-shift-y", "05_sphere_phong"),
                                                ("texture-srgb-decoded", "13_texture_modulation"),
                                                ("texture-half-texel", "26_flat_translated_linear_texture"),
                                                ("image-transposed", "05_sphere_phong"),
                                                ("image-one-row-down", "05_sphere_phong"),
                                                ("image-one-column-left", "02_diffuse_directional_plane"),
                                                ("texture-wrap-swapped", "14_mesh_torus")])  # fmt: skip
def test_a_ports_own_mistakes_are_diagnosed(mistake, case_name):
    """Mistakes of a port's rasteriser that no GLSL shader can make (a reviewer's port: flat shading from the first
    vertex, Direct3D 9's pixel centres; a port engineer's ray caster through (col, row), its x alone off, a
    transposed image, the other wrap) are named from the image alone."""
    case = next(c for c in CASES if c.name == case_name)
    variant = next(m for m in MISTAKES if m.id == mistake)
    assert not variant.in_glsl
    image = render_variant(case.scene, variant).astype(np.float32)
    exp = mesh_expectation(case.scene)
    assert judge(image, exp).status == "failed"
    assert mistake in [m["id"] for m in diagnose_mistakes(case, image, exp)]
    # a student is not told a port's fix ("index the image [row, col]") for what no render of theirs shows
    assert (mistake in [m["id"] for m in diagnose_mistakes(case, image, exp, graded=True)]) == variant.graded


@pytest.mark.parametrize("shift", ["column-right", "row-down"])
def test_an_image_moved_by_a_pixel_is_named_whatever_its_new_border_shows(shift):
    """A port's column shift on case 02, whose plane runs off the image, showed the background in column 0 where
    the variant's image shows the plane: 117 of its 202 failing pixels were explained, and nothing was named."""
    case = next(c for c in CASES if c.name == "02_diffuse_directional_plane")
    exp = mesh_expectation(case.scene)
    image = exp.image.astype(np.float32)
    moved = np.empty_like(image)
    moved[...] = case.scene.background
    if shift == "column-right":
        moved[:, 1:] = image[:, :-1]
    else:
        moved[1:] = image[:-1]
    assert judge(moved, exp).status == "failed"
    assert f"image-one-{shift}" in [m["id"] for m in diagnose_mistakes(case, moved, exp)]


def test_a_ports_mistake_of_the_whole_image_is_named_on_a_coloured_background():
    """A port reviewer's sRGB-encoded image of case 22, whose background is not black, was told only that the
    background is another colour: the encoded background hid the encoded object."""
    from types import SimpleNamespace

    from conformance.cli import _geometry

    case = next(c for c in CASES if c.name == "22_background_clamped_texture")
    exp = mesh_expectation(case.scene)
    x = np.clip(exp.image, 0.0, 1.0)
    encoded = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055).astype(np.float32)
    (found,) = _geometry(case, SimpleNamespace(image=encoded), exp)
    assert found["id"] == "srgb-curve-output" and found["description"].endswith(", the background too")
    cleared = np.where(exp.coverage[..., None], exp.image, 0.0)  # a background of another colour alone stays that
    assert [m["id"] for m in _geometry(case, SimpleNamespace(image=cleared), exp)] == ["background"]
    # a mistake of the object beside a background of another colour: both said, the background's fix kept
    encoded_object = np.where(exp.coverage[..., None], encoded, 0.0)
    assert [m["id"] for m in _geometry(case, SimpleNamespace(image=encoded_object), exp)] == ["srgb-curve-output",
                                                                                             "background"]


def test_cracks_along_edges_between_triangles_are_named():
    """A port reviewer's tie rule gave a centre exactly on an edge to neither triangle: the background showed along
    a plane's diagonals (1.35 % of it, beyond the coverage diagnosis's 1 %), and nothing was named."""
    from conformance.grading.diagnosis import diagnose_cracks

    case = next(c for c in CASES if c.name == "02_diffuse_directional_plane")
    exp = mesh_expectation(case.scene)
    tri, background = exp.triangle, np.asarray(case.scene.background)
    edge = np.zeros(tri.shape, dtype=bool)
    edge[:, 1:] = (tri[:, 1:] != tri[:, :-1]) & (tri[:, 1:] >= 0) & (tri[:, :-1] >= 0)
    cracked = exp.image.copy()
    cracked[edge & (exp.mask == 0)] = background
    found = diagnose_cracks(cracked, exp, background)
    assert found["id"] == "cracks" and found["evidence"]["failing_pixels"] == int((edge & (exp.mask == 0)).sum()) > 100
    inside = np.argwhere((tri >= 0) & ~edge & (exp.mask == 0))[len(tri) // 2]
    cracked[tuple(inside)] = background  # a background pixel inside a triangle is no crack
    assert diagnose_cracks(cracked, exp, background) is None


def _swapped_filter(scene):
    texture = replace(scene.texture, filter="nearest" if scene.texture.filter == "linear" else "linear")
    return mesh_expectation(replace(scene, texture=texture)).image


@pytest.mark.parametrize("mistake, case_name, make", [
    ("texture-filter-swapped", "13_texture_modulation", _swapped_filter),
    ("texture-filter-swapped", "15_plane_gouraud_texture", _swapped_filter),
    ("output-8bit", "05_sphere_phong", lambda scene: np.round(mesh_expectation(scene).image * 255) / 255),
    ("output-8bit", "19_wide_viewport", lambda scene: np.round(mesh_expectation(scene).image * 255) / 255),
])  # fmt: skip
def test_a_ports_texture_filter_and_8_bit_output_are_named(mistake, case_name, make):
    """A port-checker's nearest-for-linear filter and 8-bit output failed with no likely cause. The images are made
    here without the variant's model: the reference with the other filter, the reference rounded to 8 bits."""
    case = next(c for c in CASES if c.name == case_name)
    assert not next(m for m in MISTAKES if m.id == mistake).in_glsl
    image, exp = make(case.scene).astype(np.float32), mesh_expectation(case.scene)
    assert judge(image, exp).status == "failed"
    assert [m["id"] for m in diagnose_mistakes(case, image, exp)] == [mistake]


def test_a_runaway_loop_is_told_as_one(tmp_path):
    """A reviewer's `while (k < n)` without `++k`: llvmpipe stops the loop after many iterations, the render takes
    seconds and the image it leaves was named reflect-sign."""
    folder = tmp_path / "runaway"
    folder.mkdir()
    (folder / "phong.vert").write_text((ROOT / "shaders" / "reference" / "phong.vert").read_text())
    source = (ROOT / "shaders" / "reference" / "phong.frag").read_text()
    highlight = "float si = pow(clamp(dot(e, r), 0.0f, 1.0f), specular_power);"
    assert highlight in source
    (folder / "phong.frag").write_text(source.replace(highlight, "float x = clamp(dot(e, r), 0.0f, 1.0f); float si = 1.0; "
                                                      "int k = 0; while (k < int(specular_power)) { si *= x; si += 1e-7; }"))
    cases = [c for c in CASES if c.name == "04_specular_plane"]
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert record["status"] == "failed"
    assert record["diagnosis"]["sentence"].startswith("The render took ") and record["diagnosis"]["mistakes"] == []
    # Its image tells nothing of the terms (a teacher's loop in pow() cost ambient 12/21, diffuse 11/20), and the
    # sentence, the same for every case, is grouped as one (the seconds made each one unique).
    assert record["diagnosis"]["runaway_seconds"] > 0 and " s," not in record["diagnosis"]["sentence"]
    items = rubric([record])
    assert all(items[term]["score"] is None and "ran away" in items[term]["feedback"]
               for term in ("ambient", "diffuse", "specular"))  # fmt: skip
    assert items["Phong"]["score"] == 0


def test_a_runaway_loop_whose_image_comes_out_right_is_a_warning_at_the_head_of_its_row(tmp_path):
    """The same loop on a case with Ks = 0 draws the right image, slowly. Time alone cannot tell it from a correct
    long loop (pow as a loop of 20 000 iterations takes as long), so the case passes; the warning says what it may
    be and heads the summary's row, where a teacher's endless loop had shown only among the warnings."""
    import json

    from conformance.grading.batch import _row, write_summary

    folder = tmp_path / "runaway"
    folder.mkdir()
    (folder / "phong.vert").write_text((ROOT / "shaders" / "reference" / "phong.vert").read_text())
    source = (ROOT / "shaders" / "reference" / "phong.frag").read_text()
    highlight = "float si = pow(clamp(dot(e, r), 0.0f, 1.0f), specular_power);"
    (folder / "phong.frag").write_text(source.replace(highlight, "float x = clamp(dot(e, r), 0.0f, 1.0f); float si = 1.0; "
                                                      "int k = 0; while (k < int(specular_power)) { si *= x; si += 1e-7; }"))
    (case,) = [c for c in CASES if c.name == "02_diffuse_directional_plane"]
    assert not np.any(case.scene.material.Ks)
    for shaders, warned in ((folder, True), (ROOT / "shaders" / "reference", False)):
        results = _grade(shaders, tmp_path / shaders.name, [case])
        (record,) = results["records"]
        assert record["status"] == "passed"
        runaway = [w for w in record["info"].get("warnings", []) if w.startswith("runaway loop?")]
        assert bool(runaway) == warned, record["info"]
        (tmp_path / shaders.name / "results.json").write_text(json.dumps(results))
        row = _row(shaders.name, tmp_path / shaders.name, None)
        assert row["score"] == 1.0 and row["headline"].startswith("runaway loop?") == warned, row["headline"]
        page, _ = write_summary([row], tmp_path / shaders.name)
        assert page.read_text().count("runaway loop?") == warned  # once: as the headline, not again as a warning


def test_what_another_driver_may_draw_otherwise_heads_the_row_of_a_submission_that_passes(tmp_path):
    """A highlight clamped after pow of the bare dot: Mesa's NaN for a negative base clamps to 0, the lab's value,
    so every case passes here, and another driver may draw anything. A teacher reviewer's scored 100 % with an
    empty headline and the warning only among the others; it heads the row now, said once on the page."""
    from conformance.grading.batch import _row, write_summary
    from conformance.grading.glsl import NEGATIVE_POWER

    folder = _edited(tmp_path, "pow-of-the-bare-dot", {"float si = pow(clamp(dot(e, r), 0.0f, 1.0f), specular_power);":
                                                       "float si = clamp(pow(dot(e, r), specular_power), 0.0f, 1.0f);"})
    (case,) = [c for c in CASES if c.name == "05_sphere_phong"]
    for shaders, warned in ((folder, True), (ROOT / "shaders" / "reference", False)):
        results = _grade(shaders, tmp_path / shaders.name, [case])
        (record,) = results["records"]
        assert record["status"] == "passed", record.get("reason")
        (tmp_path / shaders.name / "results.json").write_text(json.dumps(results))
        row = _row(shaders.name, tmp_path / shaders.name, None)
        assert row["score"] == 1.0 and (NEGATIVE_POWER in row["headline"]) == warned, row["headline"]
        assert bool(row["headline"]) == warned, row["headline"]
        page, _ = write_summary([row], tmp_path / shaders.name)
        assert page.read_text().count(NEGATIVE_POWER) == warned  # as the headline, not again among the warnings


def test_one_slow_draw_is_not_taken_for_a_runaway_loop(tmp_path):
    """llvmpipe's first draw of a program compiles it, and a loaded machine stretches any draw: a teacher's loop-free
    shaders drawn in 0.1-0.3 s were told they had a runaway loop, on cases that changed with the load. Here the first
    draw of the case is reported as taking a second; the wrong shader is still diagnosed as its mistake."""
    backend = _gl(ROOT / "shaders" / "mistakes" / "blinn-phong")
    draw, drawn = backend.render, set()

    def render(case, kind):
        result = draw(case, kind)
        if case.name not in drawn:
            drawn.add(case.name)
            result.seconds["render"] = 1.0
        return result

    backend.render = render
    run = grading_run(backend, tmp_path / "out")
    run.case(next(c for c in CASES if c.name == "13_texture_modulation"))
    (record,) = run.close()["records"]
    assert record["status"] == "failed"
    assert [m["id"] for m in record["diagnosis"]["mistakes"]][:1] == ["blinn-phong"], record["diagnosis"]["sentence"]


COVERAGE_CASES = ["05_sphere_phong", "07_sphere_flat", "11_high_exponent_sphere", "12_nonuniform_scale",
                  "16_mesh_torus_flat", "20_flat_directional_scaled", "21_gouraud_light_behind"]  # fmt: skip


@pytest.mark.parametrize("case_name", COVERAGE_CASES)
def test_a_port_that_covers_other_pixels_is_told_so(case_name, monkeypatch):
    """A port-checker's rasteriser with 4 sub-pixel bits failed 1-62 outline pixels per case with no cause given.
    Here the reference rasterises with 4 bits (its shading unchanged): the failure is named coverage, and no known
    mistake's image that fails the case is taken for coverage before the mistake itself is named."""
    from conformance.grading.diagnosis import diagnose_coverage, diagnose_outline
    from reference_impl import raster

    case = next(c for c in CASES if c.name == case_name)
    exp = mesh_expectation(case.scene)
    monkeypatch.setattr(raster, "SUBPIXEL", 16)
    image = mesh_expectation(case.scene, dtype=np.float32).image
    monkeypatch.undo()
    assert judge(image, exp).status == "failed"
    assert diagnose_mistakes(case, image, exp) == [] and diagnose_coverage(image, exp)["id"] == "coverage"
    assert diagnose_outline(image, exp, np.zeros(3)) is None  # a tie decided otherwise is not a moved object
    for mistake in MISTAKES:
        shown = render_variant(case.scene, mistake, exp.raster).astype(np.float32)
        if judge(shown, exp).status == "failed" and diagnose_coverage(shown, exp):
            assert mistake.id in [m["id"] for m in diagnose_mistakes(case, shown, exp)], mistake.id


def test_an_object_drawn_elsewhere_is_told_so_not_charged_to_the_terms():
    """A teacher's vertices moved by gl_VertexID were told every term is wrong: pixels outside the outline show the
    object, which no lighting can do. Right geometry with wrong lighting, and a port's coverage, are not told so."""
    from conformance.grading.diagnosis import blamed_terms, diagnose_outline

    case = next(c for c in CASES if c.name == "05_sphere_phong")
    exp = mesh_expectation(case.scene)
    black = np.zeros(3)
    moved = np.roll(exp.image, 2, axis=1)  # two pixels to the right
    found = diagnose_outline(moved, exp, black)
    assert found["id"] == "outline" and found["evidence"]["drawn_outside"] > 100
    assert blamed_terms({"mistakes": [found]}) == set()
    assert diagnose_outline(exp.image * 0.5, exp, black) is None  # the lighting, not the geometry
    assert diagnose_outline(exp.image, exp, black) is None
    coloured = next(c for c in CASES if c.name == "22_background_clamped_texture")
    exp22 = mesh_expectation(coloured.scene)  # a port's half-float target, on a coloured background (a diff review)
    half = exp22.image.astype(np.float16).astype(np.float32)
    assert diagnose_outline(half, exp22, np.asarray(coloured.scene.background)) is None
    for mistake in MISTAKES:  # a known mistake of the lighting or the texture leaves the outline where it is
        if mistake.terms != () or mistake.id in ("no-texture", "texture-v-flipped", "texture-uv-swapped"):
            assert diagnose_outline(render_variant(case.scene, mistake, exp.raster), exp, black) is None, mistake.id


def test_an_ambient_written_with_kd_is_charged_to_the_ambient_term_alone(tmp_path):
    """A teacher's La * Kd ambient: zeroing Kd took that ambient away with the diffuse light, and the diffuse item
    was charged as well as the ambient one."""
    folder = tmp_path / "ambient-kd"
    folder.mkdir()
    (folder / "phong.vert").write_text((ROOT / "shaders" / "reference" / "phong.vert").read_text())
    source = (ROOT / "shaders" / "reference" / "phong.frag").read_text()
    assert "vec3 ambient = La * Ka;" in source
    (folder / "phong.frag").write_text(source.replace("vec3 ambient = La * Ka;", "vec3 ambient = La * Kd;"))
    cases = [c for c in CASES if c.name == "05_sphere_phong"]
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert record["status"] == "failed"
    assert record["diagnosis"]["terms"] == {"ambient": "wrong", "diffuse": "ok", "specular": "ok"}
    assert "The ambient light is La * Kd: it is La * Ka." in record["diagnosis"]["sentence"]


def _edited(tmp_path, name, replacements: dict, mode="phong", keep=("phong",), edited_stage="frag"):
    """A submission of the reference's ``keep`` shaders with ``replacements`` made in ``mode``'s ``edited_stage``
    shader."""
    folder = tmp_path / name
    folder.mkdir()
    for m in keep:
        for stage in ("vert", "frag"):
            source = (ROOT / "shaders" / "reference" / f"{m}.{stage}").read_text()
            if m == mode and stage == edited_stage:
                for old, new in replacements.items():
                    assert old in source, old
                    source = source.replace(old, new)
            (folder / f"{m}.{stage}").write_text(source)
    return folder


def test_a_gouraud_highlight_written_with_kd_is_charged_to_the_specular_term_where_ks_is_zero_too(tmp_path):
    """A teacher's Gouraud Ls * Kd: case 15 (Ks = 0) was told "the diffuse term is wrong", and the specular item
    "the shaders never use Ks" though the Phong ones, passing, do."""
    folder = _edited(tmp_path, "gouraud-kd", {"specular = Ls * Ks *": "specular = Ls * Kd *"}, mode="gouraud",
                     keep=("phong", "gouraud"), edited_stage="vert")  # fmt: skip
    cases = [c for c in CASES if c.name in ("05_sphere_phong", "15_plane_gouraud_texture", "23_gouraud_directional_highlight")]
    records = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    by_case = {r["case"]: r for r in records}
    assert by_case["05_sphere_phong"]["status"] == "passed"
    plane = by_case["15_plane_gouraud_texture"]
    assert plane["status"] == "failed" and plane["diagnosis"]["terms"]["diffuse"] == "ok"
    assert "The specular light is Ls * Kd: it is Ls * Ks, which is 0 in this case." in plane["diagnosis"]["sentence"]
    scores = rubric(records)
    assert scores["diffuse"]["score"] == 1
    assert scores["specular"]["feedback"] == ("1 of 2 specular cases fail: the Gouraud shaders never use Ks. The "
                                              "specular light is Ls * Kd: it is Ls * Ks.")  # fmt: skip


def test_fragments_discarded_where_the_light_does_not_reach_are_named(tmp_path):
    """A teacher's ``if (ndl <= 0.0) discard;`` was told "the ambient term is wrong" (case 05), and, where the far
    side of the sphere shows through (case 10), that all three terms were."""
    folder = _edited(tmp_path, "discard", {"	float di = clamp(": "	if (ndl <= 0.0) discard;\n	float di = clamp("})
    cases = [c for c in CASES if c.name in ("01_ambient_only", "05_sphere_phong", "10_light_behind_sphere")]
    records = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    failed = [r for r in records if r["status"] == "failed"]
    assert {r["case"] for r in failed} == {"05_sphere_phong", "10_light_behind_sphere"}
    named = {r["case"]: [m["id"] for m in r["diagnosis"]["mistakes"]] for r in failed}
    # where only the background shows, the ambient term left out of those pixels looks the same (a teacher's)
    assert named == {"05_sphere_phong": ["ambient-inside-guard"], "10_light_behind_sphere": ["discarded"]}, named
    said = {r["case"]: r["diagnosis"]["sentence"] for r in failed}
    assert "the ambient term is added inside the ndl > 0 test (or the fragments there are discarded)" in said[
        "05_sphere_phong"]
    assert "(ndl <= 0) are discarded: the far side of the object behind them shows through" in said[
        "10_light_behind_sphere"]
    scores = rubric(records)
    feedback = scores["ambient"]["feedback"]
    assert "(ambient-inside-guard)" in feedback and "or the fragments there are discarded" in feedback, feedback
    assert scores["diffuse"]["score"] == scores["specular"]["score"] == 1  # the pixels lose their ambient light


def test_lit_fragments_discarded_charge_no_term_and_the_discard_is_warned_of(tmp_path):
    """A teacher reviewer's discard of dark texels lost the ambient item, which only unlit fragments discarded
    (ndl <= 0: no light but the ambient) should cost; the discard itself was named nowhere."""
    texel = "texture(texImage, vs_out_tex0.st)"
    folder = _edited(tmp_path, "dark-texels", {f"1) * {texel};": f"1) * {texel};\n	if (dot({texel}.rgb, vec3(1)) < 1.5) discard;"})
    cases = [c for c in CASES if c.name in ("05_sphere_phong", "13_texture_modulation")]
    records = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    (failed,) = [r for r in records if r["status"] == "failed"]
    assert failed["case"] == "13_texture_modulation"  # its blue cells show the background
    assert [m["id"] for m in failed["diagnosis"]["mistakes"]] == ["discarded"], failed["diagnosis"]
    scores = rubric(records)
    assert scores["ambient"]["score"] == scores["diffuse"]["score"] == scores["specular"]["score"] == 1, scores
    assert scores["point light"]["score"] < 1
    warnings = {w for r in records for w in r["info"].get("warnings", [])}
    line = (folder / "phong.frag").read_text().splitlines().index(f"	if (dot({texel}.rgb, vec3(1)) < 1.5) discard;") + 1
    assert any(w.startswith(f"phong.frag:{line}: {DISCARDS}") for w in warnings), warnings


def test_nan_from_a_noperspective_varying_is_named_for_it(tmp_path):
    """A teacher reviewer's Gouraud lighting varying declared noperspective came out NaN on the two planes whose
    triangles llvmpipe clips at the viewport's sides, and the student was told to look for a division by 0."""
    folder = tmp_path / "noperspective"
    folder.mkdir()
    for stage, storage in (("vert", "out"), ("frag", "in")):
        source = (ROOT / "shaders" / "reference" / f"gouraud.{stage}").read_text()
        (folder / f"gouraud.{stage}").write_text(source.replace(f"{storage} vec3 vs_out_light;",
                                                                f"noperspective {storage} vec3 vs_out_light;"))  # fmt: skip
    for stage in ("vert", "frag"):
        (folder / f"phong.{stage}").write_text((ROOT / "shaders" / "reference" / f"phong.{stage}").read_text())
    cases = [c for c in CASES if c.name == "15_plane_gouraud_texture"]
    (plane,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert plane["status"] == "error" and plane["reason"].startswith("NaN or infinite output"), plane["reason"]
    assert [m["id"] for m in plane["diagnosis"]["mistakes"]] == ["noperspective-varyings"]
    said = plane["diagnosis"]["sentence"]
    assert "(gouraud.frag:5): Mesa's clipper gets a noperspective varying wrong" in said and "division" not in said


def test_a_negative_output_is_named_and_charges_no_term(tmp_path):
    """A teacher's -vec4(...) in flat.frag came out black and was told all three terms were wrong."""
    folder = _edited(tmp_path, "negative", {"fs_out_col = vec4(": "fs_out_col = -vec4("}, mode="flat", keep=("flat",))
    cases = [c for c in CASES if c.name in ("07_sphere_flat", "16_mesh_torus_flat")]
    records = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert all([m["id"] for m in r["diagnosis"]["mistakes"]] == ["negative-output"] for r in records)
    scores = rubric(records)
    assert all(scores[item]["score"] == 1 for item in ("ambient", "diffuse", "specular"))
    assert "the colour written is negative on most of the object's pixels" in scores["flat"]["feedback"]


def test_absurd_values_one_term_makes_are_charged_to_it_alone(tmp_path):
    """A teacher's highlight times 1e38 was told no-lighting and charged the ambient and diffuse terms: its zeroed
    re-render has no absurd value, and the others are judged off the pixels float32 lost under it."""
    folder = _edited(tmp_path, "specular-1e38", {"specular = Ls * Ks * si;": "specular = Ls * Ks * si * 1e38;"})
    cases = [c for c in CASES if c.name == "05_sphere_phong"]
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert record["diagnosis"]["mistakes"] == []
    assert record["diagnosis"]["terms"] == {"ambient": "ok", "diffuse": "ok", "specular": "wrong"}
    assert "With Ks = 0 the absurd values are gone: they are the specular term's." in record["diagnosis"]["sentence"]


def test_a_diffuse_term_written_with_ks_is_charged_to_the_diffuse_term_alone(tmp_path):
    """A teacher's Ld * Ks diffuse, specular right: named kd-ks-swapped (whose Kd the shaders never read), and the
    specular item charged, because zeroing Ks took that diffuse light away with the highlight."""
    folder = _edited(tmp_path, "diffuse-ks", {"Ld * Kd *": "Ld * Ks *"})
    cases = [c for c in CASES if c.name == "05_sphere_phong"]
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert record["status"] == "failed" and record["diagnosis"]["mistakes"] == []
    assert record["diagnosis"]["terms"] == {"ambient": "ok", "diffuse": "wrong", "specular": "ok"}
    assert "The diffuse light is Ld * Ks: it is Ld * Kd." in record["diagnosis"]["sentence"]


@pytest.mark.parametrize("edit, charged, note", [
    ({"vec3 ambient = La * Ka;": "vec3 ambient = La * Ka * Kd;"}, "ambient", "The ambient light is La * Ka * Kd: it is La * Ka."),
    ({"specular = Ls * Ks * si;": "specular = Ls * Ks * Kd * si;"}, "specular",
     "The specular light is Ls * Ks * Kd: it is Ls * Ks."),
    ({"vec3 ambient = La * Ka;": "vec3 ambient = La * Ka * sqrt(Kd);"}, "ambient",
     "The ambient light changes with Kd too: it is La * Ka, without Kd."),
])  # fmt: skip
def test_a_term_multiplied_by_another_coefficient_as_well_is_charged_alone(tmp_path, edit, charged, note):
    """A teacher reviewer's La * Ka * Kd ambient was charged the diffuse item too (1/12), because zeroing Kd took
    that ambient light away with the diffuse light; so would a specular term multiplied by Kd."""
    folder = _edited(tmp_path, "as-well", edit)
    cases = [c for c in CASES if c.name == "05_sphere_phong"]
    records = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    (record,) = records
    assert record["status"] == "failed"
    assert record["diagnosis"]["terms"] == {t: "wrong" if t == charged else "ok" for t in ("ambient", "diffuse", "specular")}
    assert note in record["diagnosis"]["sentence"]
    # the term's own item says how it is written, too (it had said only "the ambient term is wrong")
    assert rubric(records)[charged]["feedback"].endswith(f"the {charged} term is wrong. {note}")


def test_lighting_the_compiler_removed_after_an_endless_loop_is_told_so(tmp_path):
    """A teacher reviewer's loop without ++i: Mesa dropped the code after it, every uniform was warned unused, and
    the student was told to write the terms the shader writes. The binding warning and the sentence now say that
    the code is there and never reaches the output, and where to look."""
    # the lighting inside a loop over one light whose counter never changes, as the reviewer's was
    folder = _edited(tmp_path, "endless", {
        "vec3 diffuse = Ld * Kd * di;": "vec3 diffuse = vec3(0);\n\tfor (int i = 0; i < 1; ) {\n"
                                        "\t\tif (di <= 0.0) { continue; }\n\t\tdiffuse += Ld * Kd * di;\n\t}"})  # fmt: skip
    cases = [c for c in CASES if c.name == "05_sphere_phong"]
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert record["status"] in ("failed", "error"), record["reason"]
    warnings = record["info"]["warnings"]
    assert any("uniform Ka is used in the code, but the compiler removed it" in w for w in warnings), warnings
    assert not any("uniform Ka is declared but unused" in w for w in warnings)
    if record["status"] == "error":
        # An endless loop is undefined behaviour: one CI run of 2026-12-17 got NaN at 22 of 30 970 pixels from
        # llvmpipe (every other run: none). Then the render is an error, and its diagnosis is the NaN's.
        assert record["reason"].startswith("NaN or infinite output"), record["reason"]
        return
    sentence = record["diagnosis"]["sentence"]
    assert "but the compiler removed that code" in sentence and "a loop that never ends" in sentence, sentence
    assert "never use" not in sentence and record["diagnosis"]["mistakes"] == []


def test_a_term_off_by_one_factor_everywhere_is_told_the_factor(tmp_path):
    """A teacher's diffuse / pi and (s + 2) / (2 pi) times the highlight were told only "the term is wrong"."""
    folder = _edited(tmp_path, "pbr", {"vec3 diffuse = Ld * Kd * di;": "vec3 diffuse = Ld * Kd * di / 3.14159265;",
                                       "specular = Ls * Ks * si;":
                                       "specular = Ls * Ks * si * (specular_power + 2.0) / 6.2831853;"})
    cases = [c for c in CASES if c.name == "05_sphere_phong"]
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    said = record["diagnosis"]["sentence"]
    assert "The diffuse light is 0.318 times the model's everywhere (1/pi: physically based shading" in said, said
    s = cases[0].scene.material.specular_power
    assert f"The specular light is {(s + 2) / (2 * np.pi):.3g} times the model's everywhere ((s + 2) / (2 pi)" in said
    # a term that is wrong in another way is given no factor
    folder = _edited(tmp_path, "abs", {"vec3 diffuse = Ld * Kd * di;": "vec3 diffuse = Ld * Kd * abs(dot(toLight, normal));"})
    (record,) = _grade(folder, tmp_path / "out2", [c for c in CASES if c.name == "10_light_behind_sphere"], terms=True)["records"]
    assert "times the model's everywhere" not in record["diagnosis"]["sentence"]
    # nor one the model lights alike everywhere (a plane under a directional light: any wrong term is one factor;
    # a diff reviewer's normal through MVP was told to drop a factor of 0.859)
    folder = _edited(tmp_path, "tilted", {"vec3 normal = normalize(vs_out_norm);": "vec3 normal = normalize(vs_out_norm + vec3(0.3, 0.0, 0.0));"})
    (record,) = _grade(folder, tmp_path / "out3", [c for c in CASES if c.name == "02_diffuse_directional_plane"], terms=True)["records"]
    assert record["status"] == "failed" and "times the model's everywhere" not in record["diagnosis"]["sentence"]


def test_a_gouraud_highlight_with_another_exponent_is_told_its_exponent(tmp_path):
    """A teacher's student changed the exponent in the Gouraud vertex shader alone and was told only that the
    specular term is wrong: the per-pixel fit of Phong does not hold where the powers are interpolated."""
    cases = [c for c in CASES if c.name == "06_sphere_gouraud"]
    s = cases[0].scene.material.specular_power
    power = "pow(clamp(dot(e, r), 0.0f, 1.0f), specular_power)"
    edits = {"plus-one": {power: power.replace("specular_power)", "specular_power + 1.0)")},
             "hard-coded": {power: power.replace("specular_power)", "32.0)")},
             "offset": {power: power.replace("dot(e, r)", "dot(e, r) + 0.05")}}  # fmt: skip
    said = {}
    for name, edit in edits.items():
        folder = _edited(tmp_path, name, edit, mode="gouraud", keep=("gouraud",), edited_stage="vert")
        (record,) = _grade(folder, tmp_path / f"out-{name}", cases, terms=True)["records"]
        assert record["status"] == "failed" and record["diagnosis"]["terms"]["specular"] == "wrong", record
        said[name] = record["diagnosis"]
    assert said["plus-one"]["specular_power"] == {"case": s, "fitted": s + 1}
    assert (f"The highlight looks like pow(..., {s + 1:g}, which is specular_power + 1) where specular_power is {s:g}"
            in said["plus-one"]["sentence"])
    assert said["hard-coded"]["specular_power"]["fitted"] == 32.0
    assert "specular_power" not in said["offset"] and "looks like pow" not in said["offset"]["sentence"]


def test_a_light_colour_taken_as_one_channel_is_told_so(tmp_path):
    """A teacher's Ls.r * Ks passed every case while the lights were grey; case 19's highlight is coloured, and the
    submission is told which channel it took. A term off by one factor in every channel is no such thing."""
    cases = [c for c in CASES if c.name == "19_wide_viewport"]
    folder = _edited(tmp_path, "ls-r", {"specular = Ls * Ks * si;": "specular = Ls.r * Ks * si;"})
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert record["status"] == "failed" and record["diagnosis"]["light_channel"] == {"specular": "r"}, record
    assert ("The specular light is the same in every channel, Ls.r: Ls is a colour, multiply by the whole vec3 "
            "(Ls * Ks).") in record["diagnosis"]["sentence"]
    folder = _edited(tmp_path, "half", {"specular = Ls * Ks * si;": "specular = 0.5 * Ls * Ks * si;"})
    (record,) = _grade(folder, tmp_path / "out2", cases, terms=True)["records"]
    assert "light_channel" not in record["diagnosis"] and "times the model's everywhere" in record["diagnosis"]["sentence"]


def test_a_reference_that_breaks_costs_the_student_nothing(tmp_path, monkeypatch):
    """A diff reviewer's: the suite's own failure on a case made an error record, which counted against the
    submission's mode and light. In grading it is a skip, with the reason."""
    from conformance.grading import grade

    real = grade._expectation

    def expectation(case, kind):
        if case.name == "03_diffuse_point_plane":
            raise np.linalg.LinAlgError("Singular matrix")
        return real(case, kind)

    monkeypatch.setattr(grade, "_expectation", expectation)
    cases = [c for c in CASES if c.name in ("02_diffuse_directional_plane", "03_diffuse_point_plane")]
    records = grade.grade_submission(ROOT / "shaders" / "reference", cases, tmp_path / "out")["records"]
    broken = next(r for r in records if r["case"] == "03_diffuse_point_plane")
    assert broken["status"] == "skipped" and "LinAlgError: Singular matrix" in broken["reason"]
    assert {r["status"] for r in records if r is not broken} == {"passed"}


def test_a_division_by_zero_is_told_first(tmp_path):
    """A teacher's x / (s - s) wrote finite values up to 1.3e36 on llvmpipe, and the student was told only that the
    ambient term was wrong. The diagnosis says first that the output is no lighting at all."""
    # by almost zero: 1e30 on every driver (by exactly zero, llvmpipe's values vary from run to run)
    folder = _edited(tmp_path, "by-zero", {"vs_out_tex0.st);": "vs_out_tex0.st) / (specular_power - specular_power + 1e-30);"})
    cases = [c for c in CASES if c.name == "04_specular_plane"]
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert record["status"] == "failed" and record["diagnosis"]["absurd_output"] > 1e6, record["reason"]
    assert record["diagnosis"]["sentence"].startswith("The output reaches "), record["diagnosis"]["sentence"]
    assert "a division by (almost) zero" in record["diagnosis"]["sentence"]


def test_removed_code_is_said_only_where_it_explains_every_failing_term(tmp_path):
    """A diff reviewer's ambient left out of the sum with reflect(l, n): the removed-code sentence had replaced the
    diagnosis and gone to every item, the specular one too. The ambient term, computed and left out, is told so
    ("compute with"), not "never use"."""
    folder = _edited(tmp_path, "combo", {"vec4(ambient + diffuse + specular, 1)": "vec4(diffuse + specular, 1)",
                                         "reflect(-toLight, normal)": "reflect(toLight, normal)"})  # fmt: skip
    cases = [c for c in CASES if c.name == "05_sphere_phong"]
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    diagnosis = record["diagnosis"]
    assert record["status"] == "failed" and "removed_code" not in diagnosis
    assert diagnosis["terms"]["ambient"] == "missing" and diagnosis["terms"]["specular"] == "wrong", diagnosis["terms"]
    assert "a loop that never ends" not in diagnosis["sentence"] and "never use" not in diagnosis["sentence"]
    assert "compute with Ka and La, but nothing computed from them reaches the colour output" in diagnosis["sentence"]


def test_a_texture_mistake_one_case_shows_charges_no_term(tmp_path):
    """A teacher's texture coordinate passed flat in the flat shaders spoilt case 16 alone, and was charged all three
    terms; with a white texture the case passes, so the lighting is right and the texture is what differs."""
    folder = _edited(tmp_path, "flat-uv", {}, mode="flat", keep=("flat",))
    for stage, old, new in (("vert", "out vec2 vs_out_tex0;", "flat out vec2 vs_out_tex0;"),
                            ("frag", "in vec2 vs_out_tex0;", "flat in vec2 vs_out_tex0;")):  # fmt: skip
        path = folder / f"flat.{stage}"
        assert old in path.read_text()
        path.write_text(path.read_text().replace(old, new))
    cases = [c for c in CASES if c.name == "16_mesh_torus_flat"]
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert record["status"] == "failed"
    assert set(record["diagnosis"]["terms"].values()) <= {"ok", "not in case"}
    assert record["diagnosis"]["sentence"].startswith("With a white texture the case passes")


def test_a_white_texture_that_clips_the_failing_highlight_does_not_clear_the_lighting(tmp_path):
    """A teacher reviewer's highlight capped, clamp(dot(e, r), 0.0, 0.99), was told on case 31 that with a white
    texture the case passes and the texture is what differs: white, the highlight there is lit past 1 and clipped
    either way. Where most failing pixels are so, the white pass says nothing, and the specular term is charged."""
    folder = _edited(tmp_path, "capped", {"pow(clamp(dot(e, r), 0.0f, 1.0f)": "pow(clamp(dot(e, r), 0.0f, 0.99f)"})
    cases = [c for c in CASES if c.name == "31_phong_ramp_texture_sphere"]
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert record["status"] == "failed"
    assert not record["diagnosis"]["sentence"].startswith("With a white texture the case passes"), record["diagnosis"]
    assert record["diagnosis"]["terms"]["specular"] == "wrong", record["diagnosis"]["terms"]


def test_a_term_none_of_whose_coefficients_are_used_is_missing_and_the_template_does_no_lighting(tmp_path):
    """A teacher's commented-out highlight was told to multiply the specular term by Ls * Ks, and the lab's template
    (no lighting yet) that the point light was not implemented."""
    folder = _edited(tmp_path, "no-specular", {"specular = Ls * Ks *": "// specular = Ls * Ks *"})
    cases = [c for c in CASES if c.name in ("04_specular_plane", "05_sphere_phong")]
    results = _grade(folder, tmp_path / "out", cases, terms=True)
    feedback = rubric(results["records"])["specular"]["feedback"]
    assert "the shaders never use Ks and Ls: the specular term is not written (or a constant 0" in feedback
    template = _grade(ROOT / "shaders" / "template", tmp_path / "tpl", [c for c in CASES if c.name == "01_ambient_only"],
                      terms=True)  # fmt: skip
    (record,) = template["records"]
    assert [m["id"] for m in record["diagnosis"]["mistakes"]] == ["no-lighting"]
    assert "not implemented" not in record["diagnosis"]["sentence"]


def test_a_view_matrix_that_only_places_the_vertices_still_asks_for_the_eye_position(tmp_path):
    """A teacher's world-space shaders drew with gl_Position = proj * view * world * p and took the view vector as
    normalize(-p): the view matrix they use had them taken for view-space lighting, which needs no eye_pos, so
    the unused eye position was not pointed out."""
    folder = _edited(tmp_path, "eye-at-origin", {"normalize(eye_pos - vs_out_pos)": "normalize(-vs_out_pos)"})
    vertex = (folder / "phong.vert").read_text()
    (folder / "phong.vert").write_text(vertex.replace("uniform mat4 MVP;", "uniform mat4 proj;\nuniform mat4 view;")
                                       .replace("gl_Position = MVP *", "gl_Position = proj * view * world *"))  # fmt: skip
    cases = [c for c in CASES if c.name == "05_sphere_phong"]
    (record,) = _grade(folder, tmp_path / "out", cases, terms=True)["records"]
    assert record["status"] == "failed" and not record["diagnosis"].get("view_space")
    assert "The shaders never use the eye position eye_pos" in record["diagnosis"]["sentence"], record["diagnosis"]


def test_an_object_lit_to_the_background_colour_is_drawn_not_missing(tmp_path):
    """The suite's own missing-ambient mutant on the ambient-only case draws the object black on black: it was told
    nothing was drawn (check discard and gl_Position), and the ambient item went ungraded. Re-rendered on another
    background, its pixels stay black, so it is diagnosed; a shader that discards everything is still told so."""
    ambient_only = [c for c in CASES if c.name == "01_ambient_only"]
    (record,) = _grade(ROOT / "shaders" / "mistakes" / "missing-ambient", tmp_path, ambient_only, terms=True)["records"]
    assert not record["diagnosis"].get("nothing_drawn") and record["diagnosis"]["mistakes"][0]["id"] == "missing-ambient"
    discarding = tmp_path / "discarding"
    discarding.mkdir()
    (discarding / "phong.vert").write_text((ROOT / "shaders" / "reference" / "phong.vert").read_text())
    source = (ROOT / "shaders" / "reference" / "phong.frag").read_text()
    (discarding / "phong.frag").write_text(source.replace("void main()\n{", "void main()\n{\n\tdiscard;", 1))
    (record,) = _grade(discarding, tmp_path, ambient_only, terms=True)["records"]
    assert record["diagnosis"].get("nothing_drawn")
