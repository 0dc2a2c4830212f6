"""Reading a submission folder and summarising a batch: what needs no GL (conformance.grading)."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest

from conformance.grading.batch import _row, write_summary
from conformance.grading.grade import rubric
from conformance.grading.submission import SubmissionError, load_submission

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "shaders" / "reference"


def _submission(tmp_path: Path, mapping: str | None = None) -> Path:
    folder = tmp_path / "sub"
    folder.mkdir()
    for name in ("phong.vert", "phong.frag"):
        (folder / name).write_text((REFERENCE / name).read_text())
    if mapping is not None:
        (folder / "shaders.toml").write_text(mapping)
    return folder


def test_a_shaders_toml_maps_other_file_names(tmp_path):
    folder = _submission(tmp_path, '[phong]\nvertex = "v.glsl"\nfragment = "f.glsl"\n')
    (folder / "phong.vert").rename(folder / "v.glsl")
    (folder / "phong.frag").rename(folder / "f.glsl")
    sub = load_submission(folder)
    assert sub.programs["phong"].vertex.name == "v.glsl" and "void main" in sub.programs["phong"].fragment_source


def test_a_shaders_toml_naming_a_folder_says_so(tmp_path):
    folder = _submission(tmp_path, '[phong]\nvertex = "glsl"\n')
    (folder / "glsl").mkdir()
    with pytest.raises(SubmissionError, match=re.escape(f"{folder / 'glsl'}: a folder, not a shader file")):
        load_submission(folder)


@pytest.mark.parametrize("mapping, message", [
    ('phong = "phong.frag"\n', "phong must be a table of file names"),
    ("[phong]\nvertex = 3\n", "[phong] vertex must be a file name in quotes"),
    ('[phong]\nvert = "phong.vert"\n', "[phong] vert is not known; use vertex and fragment"),
    ("[sparkle]\n", "[sparkle] is not a shading mode"),
])  # fmt: skip
def test_a_bad_shaders_toml_is_a_clear_error(tmp_path, mapping, message):
    """Never a traceback, and never a file from outside the folder (the report would show its text)."""
    folder = _submission(tmp_path, mapping)
    with pytest.raises(SubmissionError, match=re.escape(str(folder / "shaders.toml")) + ".*" + re.escape(message)):
        load_submission(folder)


@pytest.mark.parametrize("name", ["../../etc/hostname", "/etc/hostname"])
def test_a_shaders_toml_cannot_name_a_file_outside_the_folder(tmp_path, name):
    folder = _submission(tmp_path, f'[phong]\nfragment = "{name}"\n')
    with pytest.raises(SubmissionError, match="outside the submission folder"):
        load_submission(folder)


def _record(case, status, tags, reason="", mistakes=None, warnings=()):
    diagnosis = {"mistakes": mistakes, "terms": {}, "sentence": "It looks like x."} if mistakes is not None else {}
    return {"case": case, "status": status, "reason": reason, "tags": tags, "shading": "phong",
            "diagnosis": diagnosis, "info": {"warnings": list(warnings)} if warnings else {}}  # fmt: skip


def test_rubric_feedback_with_a_failure_that_names_no_mistake_before_one_that_does():
    """A stress of the grader found this order crashed the feedback (an empty list of mistakes)."""
    records = [_record("a", "failed", ["point"], mistakes=[]),
               _record("b", "failed", ["point"], mistakes=[{"id": "reflect-sign"}])]  # fmt: skip
    assert rubric(records)["point light"]["feedback"] == "2 of 2 point light cases fail. It looks like x."


def test_rubric_feedback_of_a_compile_error_keeps_the_message():
    reason = "compile error:\nphong.frag:35:2: error: syntax error\nFix: correct the GLSL at the line given"
    records = [_record("a", "error", ["point"], reason=reason)]
    assert rubric(records)["point light"]["feedback"] == "1 of 1 point light cases fail: compile error: " \
                                                         "phong.frag:35:2: error: syntax error"  # fmt: skip


def test_summary_links_escape_the_folder_name_and_csv_cells_are_never_formulas(tmp_path):
    records = [_record("a", "passed", ["point"]), _record("b", "skipped", ["directional"], reason="no light_dir"),
               _record("c", "passed", ["point"], warnings=["no uniform for eye (eye_pos): the harness cannot set it"])]
    rows = []
    for name in ("bob smith #2", "=SUM(1+1)<b>"):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "results.json").write_text(json.dumps({"records": records, "rubric": rubric(records)}))
        rows.append(_row(name, folder, folder, None))
    html_path, csv_path = write_summary(rows, tmp_path)
    page = html_path.read_text()
    assert 'href="bob%20smith%20%232/index.html"' in page and "=SUM(1+1)&lt;b&gt;" in page
    assert "2 judged, 1 skipped" in page and "Binding: no uniform for eye" in page
    table = {r["submission"]: r for r in csv.DictReader(csv_path.open())}
    assert set(table) == {"bob smith #2", "'=SUM(1+1)<b>"}
    assert table["bob smith #2"]["cases_judged"] == "2" and table["bob smith #2"]["cases_skipped"] == "1"
    assert table["bob smith #2"]["score"] == "1.000" and "no uniform for eye" in table["bob smith #2"]["binding_warnings"]


def test_a_shader_that_is_a_link_out_of_the_folder_is_refused(tmp_path):
    folder = _submission(tmp_path)
    (folder / "phong.frag").unlink()
    (folder / "phong.frag").symlink_to("/etc/hostname")
    with pytest.raises(SubmissionError, match=re.escape(str(folder / "phong.frag")) + ": outside the submission folder"):
        load_submission(folder)


def test_summary_of_a_submission_that_does_not_compile_heads_with_the_message(tmp_path):
    reason = "compile error:\nphong.frag:35:2: error: syntax error\nFix: correct the GLSL at the line given"
    records = [_record(c, "error", ["point", "ambient"], reason=reason) for c in "abc"]
    folder = tmp_path / "broken"
    folder.mkdir()
    (folder / "results.json").write_text(json.dumps({"records": records, "rubric": rubric(records)}))
    row = _row("broken", folder, folder, None)
    assert row["headline"] == "compile error: phong.frag:35:2: error: syntax error" and row["score"] == 0
    page_path, csv_path = write_summary([row], tmp_path)
    assert page_path.read_text().count("phong.frag:35:2") == 1  # the headline, not once per rubric item
    (csv_row,) = csv.DictReader(csv_path.open())
    assert csv_row["headline"] == row["headline"]
    assert csv_row["feedback"] == "ambient, point light: compile error: phong.frag:35:2: error: syntax error"


@pytest.mark.parametrize("content, message", [(b"  \n", "empty; a shader needs at least a main()"),
                                              (b"\x7fELF\x00\x01", "not text (it holds NUL bytes)")])
def test_an_empty_or_binary_shader_file_is_named(tmp_path, content, message):
    folder = _submission(tmp_path)
    (folder / "phong.frag").write_bytes(content)
    with pytest.raises(SubmissionError, match=re.escape(f"{folder / 'phong.frag'}: {message}")):
        load_submission(folder)


def test_feedback_points_at_the_light_vector_when_only_point_lights_fail():
    records = [_record("a", "failed", ["point", "diffuse"], mistakes=[]), _record("b", "passed", ["directional", "diffuse"])]
    assert "look at the light vector normalize(light_pos - position)" in rubric(records)["point light"]["feedback"]
    records[1]["status"] = "failed"
    assert "light vector" not in rubric(records)["point light"]["feedback"]
    # a reviewer's submissions: a named mistake explains it (blinn-phong in Gouraud only), or only point-light
    # cases are textured, so nothing says the light vector is to blame
    named = [_record("a", "failed", ["point", "diffuse"], mistakes=[{"id": "blinn-phong"}]),
             _record("b", "passed", ["directional", "diffuse"])]  # fmt: skip
    assert "light vector" not in rubric(named)["point light"]["feedback"]
    textured = [_record("a", "failed", ["point", "diffuse", "texture"], mistakes=[]),
                _record("b", "passed", ["directional", "diffuse"])]  # fmt: skip
    assert "light vector" not in rubric(textured)["point light"]["feedback"]


def test_a_failure_that_no_term_explains_counts_against_no_term():
    """docs/grading.md: a failed case counts against ambient, diffuse or specular only when the diagnosis blames
    that term. A reviewer's correct-in-maths shader (cos(acos(x))) failed one case with every term matching, and
    lost a point on all three."""
    records = [_record("a", "failed", ["ambient", "diffuse", "specular", "point"], mistakes=[]),
               _record("b", "passed", ["ambient", "diffuse", "specular", "point"])]  # fmt: skip
    records[0]["diagnosis"]["terms"] = {"ambient": "ok", "diffuse": "ok", "specular": "ok"}
    scores = rubric(records)
    assert scores["ambient"]["score"] == scores["diffuse"]["score"] == scores["specular"]["score"] == 1.0
    assert scores["point light"]["score"] == 0.5
    records[0]["diagnosis"]["terms"]["specular"] = "wrong"
    scores = rubric(records)
    assert scores["ambient"]["score"] == 1.0 and scores["specular"]["score"] == 0.5
    records[0]["diagnosis"]["terms"] = {}  # not diagnosed (a broken render): it spoils every term
    assert rubric(records)["ambient"]["score"] == 0.5


def test_an_image_with_nothing_drawn_is_said_so_not_blamed_on_a_mistake():
    """A reviewer's shader that discards every fragment was diagnosed missing-ambient or matrix-transposed."""
    import numpy as np

    from conformance.cases import load_case
    from conformance.grading.diagnosis import diagnose
    from reference_impl.expectation import mesh_expectation

    case = load_case(Path(__file__).resolve().parents[2] / "cases" / "05_sphere_phong.toml")
    expected = mesh_expectation(case.scene)
    empty = np.broadcast_to(np.asarray(case.scene.background, np.float32), expected.image.shape)
    found = diagnose(case, empty, expected)
    assert found["mistakes"] == [] and found["sentence"].startswith("Nothing of the object was drawn")


def test_a_difference_no_display_shows_is_said_to_be_one():
    from conformance.grading.diagnosis import sentence

    ok = {"ambient": "ok", "diffuse": "ok", "specular": "ok"}
    assert "less than half a step of an 8-bit display" in sentence([], ok, max_error=5.7e-5)
    assert sentence([], ok, max_error=0.05).startswith("The image differs from the expected one, but no single")


def test_a_coefficient_the_shaders_never_use_is_named():
    """A reviewer's `Ls * pow(...)` without Ks was told the specular term is missing: zeroing Ks changes nothing
    when the shaders never read it. The binding warning says why."""
    unused = ["phong.frag:9: uniform Ks is declared but unused (the compiler removed it)"]
    records = [_record("a", "failed", ["specular", "point"], mistakes=[], warnings=unused),
               _record("b", "passed", ["specular", "point"], warnings=unused)]  # fmt: skip
    records[0]["diagnosis"]["terms"] = {"ambient": "ok", "diffuse": "ok", "specular": "missing"}
    assert rubric(records)["specular"]["feedback"] == ("1 of 2 specular cases fail: the shaders never use Ks: "
                                                       "multiply the specular term by Ks.")  # fmt: skip


def test_a_term_that_is_there_but_off_is_not_called_missing(monkeypatch):
    """A reviewer's eye-at-origin shader was told to 'add the specular term' while the term check found it present."""
    import numpy as np

    from conformance.grading import diagnosis

    monkeypatch.setattr(diagnosis, "diagnose_mistakes", lambda *a: [{"id": "missing-specular", "description": "d",
                                                                     "fix": "f"}])  # fmt: skip
    monkeypatch.setattr(diagnosis, "diagnose_terms", lambda *a: {"ambient": "ok", "diffuse": "ok", "specular": "wrong"})
    expected = type("E", (), {"coverage": np.ones((2, 2), bool), "mask": np.zeros((2, 2), np.uint8),
                              "image": np.full((2, 2, 3), 0.5)})()  # fmt: skip
    case = type("C", (), {"scene": type("S", (), {"background": (0.0, 0.0, 0.0)})()})()
    found = diagnosis.diagnose(case, np.full((2, 2, 3), 0.4), expected, rerender=lambda *a: None)
    assert found["mistakes"] == [] and found["sentence"] == "The specular term is wrong; the other terms match."


def test_failures_confined_to_textured_or_one_mode_point_there():
    """A reviewer's pow(texture, 2.2) was blamed on all three lighting terms, a missing flat qualifier on diffuse
    and specular: when every failing case has the texture (or the mode) and a case alike but for it passes,
    the feedback says where to look."""
    textured = [_record("a", "failed", ["point", "ambient", "texture"], mistakes=[]),
                _record("b", "passed", ["point", "ambient"])]  # fmt: skip
    assert "Every untextured case passes, so look at the texture" in rubric(textured)["ambient"]["feedback"]
    flat = [_record("a", "failed", ["point", "diffuse", "flat"], mistakes=[]),
            _record("b", "passed", ["point", "diffuse", "phong"])]  # fmt: skip
    flat[0]["shading"] = "flat"
    scores = rubric(flat)
    assert "look at the flat shaders" in scores["flat"]["feedback"]
    assert "look at the flat shaders" not in scores["diffuse"]["feedback"]  # said once, on the mode's own item
    flat[1]["status"] = "failed"  # then it is not confined to flat shading
    assert "look at" not in rubric(flat)["flat"]["feedback"]


def test_an_eye_position_the_shaders_never_use_is_named():
    """A reviewer's e = normalize(-position) was told to add the specular term; the unused eye_pos says why."""
    unused = ["phong.frag:13: uniform eye_pos is declared but unused (the compiler removed it)"]
    records = [_record("a", "failed", ["specular", "point"], mistakes=[{"id": "missing-specular"}], warnings=unused)]
    assert rubric(records)["specular"]["feedback"] == ("1 of 1 specular cases fail: the shaders never use the eye "
                                                       "position eye_pos: the view vector is normalize(eye_pos - "
                                                       "position).")  # fmt: skip


def test_mistakes_named_together_give_each_its_fix():
    """A reviewer's view vector from the eye was named with reflect-sign, and given only reflect-sign's fix."""
    from conformance.grading.diagnosis import sentence
    from conformance.grading.variants import MISTAKES

    by_id = {m.id: m for m in MISTAKES}
    named = [{"id": i, "description": by_id[i].description, "fix": by_id[i].fix} for i in ("reflect-sign",
                                                                                            "view-vector-sign")]  # fmt: skip
    text = sentence(named, {})
    assert by_id["reflect-sign"].fix in text and by_id["view-vector-sign"].fix in text


def test_the_feedback_reads_the_warnings_in_the_courses_own_names(tmp_path):
    """A reviewer's course calls Ks u_Ks and the eye viewPos: the hints looked for the elte names and never fired."""
    profile = tmp_path / "course.toml"
    profile.write_text('[uniforms]\nKs = ["u_Ks"]\neye = ["viewPos"]\n')
    unused = ["phong.frag:9: uniform u_Ks is declared but unused (the compiler removed it)"]
    records = [_record("a", "failed", ["specular", "point"], mistakes=[], warnings=unused)]
    records[0]["diagnosis"]["terms"] = {"specular": "missing"}
    assert "the shaders never use u_Ks: multiply the specular term by u_Ks" in rubric(records, profile)["specular"]["feedback"]
    records[0]["info"]["warnings"] = ["phong.frag:4: uniform viewPos is declared but unused (the compiler removed it)"]
    assert "normalize(viewPos - position)" in rubric(records, profile)["specular"]["feedback"]


def test_a_courses_own_names_are_told_next_to_the_labs():
    from conformance.grading.grade import course_names

    assert course_names("elte") == ""
    names = course_names(Path(__file__).resolve().parents[1] / "backends" / "data" / "struct_course" / "profile.toml")
    assert names.startswith("the fixes use the lab's names: ") and "worldIT is normalMatrix" in names
    assert "Ks is material.specular" in names


def test_nothing_drawn_on_a_coloured_background_read_back_in_float32():
    """A float32 framebuffer holds 0.2 as 0.2000000030: the exact comparison never saw nothing drawn."""
    import numpy as np

    from conformance.cases import load_case
    from conformance.grading.diagnosis import diagnose
    from reference_impl.expectation import mesh_expectation

    case = load_case(Path(__file__).resolve().parents[1] / "backends" / "data" / "coloured_background.toml")
    expected = mesh_expectation(case.scene)
    empty = np.broadcast_to(np.asarray(case.scene.background, np.float32), expected.image.shape)
    assert diagnose(case, empty, expected)["sentence"].startswith("Nothing of the object was drawn")
