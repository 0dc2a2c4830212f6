"""Reading a submission folder and summarising a batch: what needs no GL (conformance.grading)."""

from __future__ import annotations

import csv
import json
import os
import random
import re
import sys
import tempfile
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
    # every problem at once (a teacher's student had fixed one per regrade)
    ("[sparkle]\n[glitter]\n", "[glitter], [sparkle] are not shading modes"),
    ('[phong]\nvert = "phong.vert"\nfragment = 3\n',
     "[phong] vert is not known; use vertex and fragment; [phong] fragment must be a file name in quotes, e.g."),
    ('[phong]\nvertex = 3\n[gouraud]\nvertex = ""\n',
     "[phong] vertex must be a file name in quotes, e.g.\n[phong]\nvertex = \"my_phong.vert\"\nfragment = "
     "\"my_phong.frag\"\n" + "{toml}: [gouraud] vertex = '' is no file name"),
])  # fmt: skip
def test_a_bad_shaders_toml_is_a_clear_error(tmp_path, mapping, message):
    """Never a traceback, and never a file from outside the folder (the report would show its text)."""
    folder = _submission(tmp_path, mapping)
    toml = str(folder / "shaders.toml")
    with pytest.raises(SubmissionError, match=re.escape(toml) + ".*" + re.escape(message.format(toml=toml))):
        load_submission(folder)


def test_shader_files_named_in_another_case_are_pointed_at(tmp_path):
    """A teacher's Phong.vert and Phong.frag were told only "no shaders found"."""
    folder = tmp_path / "caps"
    folder.mkdir()
    for name in ("Phong.vert", "Phong.frag"):
        (folder / name).write_text("void main() {}\n")
    with pytest.raises(SubmissionError, match=re.escape("found Phong.frag, Phong.vert: file names are case-sensitive, "
                                                        "rename them phong.frag, phong.vert")):  # fmt: skip
        load_submission(folder)


def test_a_pair_named_as_another_tool_names_it_is_pointed_at(tmp_path):
    """A teacher's student handed in phong.vs and phong.fs: "no shaders found" said no more."""
    folder = tmp_path / "vsfs"
    folder.mkdir()
    for name in ("phong.vs", "phong.fs", "notes.md"):
        (folder / name).write_text("void main() {}\n")
    with pytest.raises(SubmissionError, match=re.escape('found phong.vs: rename the vertex shader phong.vert, or name '
                                                        'it in shaders.toml ([phong] vertex = "phong.vs"); found '
                                                        "phong.fs: rename the fragment shader phong.frag")):  # fmt: skip
        load_submission(folder)


def test_shaders_in_a_folder_inside_the_submission_are_pointed_at(tmp_path):
    """A teacher's student handed in Lab08_Lights/phong.vert ...: "no shaders found" said no more."""
    inner = tmp_path / "dave" / "Lab08_Lights"
    inner.mkdir(parents=True)
    for name in ("phong.vert", "phong.frag"):
        (inner / name).write_text("void main() {}\n")
    with pytest.raises(SubmissionError, match=re.escape(f"found shaders in Lab08_Lights/: grade that folder ({inner}), "
                                                        "or move its files up")):  # fmt: skip
        load_submission(tmp_path / "dave")
    junk = tmp_path / "dave" / "__MACOSX" / "Lab08_Lights"  # a Mac zip's copies sort first, and are not the shaders
    junk.mkdir(parents=True)
    (junk / "._phong.vert").write_bytes(b"\x00\x05")
    with pytest.raises(SubmissionError, match=re.escape("found shaders in Lab08_Lights/: grade that folder")):
        load_submission(tmp_path / "dave")


def test_shaders_deep_in_a_project_tree_and_a_zip_in_the_folder_are_pointed_at(tmp_path):
    """A teacher's Kovacs_Anna/Lab08/src/shaders/phong.vert (a Visual Studio tree) and a folder holding the student's
    zip (a learning platform's download) were told "no shaders found" and no more."""
    inner = tmp_path / "anna" / "Kovacs_Anna" / "Lab08" / "src" / "shaders"
    inner.mkdir(parents=True)
    for name in ("phong.vert", "phong.frag"):
        (inner / name).write_text("void main() {}\n")
    with pytest.raises(SubmissionError, match=re.escape("found shaders in Kovacs_Anna/Lab08/src/shaders/: grade that")):
        load_submission(tmp_path / "anna")
    (zipped := tmp_path / "bela").mkdir()
    (zipped / "lab08_megoldas.zip").write_bytes(b"PK\x03\x04")
    with pytest.raises(SubmissionError, match=re.escape("in the folder, lab08_megoldas.zip is an archive, not a folder: "
                                                        "unpack it (e.g. unzip lab08_megoldas.zip -d lab08_megoldas)")):
        load_submission(zipped)


def test_the_size_limit_is_on_the_code_not_on_its_comments(tmp_path):
    """A teacher's correct phong.frag padded with comments to 283 KB was refused as "larger than 256 KiB"."""
    folder = tmp_path / "long"
    folder.mkdir()
    frag = (ROOT / "shaders" / "reference" / "phong.frag").read_text()
    (folder / "phong.vert").write_text((ROOT / "shaders" / "reference" / "phong.vert").read_text())
    (folder / "phong.frag").write_text(frag + "// a generated header line of no consequence\n" * 7000)  # 320 KB
    assert load_submission(folder).programs["phong"].fragment_source.startswith(frag)
    (folder / "phong.frag").write_text(frag + "const float unused_constant = 1.0;\n" * 9000)  # 320 KB of code
    with pytest.raises(SubmissionError, match=r"phong\.frag: more than 256 KiB of code without its comments"):
        load_submission(folder)
    (folder / "phong.frag").write_text("//" + "x" * (2 << 20))
    with pytest.raises(SubmissionError, match=r"phong\.frag: larger than 1024 KiB"):
        load_submission(folder)


def test_a_file_of_random_bytes_is_not_text_but_a_latin2_comment_is_for_the_compiler(tmp_path):
    """A teacher's 4 KiB of random bytes as phong.frag was told it declares no colour output."""
    folder = tmp_path / "bytes"
    folder.mkdir()
    (folder / "phong.vert").write_text("void main() {}\n")
    rng = random.Random(5)
    (folder / "phong.frag").write_bytes(bytes(rng.randrange(1, 256) for _ in range(4096)))
    with pytest.raises(SubmissionError, match=r"phong\.frag: not text \(\d+ of its \d+ characters are control"):
        load_submission(folder)
    # a diff reviewer's: a header comment in a single-byte code page, every letter of it no UTF-8
    for comment, codec in (("// Gouraud-árnyalás: a fény a csúcsokban számolódik, ő és ű is\n", "iso-8859-2"),
                           ("// Затенение по Фонгу: вычисляется в каждом пикселе\n", "cp1251")):
        (folder / "phong.frag").write_bytes(comment.encode(codec) * 20 + b"void main() {}\n")
        assert load_submission(folder).programs["phong"].fragment_source.endswith("void main() {}\n")


@pytest.mark.parametrize("name, key", [("phong.fs", "fragment"), ("phong.frag.txt", "fragment"), ("phong_vs.glsl", "vertex")])
def test_half_a_pair_under_another_extension_is_pointed_at(tmp_path, name, key):
    """A teacher reviewer's phong.fs was told "phong.frag: missing" and no more."""
    folder = tmp_path / "other"
    folder.mkdir()
    kept = "phong.vert" if key == "fragment" else "phong.frag"
    # with decoys that are not the missing stage: notes, a backup, a script, the other stage under another name
    decoys = ("notes.md", "phong_notes.txt", "phong.frag.bak", "phong.py", "phong_fs.glsl" if key == "vertex" else "phong.vs")
    for file in (kept, name, "gouraud.vert", "gouraud.frag", *decoys):
        (folder / file).write_text("void main() {}\n")
    expected = "phong.frag" if key == "fragment" else "phong.vert"
    broken = load_submission(folder).broken
    assert broken["phong"].endswith(f"found {name}: rename the {key} shader {expected}, or name it in shaders.toml "
                                    f'([phong] {key} = "{name}")'), broken  # fmt: skip


def test_half_a_pair_named_in_another_case_is_pointed_at(tmp_path):
    """phong.vert with Phong.frag was told "phong.frag: missing" and no more (a diff review)."""
    folder = tmp_path / "half"
    folder.mkdir()
    for name in ("phong.vert", "Phong.frag", "gouraud.vert", "gouraud.frag"):
        (folder / name).write_text("void main() {}\n")
    broken = load_submission(folder).broken
    assert broken["phong"].endswith("phong.frag: missing; the phong shaders come as a pair (phong.vert + phong.frag); "
                                    "found Phong.frag: file names are case-sensitive, rename it phong.frag")  # fmt: skip


@pytest.mark.parametrize("name", ["../../etc/hostname", "/etc/hostname"])
def test_a_shaders_toml_cannot_name_a_file_outside_the_folder(tmp_path, name):
    folder = _submission(tmp_path, f'[phong]\nfragment = "{name}"\n')
    with pytest.raises(SubmissionError, match="outside the submission folder"):
        load_submission(folder)


def _twice(records: list[dict]) -> list[dict]:
    """Each failed record twice (a second case alike): a confinement needs two failing cases to show."""
    import copy

    return records + [copy.deepcopy({**r, "case": r["case"] + "2"}) for r in records if r["status"] == "failed"]


def _record(case, status, tags, reason="", mistakes=None, warnings=()):
    diagnosis = {"mistakes": mistakes, "terms": {}, "sentence": "It looks like x."} if mistakes is not None else {}
    return {"case": case, "status": status, "reason": reason, "tags": tags, "shading": "phong",
            "diagnosis": diagnosis, "info": {"warnings": list(warnings)} if warnings else {}}  # fmt: skip


def _graded_row(out: Path, name: str, records: list[dict]) -> dict:
    """The summary row of a submission graded into ``out / name`` with ``records`` (and their rubric)."""
    folder = out / name
    folder.mkdir(exist_ok=True)
    (folder / "results.json").write_text(json.dumps({"records": records, "rubric": rubric(records)}))
    return _row(name, folder, None)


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
        rows.append(_graded_row(tmp_path, name, records))
    html_path, csv_path = write_summary(rows, tmp_path)
    page = html_path.read_text()
    assert 'href="bob%20smith%20%232/index.html"' in page and "=SUM(1+1)&lt;b&gt;" in page
    assert "2 judged, 1 skipped" in page and "Warnings: no uniform for eye" in page
    table = {r["submission"]: r for r in csv.DictReader(csv_path.open())}
    assert set(table) == {"bob smith #2", "'=SUM(1+1)<b>"}
    assert table["bob smith #2"]["cases_judged"] == "2" and table["bob smith #2"]["cases_skipped"] == "1"
    assert table["bob smith #2"]["score"] == "1.000" and "no uniform for eye" in table["bob smith #2"]["warnings"]


def test_a_shader_that_is_a_link_out_of_the_folder_is_refused(tmp_path):
    folder = _submission(tmp_path)
    (folder / "phong.frag").unlink()
    (folder / "phong.frag").symlink_to("/etc/hostname")
    with pytest.raises(SubmissionError, match=re.escape(str(folder / "phong.frag")) + ": outside the submission folder"):
        load_submission(folder)


def test_summary_of_a_submission_that_does_not_compile_heads_with_the_message(tmp_path):
    reason = "compile error:\nphong.frag:35:2: error: syntax error\nFix: correct the GLSL at the line given"
    records = [_record(c, "error", ["point", "ambient"], reason=reason) for c in "abc"]
    row = _graded_row(tmp_path, "broken", records)
    assert row["headline"] == "compile error: phong.frag:35:2: error: syntax error" and row["score"] == 0
    page_path, csv_path = write_summary([row], tmp_path)
    assert page_path.read_text().count("phong.frag:35:2") == 1  # the headline, not once per rubric item
    (csv_row,) = csv.DictReader(csv_path.open())
    assert csv_row["headline"] == row["headline"]
    assert csv_row["feedback"] == "point light: compile error: phong.frag:35:2: error: syntax error"
    assert csv_row["ambient"] == ""  # not graded: a compile error shows nothing of the terms


def test_the_csv_feedback_keeps_a_path_that_starts_with_dots(tmp_path):
    """A teacher's feedback of a missing file read "/subs/b03/phong.frag" in summary.csv: ".." had been stripped."""
    reason = "../subs/b03/phong.frag is missing"
    records = [_record(c, "error", ["point", "ambient"], reason=reason) for c in "ab"]
    _, csv_path = write_summary([_graded_row(tmp_path, "b03", records)], tmp_path)
    (csv_row,) = csv.DictReader(csv_path.open())
    assert csv_row["feedback"] == "point light: ../subs/b03/phong.frag is missing", csv_row["feedback"]


def test_a_pair_meant_as_a_modes_shaders_under_other_names_is_told(tmp_path):
    """A teacher's phong.vert and phong.frag with a trailing space were graded 100 % on Gouraud and flat, the Phong
    cases skipped with no word why; a leftover file of one stage is no such pair."""
    folder = _submission(tmp_path)
    for name in ("gouraud.vert", "gouraud.frag"):
        (folder / name).write_text((REFERENCE / name).read_text())
    for name in ("phong.vert", "phong.frag"):
        (folder / name).rename(folder / f"{name} ")
    sub = load_submission(folder)
    assert list(sub.programs) == ["gouraud"]
    assert sub.broken["phong"].endswith("found 'phong.frag ', 'phong.vert ': rename them phong.frag, phong.vert")
    (folder / "phong.frag ").unlink()
    (folder / "phong.vert ").rename(folder / "phong_old.vert")
    assert "phong" not in load_submission(folder).broken


@pytest.mark.parametrize("content, message", [
    (b"  \n", "empty; a shader needs at least a main()"),
    (b"\xef\xbb\xbf\n", "empty; a shader needs at least a main()"),  # a teacher reviewer's: told "has no main()"
    (b"\x7fELF\x00\x01", "not text (a NUL byte at offset 4 of 6)"),
    ("#version 330 core\nvoid main() {}\n".encode("utf-16"), ("UTF-16 text (as some Windows editors save it), which "
                                                             "no GLSL compiler reads; save it as UTF-8")),
    ("#version 330 core\nvoid main() {}\n".encode("utf-16-le"), "UTF-16 text"),  # a teacher's, without a mark
    ("#version 330 core\n// fényerő\nvoid main() {}\n".encode("utf-16-le"), "UTF-16 text"),  # accented: a diff review
])  # fmt: skip
def test_an_empty_or_binary_shader_file_is_named(tmp_path, content, message):
    folder = _submission(tmp_path)
    (folder / "phong.frag").write_bytes(content)
    with pytest.raises(SubmissionError, match=re.escape(f"phong.frag: {message}")) as raised:
        load_submission(folder)
    assert str(folder) not in str(raised.value)  # the file, as every other message names it (a teacher reviewer's)


def test_feedback_points_at_the_light_vector_when_only_point_lights_fail():
    records = _twice([_record("a", "failed", ["point", "diffuse"], mistakes=[]),
                      _record("b", "passed", ["directional", "diffuse"])])  # fmt: skip
    assert "the light vector normalize(light_pos - position)" in rubric(records)["point light"]["feedback"]
    assert "light vector" not in rubric(records[:2])["point light"]["feedback"]  # one failing case shows no pattern
    records[1]["status"] = "failed"
    assert "light vector" not in rubric(records)["point light"]["feedback"]
    # a reviewer's submissions: a named mistake explains it (blinn-phong in Gouraud only), or only point-light
    # cases are textured, so nothing says the light vector is to blame
    named = _twice([_record("a", "failed", ["point", "diffuse"], mistakes=[{"id": "blinn-phong"}]),
                    _record("b", "passed", ["directional", "diffuse"])])  # fmt: skip
    assert "light vector" not in rubric(named)["point light"]["feedback"]
    textured = _twice([_record("a", "failed", ["point", "diffuse", "texture"], mistakes=[]),
                       _record("b", "passed", ["directional", "diffuse"])])  # fmt: skip
    assert "light vector" not in rubric(textured)["point light"]["feedback"]


def test_feedback_points_at_the_directional_light_when_only_its_cases_fail():
    """A teacher's directional light faked as a point at -1000 light_dir failed every directional case and passed
    every point-light one; it was told only "the diffuse term is wrong"."""
    records = _twice([_record("a", "failed", ["directional", "diffuse"], mistakes=[]),
                      _record("b", "passed", ["point", "diffuse"])])  # fmt: skip
    scores = rubric(records)
    assert "toLight = -normalize(light_dir)" in scores["directional light"]["feedback"]
    assert scores["directional light"]["hint"].startswith("Every point-light case passes")
    records[1]["status"] = "failed"
    assert "hint" not in rubric(records)["directional light"]


def test_where_the_failures_are_confined_heads_the_summary(tmp_path):
    """A teacher's texture read as .bgr headed the summary "The ambient, diffuse and specular terms are wrong."; the
    texture hint was in the ambient item only. It heads the row, and the item does not say it again."""
    terms = {"ambient": "wrong", "diffuse": "wrong", "specular": "wrong"}
    records = [_record("a", "failed", ["point", "ambient", "diffuse", "specular", "texture"], mistakes=[]),
               _record("b", "passed", ["point", "ambient", "diffuse", "specular"])]  # fmt: skip
    records[0]["diagnosis"].update(terms=terms, sentence="The ambient, diffuse and specular terms are wrong.")
    records = _twice(records)
    row = _graded_row(tmp_path, "bgr", records)
    assert row["headline"].startswith("Every untextured case passes, so look at the texture")
    from conformance.grading.batch import _item_lines

    assert all(row["headline"] not in text for _, text in _item_lines(row, ["ambient", "point light", "Phong"]))
    # an output a million times too bright is said first, the hint after it (a teacher's division by zero)
    for r in records:
        if r["status"] == "failed":
            r["diagnosis"].update(absurd_output=5e7, sentence="The output reaches 5e+07 at 839 pixels. The ambient, "
                                  "diffuse and specular terms are wrong.")  # fmt: skip
    assert _graded_row(tmp_path, "bgr", records)["headline"].startswith("The output reaches 5e+07")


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


@pytest.mark.parametrize("mistake", ["texture-v-flipped", "texture-filter-swapped", "srgb-output", "image-flipped",
                                     "output-curve"])
def test_a_named_mistake_outside_the_lighting_counts_against_no_term(mistake):
    """A teacher's texelFetch, named texture-filter-swapped, and gamma in one shader, named srgb-output, lost points
    on all three terms: more than had the mistake not been named. Such a failure counts against the shading mode,
    the light and the score; named with a term's mistake, it leaves that term's charge as it is."""
    tags = ["ambient", "diffuse", "specular", "point", "phong", "texture"]
    records = [_record("a", "failed", tags, mistakes=[{"id": mistake}]), _record("b", "passed", tags)]
    scores = rubric(records)
    assert scores["ambient"]["score"] == scores["diffuse"]["score"] == scores["specular"]["score"] == 1.0
    assert scores["point light"]["score"] == scores["Phong"]["score"] == 0.5
    records[0]["diagnosis"]["mistakes"].append({"id": "blinn-phong"})
    scores = rubric(records)
    assert scores["specular"]["score"] == 0.5 and scores["ambient"]["score"] == scores["diffuse"]["score"] == 1.0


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


def test_nothing_drawn_stays_the_diagnosis_when_the_terms_are_checked():
    """A teacher's shader that discards every fragment (alpha 0) was told, on 12 of 13 cases, that the terms were
    missing and where to look for a highlight the shaders compute, and lost points on the ambient item."""
    import numpy as np

    from conformance.cases import load_case
    from conformance.grading.diagnosis import diagnose
    from conformance.grading.grade import _what_the_shaders_use
    from conformance.grading.profiles import load_profile
    from reference_impl.expectation import mesh_expectation

    case = load_case(Path(__file__).resolve().parents[2] / "cases" / "05_sphere_phong.toml")
    expected = mesh_expectation(case.scene)
    def drawn(modified):  # what a shader that discards everything draws: the clear colour
        return np.broadcast_to(np.asarray(modified.scene.background, np.float32), expected.image.shape)

    empty = drawn(case)
    found = diagnose(case, empty, expected, rerender=drawn)
    # a re-render that ignores the background it is given tells nothing: still nothing drawn (a diff review)
    assert diagnose(case, empty, expected, rerender=lambda modified: empty)["sentence"].startswith("Nothing of the")
    assert set(found["terms"].values()) == {"missing"}
    told = _what_the_shaders_use(case, found, {}, load_profile("elte"), {"Ka", "Kd", "Ks", "eye_pos"})
    assert told["sentence"].startswith("Nothing of the object was drawn")
    records = [{**_record(c, "failed", ["ambient", "diffuse", "specular", "point", "phong"]), "diagnosis": told}
               for c in "ab"]  # fmt: skip
    scores = rubric(records)  # like a render that broke: the terms are not graded, the light and mode are
    assert scores["ambient"]["score"] is None and scores["ambient"]["feedback"].startswith("not graded")
    assert scores["point light"]["score"] == scores["Phong"]["score"] == 0.0


def test_the_eye_from_a_view_matrix_is_not_named_for_shaders_that_read_none():
    """A teacher's Ks inside the pow, and swapped reflect() arguments, were named eye-from-view-matrix by shaders
    that declare no view uniform."""
    from conformance.cases import load_case
    from conformance.grading.grade import _what_the_shaders_use
    from conformance.grading.profiles import load_profile

    case = load_case(Path(__file__).resolve().parents[2] / "cases" / "05_sphere_phong.toml")
    named = {"id": "eye-from-view-matrix", "description": "the eye from view", "fix": "use eye_pos"}
    found = {"mistakes": [named], "terms": {"ambient": "ok", "diffuse": "ok", "specular": "wrong"}, "sentence": "old"}
    uniforms = {"Ka", "Kd", "Ks", "La", "Ld", "Ls", "eye_pos", "light_pos", "specular_power", "world", "MVP"}
    told = _what_the_shaders_use(case, found, {}, load_profile("elte"), uniforms)
    assert told["mistakes"] == [] and told["sentence"].startswith("The specular term is wrong"), told
    kept = _what_the_shaders_use(case, found, {}, load_profile("elte"), uniforms | {"view"})
    assert [m["id"] for m in kept["mistakes"]] == ["eye-from-view-matrix"]


def test_a_difference_no_display_shows_is_said_to_be_one():
    from conformance.grading.diagnosis import sentence

    ok = {"ambient": "ok", "diffuse": "ok", "specular": "ok"}
    small = sentence([], ok, max_error=5.7e-5)
    assert "less than half a step of an 8-bit display" in small
    # not only rounding: a teacher's light vector interpolated from the vertices came within it on one case
    assert "a small change of the model that this case barely shows" in small
    assert sentence([], ok, max_error=0.05).startswith("The image differs from the expected one, but no single")


def test_a_coefficient_the_shaders_never_use_is_named():
    """A reviewer's `Ls * pow(...)` without Ks was told the specular term is missing: zeroing Ks changes nothing
    when the shaders never read it. The binding warning says why."""
    unused = ["phong.frag:9: uniform Ks is declared but unused (the compiler removed it)"]
    records = [_record("a", "failed", ["specular", "point"], mistakes=[], warnings=unused),
               _record("b", "passed", ["specular", "point"], warnings=unused)]  # fmt: skip
    records[0]["diagnosis"]["terms"] = {"ambient": "ok", "diffuse": "ok", "specular": "missing"}
    assert rubric(records)["specular"]["feedback"] == ("1 of 2 specular cases fail: the shaders never use Ks: "
                                                       "multiply the specular term by Ks (if it is, something "
                                                       "multiplies it by a constant 0, such as the integer division "
                                                       "1 / 2).")  # fmt: skip


def test_the_term_sentence_says_which_terms_match():
    """A texture added instead of multiplied was told "The ambient term is wrong and diffuse term is wrong and specular
    term is wrong; the other terms match": there were no others."""
    from conformance.grading.diagnosis import sentence

    def said(ambient, diffuse, specular):
        return sentence([], {"ambient": ambient, "diffuse": diffuse, "specular": specular})

    assert said("wrong", "wrong", "wrong") == "The ambient, diffuse and specular terms are wrong."
    assert said("ok", "missing", "wrong") == "The diffuse term is missing and the specular term is wrong; the ambient term matches."
    assert said("missing", "ok", "missing") == "The ambient and specular terms are missing; the diffuse term matches."
    assert said("unknown (no re-render)", "ok", "wrong") == "The specular term is wrong; the diffuse term matches."


def test_a_term_that_is_there_but_off_is_not_called_missing(monkeypatch):
    """A reviewer's eye-at-origin shader was told to 'add the specular term' while the term check found it present."""
    import numpy as np

    from conformance.grading import diagnosis

    monkeypatch.setattr(diagnosis, "diagnose_mistakes", lambda *a, **kw: [{"id": "missing-specular", "description": "d",
                                                                     "fix": "f"}])  # fmt: skip
    monkeypatch.setattr(diagnosis, "diagnose_terms", lambda *a: {"ambient": "ok", "diffuse": "ok", "specular": "wrong"})
    expected = type("E", (), {"coverage": np.ones((2, 2), bool), "mask": np.zeros((2, 2), np.uint8),
                              "image": np.full((2, 2, 3), 0.5), "tolerance": np.full((2, 2, 3), 1e-4)})()  # fmt: skip
    from reference_impl.scene import Texture

    case = type("C", (), {"scene": type("S", (), {"background": (0.0, 0.0, 0.0), "texture": Texture(None)})()})()
    found = diagnosis.diagnose(case, np.full((2, 2, 3), 0.4), expected, rerender=lambda *a: None)
    assert found["mistakes"] == [] and found["sentence"] == "The specular term is wrong; the ambient and diffuse terms match."


def test_failures_confined_to_textured_or_one_mode_point_there():
    """A reviewer's pow(texture, 2.2) was blamed on all three lighting terms, a missing flat qualifier on diffuse
    and specular: when every failing case has the texture (or the mode) and a case alike but for it passes,
    the feedback says where to look."""
    textured = [_record("a", "failed", ["point", "ambient", "texture"], mistakes=[]),
                _record("b", "passed", ["point", "ambient"])]  # fmt: skip
    textured[0]["diagnosis"]["terms"] = {"ambient": "wrong", "diffuse": "not in case", "specular": "not in case"}
    textured = _twice(textured)
    scores = rubric(textured)
    assert "Every untextured case passes, so look at the texture" in scores["point light"]["feedback"]
    assert scores["ambient"]["score"] == 1.0  # the texture's failure, not the ambient term's (swapped uv cost all three)
    # one term off alone (specular added after the texture) is that term's, textured or not
    one = [_record("a", "failed", ["point", "ambient", "specular", "texture"], mistakes=[]),
           _record("b", "passed", ["point", "ambient", "specular"])]  # fmt: skip
    one[0]["diagnosis"]["terms"] = {"ambient": "ok", "diffuse": "not in case", "specular": "wrong"}
    one = _twice(one)
    assert rubric(one)["specular"]["score"] == 1 / 3 and rubric(one)["ambient"]["score"] == 1.0
    # a textured failure that a texture mistake explains as well as a term's: the texture's too (a teacher
    # reviewer's uv from the normal gave case 01 one texel's colour: no-texture or ambient-not-textured)
    named = [_record("c", "failed", ["point", "ambient", "texture"], mistakes=[{"id": "no-texture"},
                                                                              {"id": "ambient-not-textured"}])]
    named[0]["diagnosis"]["terms"] = {"ambient": "wrong", "diffuse": "ok", "specular": "ok"}
    assert rubric(textured + named)["ambient"]["score"] == 1.0
    assert rubric(textured[1:2] + named)["ambient"]["score"] == 0.5  # not confined to the texture: the term's
    flat = [_record("a", "failed", ["point", "diffuse", "flat"], mistakes=[]),
            _record("b", "passed", ["point", "diffuse", "phong"])]  # fmt: skip
    flat[0]["shading"] = "flat"
    flat = _twice(flat)
    scores = rubric(flat)
    assert "look at the flat shaders" in scores["flat"]["feedback"]
    assert "look at the flat shaders" not in scores["diffuse"]["feedback"]  # said once, on the mode's own item
    flat[1]["status"] = "failed"  # then it is not confined to flat shading
    assert "look at" not in rubric(flat)["flat"]["feedback"]


def test_failures_of_one_mode_and_one_light_say_both():
    """A teacher's light vector from the eye in phong.frag alone failed the Phong point-light cases, and was told
    only to look at the Phong shaders (more Gouraud and flat twins passed than Phong directional ones)."""
    records = [_record("a", "failed", ["point", "diffuse"], mistakes=[]),
               _record("b", "passed", ["directional", "diffuse"]),
               *[{**_record(f"g{mode}", "passed", ["point", "diffuse"]), "shading": mode} for mode in ("gouraud", "flat")]]
    records = _twice(records)
    scores = rubric(records)
    joint = ("Only the Phong cases with a point light fail (their twins in the other shading modes pass, and so do "
             "the Phong cases with a directional light), so look at what the Phong fragment shader does with the "
             "point light: the light vector normalize(light_pos - position)")  # fmt: skip
    assert scores["point light"]["hint"].startswith(joint) and scores["Phong"]["hint"] == scores["point light"]["hint"]
    assert "look at the Phong shaders" not in scores["Phong"]["feedback"]
    assert scores["Phong"]["feedback"].count(joint) == 1
    records[1]["status"] = "failed"  # a directional case fails too: the Phong shaders, whatever the light
    scores = rubric(_twice(records))
    assert "look at the Phong shaders" in scores["Phong"]["feedback"] and "point light:" not in scores["Phong"]["feedback"]


def test_a_mistake_the_passing_cases_rule_out_does_not_hide_where_the_failures_are():
    """A teacher's light vector from the eye looked like normal-inward on the point-light cases, and the directional
    cases, which that mistake would fail, all passed: the hint to look at the point light had been left out, since
    "a mistake explains them"."""
    records = [_record("a", "failed", ["point", "diffuse"], mistakes=[{"id": "normal-inward"}]),
               _record("b", "passed", ["directional", "diffuse"]), _record("c", "passed", ["directional", "diffuse"])]
    records = _twice(records)
    assert "Every directional-light case passes, so look" not in rubric(records)["point light"]["feedback"]
    for r in records[1:3]:
        r["ruled_out"] = ["normal-inward"]  # both passes would fail under it; two failures name it
    records.append({**_record("d", "passed", ["directional", "diffuse"]), "ruled_out": ["normal-inward"]})
    assert "Every directional-light case passes, so look" in rubric(records)["point light"]["feedback"]


def test_a_cases_own_sentence_leaves_out_what_the_other_cases_rule_out():
    """A teacher reviewer's toon diffuse, step(0, ndl), was told on the planes it saturates to normalise the light
    vector, which its sphere cases rule out; the case keeps the mistake aside and its page says why it is not
    told, and the batch's headline reads the sentence as told, not again."""
    from conformance.grading.grade import _tell_what_other_cases_rule_out, told_sentence
    from conformance.report.html import _diagnosis_view

    named = {"id": "light-vector-not-normalized", "description": "the light vector is not normalised",
             "fix": "normalise it"}  # fmt: skip
    plane = _record("plane", "failed", ["point", "diffuse"], mistakes=[named])
    plane["diagnosis"].update(terms={"diffuse": "wrong"}, sentence="It looks like the light vector is not normalised "
                              "(light-vector-not-normalized): normalise it.")  # fmt: skip
    spheres = [{**_record(f"s{k}", "passed", ["point", "diffuse"]), "ruled_out": [named["id"]]} for k in range(2)]
    kept = _record("other", "failed", ["point", "diffuse"], mistakes=[{"id": "missing-diffuse"}])
    records = [plane, *spheres, kept]
    _tell_what_other_cases_rule_out(records)
    assert plane["diagnosis"]["ruled_out_by_other_cases"] == [named["id"]]
    assert plane["diagnosis"]["sentence"] == "The diffuse term is wrong."
    assert "ruled_out_by_other_cases" not in kept["diagnosis"] and kept["diagnosis"]["sentence"] == "It looks like x."
    assert told_sentence(plane, records) == "The diffuse term is wrong."  # said once, not worked out again
    view = _diagnosis_view(plane["diagnosis"])
    assert view["mistakes"] == [] and view["ruled_out"] == [named["id"]]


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


def test_half_a_pair_breaks_its_own_mode_only(tmp_path):
    """A reviewer's submission without phong.frag lost the credit of its correct Gouraud and flat shaders."""
    folder = _submission(tmp_path)
    for name in ("gouraud.vert", "flat.vert", "flat.frag"):
        (folder / name).write_text((REFERENCE / name).read_text())
    sub = load_submission(folder)
    assert set(sub.programs) == {"phong", "flat"}
    assert sub.broken["gouraud"] == f"{folder / 'gouraud.frag'}: missing; the gouraud shaders come as a pair " \
                                    "(gouraud.vert + gouraud.frag)"  # fmt: skip
    for name in ("phong.vert", "phong.frag", "flat.vert", "flat.frag"):
        (folder / name).unlink()
    with pytest.raises(SubmissionError, match="gouraud.frag: missing"):  # nothing gradable: the whole submission
        load_submission(folder)


def test_a_shaders_toml_naming_a_missing_file_lists_the_files_there(tmp_path):
    folder = _submission(tmp_path, '[phong]\nvertex = "phong.vs"\nfragment = "phong.frag"\n')
    (folder / "phong.vert").rename(folder / "phong.vs")
    (folder / "phong.frag").rename(folder / "phong.fs")
    message = (f"{folder / 'shaders.toml'}: [phong] fragment = 'phong.frag', but the folder has no such file "
               "(its files: phong.fs, phong.vs); name the file as it is")  # fmt: skip
    with pytest.raises(SubmissionError, match=re.escape(message)):
        load_submission(folder)


def test_a_render_that_broke_counts_against_its_mode_not_the_terms():
    """docs/grading.md: a compile error shows nothing of the terms (a reviewer's got ambient 6/18)."""
    reason = "compile error:\nphong.frag:30:2: error: syntax error"
    tags = ["ambient", "diffuse", "point", "phong"]
    records = [_record("a", "error", tags, reason=reason), _record("b", "passed", [*tags[:3], "gouraud"])]
    scores = rubric(records)
    assert scores["ambient"]["score"] == scores["diffuse"]["score"] == 1.0
    assert scores["Phong"]["score"] == 0.0 and scores["point light"]["score"] == 0.5
    records[1]["status"] = "error"
    assert rubric(records)["ambient"] == {"judged": 0, "passed": 0, "score": None,
                                          "feedback": "not graded: every case with it broke"}  # fmt: skip


def test_an_items_feedback_names_a_mistake_only_where_it_explains_half_its_failures():
    """A reviewer's swapped Kd and Ks: one case of 16 named light-direction-sign, and the diffuse item said so."""
    records = [_record("a", "failed", ["diffuse"], mistakes=[{"id": "light-direction-sign"}])]
    records += [_record(f"b{i}", "failed", ["diffuse"], mistakes=[]) for i in range(3)]
    for r in records:
        r["diagnosis"]["terms"] = {"diffuse": "wrong"}
    records[1]["diagnosis"]["terms"] = {"diffuse": "missing"}
    assert rubric(records)["diffuse"]["feedback"] == ("4 of 4 diffuse cases fail: the diffuse term is wrong; in 1 of "
                                                      "them: It looks like x.")  # fmt: skip
    fewer = records + [_record(f"c{i}", "failed", ["diffuse"], mistakes=[]) for i in range(1)]
    fewer[-1]["diagnosis"]["terms"] = {"diffuse": "wrong"}
    assert rubric(fewer)["diffuse"]["feedback"] == "5 of 5 diffuse cases fail: the diffuse term is wrong."  # 1 in 5
    records[1]["diagnosis"]["mistakes"] = [{"id": "light-direction-sign"}]
    assert rubric(records)["diffuse"]["feedback"] == "4 of 4 diffuse cases fail. It looks like x."
    for r in records:  # no term verdicts: what the diagnoses say most often
        r["diagnosis"]["terms"] = {}
        r["diagnosis"]["sentence"] = "The image differs."
    records[1]["diagnosis"]["mistakes"] = []
    records[0]["diagnosis"]["sentence"] = "It looks like x."
    assert rubric(records)["diffuse"]["feedback"] == "4 of 4 diffuse cases fail; in 3 of them: The image differs."


def test_a_diagnosis_lists_the_mistakes_its_case_rules_out():
    """Those the case can tell (their image fails it) and that do not explain the render; not those it cannot."""
    from conformance.cases import load_case
    from conformance.grading.diagnosis import diagnose
    from conformance.grading.variants import MISTAKES, render_variant
    from reference_impl.expectation import mesh_expectation

    case = load_case(ROOT / "cases" / "05_sphere_phong.toml")
    blinn = render_variant(case.scene, next(m for m in MISTAKES if m.id == "blinn-phong")).astype("float32")
    found = diagnose(case, blinn, mesh_expectation(case.scene))
    assert [m["id"] for m in found["mistakes"]][:1] == ["blinn-phong"] and "blinn-phong" not in found["ruled_out"]
    assert {"reflect-sign", "missing-specular"} <= set(found["ruled_out"])
    assert "light-direction-sign" not in found["ruled_out"]  # case 05's light is a point light: it cannot tell


def test_an_item_does_not_name_a_mistake_the_other_cases_rule_out():
    """A teacher's clip-space position looked like reflect-sign on 3 of its 4 failing directional cases; the 7
    point-light cases that could have shown reflect-sign did not. The directional item named it, and its fix
    would have broken the point light."""
    tags = ["directional", "specular", "phong"]
    records = [_record(f"d{i}", "failed", tags, mistakes=[{"id": "reflect-sign"}]) for i in range(3)]
    records += [_record("d3", "failed", tags, mistakes=[])]
    for r in records:
        r["diagnosis"]["sentence"] = "It looks like reflect-sign." if r["diagnosis"]["mistakes"] else "Other."
    assert "reflect-sign" in rubric(records)["directional light"]["feedback"]
    records += [_record(f"p{i}", "failed", ["point", "specular", "phong"], mistakes=[]) for i in range(4)]
    for r in records[4:]:
        r["diagnosis"].update(sentence="Other.", ruled_out=["blinn-phong", "reflect-sign"])
    feedback = rubric(records)["directional light"]["feedback"]
    # the three are said without it (they had been left out, and one case's "Other." told for all four)
    assert "reflect-sign" not in feedback and feedback == ("4 of 4 directional light cases fail; in 3 of them: The "
                                                           "image differs from the expected one, but no single known "
                                                           "mistake or term explains it.")  # fmt: skip
    for r in records[4:]:  # other shaders' cases say nothing of these shaders' mistakes
        r["shading"], r["tags"] = "gouraud", ["point", "specular", "gouraud"]
    assert "reflect-sign" in rubric(records)["directional light"]["feedback"]


def test_a_named_mistake_only_one_light_shows_is_said_to_be_there():
    """A teacher's shaders lost the directional light's highlight only: every point-light highlight was right, and the
    directional item said to check reflect() with no word of it (the hint is held back where a mistake is named)."""
    def rec(case, status, light):
        r = _record(case, status, [light, "specular", "phong"], mistakes=[{"id": "missing-specular"}] if status == "failed" else [])
        r["shading"] = "phong"
        r["diagnosis"]["sentence"] = "It looks like missing-specular."
        return r

    records = [rec("d1", "failed", "directional"), rec("d2", "failed", "directional"), rec("p1", "passed", "point")]
    said = rubric(records)["directional light"]["feedback"]
    assert said.endswith("missing-specular. Only the directional-light cases show it (their point-light twins pass): "
                         "look at what only the directional light does.")  # fmt: skip
    records.append(rec("p2", "failed", "point"))  # both lights: no such sentence
    assert "Only the" not in rubric(records)["directional light"]["feedback"]


def test_failures_sharing_two_properties_point_at_the_one_more_passing_twins_show():
    """A reviewer's Gouraud shaders that light per pixel fail only Gouraud point-light cases; one directional
    Gouraud case passes, and every Phong case: the Gouraud shaders are where to look, not the light vector."""
    def rec(case, status, light, shading, textured=False):
        r = _record(case, status, [light, "diffuse", shading, *(["texture"] if textured else [])], mistakes=[])
        r["shading"] = shading
        return r

    records = [rec("g1", "failed", "point", "gouraud"), rec("g2", "failed", "point", "gouraud", True),
               rec("g3", "passed", "directional", "gouraud"), rec("p1", "passed", "point", "phong"),
               rec("p2", "passed", "point", "phong", True)]  # fmt: skip
    scores = rubric(records)
    assert "look at the Gouraud shaders" in scores["Gouraud"]["feedback"]
    assert "light vector" not in scores["point light"]["feedback"]


def test_reading_a_hostile_source_takes_linear_time():
    """A reviewer's 201 KB of "uniform flat flat ..." took 47 s per file (a regular expression that backtracked),
    outside every time limit; an unterminated comment per line did the same to the comment stripper. The bound
    is 50 times what this takes, a robustness check rather than a benchmark."""
    import time

    from conformance.grading.glsl import declarations, strip_comments

    source = (REFERENCE / "phong.frag").read_text()
    for payload in ("\nuniform " + "flat " * 40000, "/*" * 100000, "// x\n" * 40000, "/* a */\n" * 30000,
                    "\nuniform vec3 a" + " " * 200000 + "b;", "\nuniform vec3 a/*" + "x" * 200000 + "*/b;",
                    "\n" + "layout(location=0) " * 10000 + "in vec3 q;", "\n(" + "in " * 60000 + ";"):
        start = time.perf_counter()
        found = declarations(source + payload)
        assert time.perf_counter() - start < 10.0, payload[:20]
        assert {d.name for d in found} >= {"light_pos", "Ka", "fs_out_col"}
    assert strip_comments("a /* b\nc */ d // e\nf /* g") == "a     \n     d     \nf     "
    assert [d.name for d in declarations("#version 330\nflat out vec3 c; /* uniform vec3 z; */\nuniform L l;")] == ["c", "l"]


@pytest.mark.parametrize("source, names", [
    ("#define SHADE(a) \\\n  (a + 1)\nout vec3 vs_out_pos;\nuniform vec3 light_pos;", ["vs_out_pos", "light_pos"]),
    ("#define SHADE(a) \\\r\n  (a + 1)\r\nout vec3 vs_out_pos;\r\n", ["vs_out_pos"]),
    (("sample in vec3 a;\nprecise out vec3 b;\nflat layout(location=2) in vec3 c;\nQ out vec3 n;\n"
      "layout(location=(1)) in vec2 t;"), ["a", "b", "c", "n", "t"]),
    ("void f(in vec3 a, out vec3 b);\nuniform float s;", ["s"]),
    ("#if 0\nput it in the box\n#endif\nuniform vec3 a;", ["a"]),
    ("uniform vec3 b = vec3(0, 5, 5), c[4];\nuniform mat4 M ;", ["b", "c", "M"]),
    ("struct L { vec3 p; };\nuniform L light;\nuniform Blk { vec3 q; } blk;\nout vec4 fs_out_col;", ["light", "fs_out_col"]),
])  # fmt: skip
def test_declarations_are_found_in_the_forms_glsl_allows(source, names):
    """A reviewer's comparison with the old parser: continued #define lines, qualifiers before layout, macros
    as qualifiers; a function prototype declares no input, an interface block is not read."""
    from conformance.grading.glsl import declarations

    assert [d.name for d in declarations(source)] == names


def test_folder_names_in_out_are_unique_and_never_the_batchs_own_files():
    """A reviewer's alice, alice and alice-2 became alice, alice-2 and alice-2 (one grade replaced another); a
    submission called summary.csv or with a 252-character name crashed the batch."""
    from conformance.grading.batch import MAX_NAME, _unique_names

    latin1 = os.fsdecode("caf\xe9".encode("latin-1"))  # unzipped from another encoding: no UTF-8 name
    names = _unique_names([Path("a/alice"), Path("b/alice"), Path("c/alice-2"), Path("d/summary.csv"),
                           Path("e/" + "x" * 252), Path("f/.hidden"), Path("g/Alice"), Path("h") / latin1])  # fmt: skip
    assert names[:3] == ["alice", "alice-2", "alice-2-2"] and len(set(names)) == len(names)
    assert names[3].startswith("summary.csv-") and not names[5].startswith(".")
    assert len(names[4].encode()) <= MAX_NAME
    assert names[6] == "Alice-3"  # alice and alice-2 are taken where names ignore case
    assert names[7].startswith("caf-") and names[7].encode()  # a UTF-8 name


def test_a_summary_row_without_results_is_shown(tmp_path):
    """A submission whose grading was killed has no results.json: its row crashed the summary (a reviewer's
    batch lost every later submission)."""
    row = _row("stalled", tmp_path / "stalled", "timeout: grading took longer than 200 s")
    page_path, csv_path = write_summary([row], tmp_path)
    assert "timeout: grading took longer than 200 s" in page_path.read_text()
    (csv_row,) = csv.DictReader(csv_path.open())
    assert csv_row["status"] == "error" and csv_row["score"] == ""


def test_the_summary_says_why_cases_were_left_out_of_the_score(tmp_path):
    """A reviewer's submission that deleted its directional light scored 100 %, one that tried it 67 %."""
    records = [_record("a", "passed", ["point"]), _record("b", "skipped", ["directional"],
               reason="the shader declares no uniform for directional lights (light_dir)")]  # fmt: skip
    row = _graded_row(tmp_path, "sub", records)
    assert row["score"] == 1.0
    page_path, csv_path = write_summary([row], tmp_path)
    said = "1 case: the shader declares no uniform for directional lights (light_dir)"
    assert f"Not in the score: {said}." in page_path.read_text()
    assert next(csv.DictReader(csv_path.open()))["skipped_because"] == said


def test_a_shaders_toml_that_links_out_of_the_folder_is_refused(tmp_path):
    """It was read: a link to pyproject.toml put "[build-system] is not a shading mode" in the report."""
    folder = _submission(tmp_path)
    (folder / "shaders.toml").symlink_to(ROOT / "pyproject.toml")
    with pytest.raises(SubmissionError, match="shaders.toml: outside the submission folder"):
        load_submission(folder)
    (folder / "shaders.toml").unlink()
    (folder / "shaders.toml").write_bytes(b"[phong]\nvertex = \"\xff.vert\"\n")
    with pytest.raises(SubmissionError, match=r"shaders.toml: not UTF-8 text \(byte 0xff at offset 18\)"):
        load_submission(folder)


@pytest.mark.skipif(sys.platform != "linux", reason="RLIMIT_DATA is enforced on Linux only")
def test_the_gl_worker_bounds_its_memory():
    import subprocess

    code = ("from conformance.backends.gl_worker import limit_memory\nlimit_memory(256 << 20)\n"
            "try:\n    x = bytearray(512 << 20)\nexcept MemoryError:\n    print('refused')\n")  # fmt: skip
    proc = subprocess.run([sys.executable, "-P", "-c", code], capture_output=True, text=True, check=False)
    assert proc.stdout.strip() == "refused", proc.stderr[-2000:]


def test_an_items_feedback_quotes_the_case_that_names_its_mistake_alone():
    """Case 02 (Ks = 0) cannot tell swapped Kd and Ks from a missing diffuse term; a reviewer's diffuse item quoted
    all three alternatives although 15 other cases named kd-ks-swapped alone."""
    both = _record("02", "failed", ["diffuse"], mistakes=[{"id": "kd-ks-swapped"}, {"id": "missing-diffuse"}])
    alone = _record("05", "failed", ["diffuse"], mistakes=[{"id": "kd-ks-swapped"}])
    both["diagnosis"]["sentence"], alone["diagnosis"]["sentence"] = "It looks like x or y.", "It looks like x."
    assert rubric([both, alone])["diffuse"]["feedback"] == "2 of 2 diffuse cases fail. It looks like x."


def test_likely_mistakes_are_those_of_at_least_half_the_failures():
    """A reviewer's half vector left unnormalised failed 13 cases; one named missing-specular, and the summary
    called that the submission's mistake."""
    from conformance.grading.batch import likely_mistakes

    records = [_record("a", "failed", ["specular"], mistakes=[{"id": "missing-specular"}])]
    records += [_record(f"b{i}", "failed", ["specular"], mistakes=[]) for i in range(12)]
    assert likely_mistakes(records) == []
    for r in records[1:8]:  # 7 of 13
        r["diagnosis"]["mistakes"] = [{"id": "blinn-phong"}]
    assert likely_mistakes(records) == ["blinn-phong"]
    # a compile error is diagnosed as nothing, so it does not dilute the mistakes of the modes that render
    compiled = [_record("g", "failed", ["gouraud"], mistakes=[{"id": "gouraud-per-pixel"}])]
    broken = [_record(f"p{i}", "error", ["phong"], reason="compile error:\nphong.frag:3:1: error") for i in range(5)]
    assert likely_mistakes(compiled + broken) == ["gouraud-per-pixel"]


def test_a_broken_render_a_mistake_explains_counts_against_that_mistakes_terms():
    """NaN output is an error, but no-specular-clamp explains it: it costs the specular item (a reviewer's five
    such records left every term item "not graded")."""
    nan = [_record(c, "error", ["ambient", "specular"], reason="NaN or infinite output at 10 pixels",
                   mistakes=[{"id": "no-specular-clamp"}]) for c in "abcde"]  # fmt: skip
    scores = rubric(nan)
    assert scores["specular"]["score"] == 0.0 and scores["ambient"]["score"] == 1.0


def test_a_term_is_ok_with_a_few_pixels_a_little_over_never_far_over():
    """The term check forgives a few pixels a little outside twice the tolerance (a highlight 40 times too bright
    left the ambient term 1.03x over on 1 pixel of 28 902), never one far outside (an unclamped diffuse term is
    off by 0.03 on 22 pixels of case 11)."""
    import numpy as np

    from conformance.cases import load_case
    from conformance.grading.diagnosis import diagnose_terms
    from reference_impl.expectation import mesh_expectation

    case = load_case(ROOT / "cases" / "05_sphere_phong.toml")
    exp = mesh_expectation(case.scene)
    lit = np.argwhere(exp.coverage & (exp.mask == 0))
    r, c = lit[len(lit) // 2]

    def with_error(pixel_error):
        def rerender(modified):  # the submission is the reference, but for its render without Ka
            image = mesh_expectation(modified.scene).image.copy()
            if not np.any(modified.scene.material.Ka):
                image[r, c] -= pixel_error * (2 * exp.tolerance[r, c] + 1e-5)
            return image

        return diagnose_terms(case, exp.image, exp, rerender)["ambient"]

    assert with_error(0.0) == "ok" and with_error(1.5) == "ok"
    assert with_error(5.0) == "wrong"


def test_an_output_curve_is_named_with_its_exponent_and_nothing_else_is_taken_for_one():
    """A reviewer's gamma applied twice was "all three terms wrong"; no fixed image names it, so k is fitted."""
    import numpy as np

    from conformance.cases import load_case
    from conformance.grading.diagnosis import diagnose_output_curve
    from reference_impl.expectation import mesh_expectation

    exp = mesh_expectation(load_case(ROOT / "cases" / "05_sphere_phong.toml").scene)
    E = np.clip(exp.image, 0.0, 1.0)
    twice = diagnose_output_curve(E ** (1 / 4.84), exp)
    assert twice["id"] == "output-curve" and abs(twice["evidence"]["exponent"] - 1 / 4.84) < 1e-3
    assert "pow(colour, 1/2.2) twice" in twice["description"]
    assert abs(diagnose_output_curve(E**2.2, exp)["evidence"]["exponent"] - 2.2) < 1e-2
    for not_a_curve in (0.5 * E, E + 0.05, E.astype(np.float32), np.full_like(E, np.nan)):
        assert diagnose_output_curve(not_a_curve, exp) is None


def test_an_output_cut_off_below_one_is_named_and_nothing_else_is_taken_for_it():
    """A teacher reviewer's clamp(colour, 0.0, 0.9) was told "the ambient, diffuse and specular terms are wrong"."""
    import numpy as np

    from conformance.cases import load_case
    from conformance.grading.diagnosis import blamed_terms, diagnose_output_cap
    from conformance.grading.variants import MISTAKES, render_variant
    from reference_impl.expectation import mesh_expectation

    exp = mesh_expectation(load_case(ROOT / "cases" / "05_sphere_phong.toml").scene)
    E = np.clip(exp.image, 0.0, 1.0)
    cap = diagnose_output_cap(np.minimum(E, 0.9), exp)
    assert cap["id"] == "output-capped" and cap["evidence"]["cap"] == 0.9 and "clamp(..., 0, 0.9)" in cap["fix"]
    assert blamed_terms({"mistakes": [cap]}) == set()  # no term is charged for it
    for not_a_cap in (E, 0.9 * E, E**2.2, np.minimum(E, 0.999)):
        assert diagnose_output_cap(not_a_cap, exp) is None
    # a diff reviewer's: a term missing, with the image flipped too, was taken for a cap at its brightest colour
    for name, mistake in (("03_diffuse_point_plane", "missing-diffuse"), ("15_plane_gouraud_texture", "missing-diffuse"),
                          ("05_sphere_phong", "missing-specular")):  # fmt: skip
        scene = load_case(ROOT / "cases" / f"{name}.toml").scene
        image = render_variant(scene, next(m for m in MISTAKES if m.id == mistake))
        for shown in (image, image[::-1]):
            assert diagnose_output_cap(shown, mesh_expectation(scene)) is None, (name, mistake)
    few = load_case(ROOT / "cases" / "11_high_exponent_sphere.toml").scene  # a cap that fails 7 pixels only
    exp11 = mesh_expectation(few)
    assert diagnose_output_cap(np.minimum(np.clip(exp11.image, 0.0, 1.0), 0.9), exp11)["id"] == "output-capped"


def test_a_highlight_with_another_exponent_is_told_its_exponent():
    """A reviewer's exponent off by one and another's int(specular_power) got only "the specular term is wrong"."""
    from dataclasses import replace

    import numpy as np

    from conformance.cases import load_case
    from conformance.grading.diagnosis import fit_specular_power
    from reference_impl.expectation import mesh_expectation

    scene = load_case(ROOT / "cases" / "05_sphere_phong.toml").scene
    exp = mesh_expectation(scene)
    reference = exp.image - mesh_expectation(replace(scene, material=replace(scene.material, Ks=np.zeros(3)))).image
    ls_ks = np.asarray(scene.light.Ls) * np.asarray(scene.material.Ks)
    s = scene.material.specular_power
    with np.errstate(divide="ignore", invalid="ignore"):
        other = ls_ks * np.nan_to_num((reference / ls_ks) ** ((s + 1) / s))
    judged = exp.mask == 0
    assert abs(fit_specular_power(scene, other, reference, judged) - (s + 1)) < 1e-3 * s
    assert fit_specular_power(scene, 0.5 * reference, reference, judged) is None  # a factor, not an exponent
    assert fit_specular_power(scene, reference, reference, judged) is None
    assert fit_specular_power(replace(scene, shading="gouraud"), other, reference, judged) is None


def test_a_shader_saved_with_a_byte_order_mark_is_read_without_it(tmp_path):
    """A reviewer's correct shaders, saved by a Windows editor, scored 0 %: no GLSL compiler takes the mark."""
    folder = _submission(tmp_path)
    (folder / "phong.frag").write_bytes(b"\xef\xbb\xbf" + (REFERENCE / "phong.frag").read_bytes())
    assert load_submission(folder).programs["phong"].fragment_source.startswith("#version 330")


def test_feedback_names_every_factor_the_exponent_and_the_light_the_shaders_leave_out():
    def failing(tags, *warnings):
        return [_record("a", "failed", tags, mistakes=[], warnings=warnings)]

    unused = "phong.frag:12: uniform {} is declared but unused (the compiler removed it)"
    # none of the term's factors used: a teacher's commented-out highlight (its image missing-specular's), not one
    # left unscaled
    scores = rubric([_record("a", "failed", ["specular"], mistakes=[{"id": "missing-specular"}],
                             warnings=[unused.format("Ks"), unused.format("Ls")])])  # fmt: skip
    assert scores["specular"]["feedback"].startswith("1 of 1 specular cases fail: the shaders never use Ks and Ls: "
                                                     "the specular term is not written (or a constant 0 multiplies "
                                                     "it, such as the integer division 1 / 2); add the specular term")  # fmt: skip
    # where no mistake explains the image, the term may be written without them (a teacher reviewer's white highlight)
    scores = rubric(failing(["specular"], unused.format("Ks"), unused.format("Ls")))
    assert scores["specular"]["feedback"] == ("1 of 1 specular cases fail: the shaders never use Ks and Ls: the "
                                              "specular term is not written, or written without them (a highlight in "
                                              "white, say): multiply it by Ls * Ks.")  # fmt: skip
    scores = rubric(failing(["specular"], unused.format("specular_power")))
    assert "never use specular_power: the highlight is pow(clamp(dot(e, r), 0, 1), specular_power)" in \
        scores["specular"]["feedback"]  # fmt: skip
    scores = rubric(failing(["directional"], unused.format("light_dir")))
    assert "never use light_dir: implement the directional light (toLight = -normalize(light_dir))" in \
        scores["directional light"]["feedback"]  # fmt: skip


def test_a_missing_term_whose_coefficient_is_used_is_told_where_to_look():
    """A reviewer's reflect(n, -l) and guard ndl > 0.1 were told to "add the specular term" they had written."""
    from conformance.cases import load_case
    from conformance.grading.grade import _what_the_shaders_use
    from conformance.grading.profiles import load_profile

    case, elte = load_case(ROOT / "cases" / "05_sphere_phong.toml"), load_profile("elte")

    def diagnosis(terms=None):
        return {"mistakes": [{"id": "missing-specular", "description": "the specular term is missing",
                              "fix": "add the specular term"}], "terms": terms or {}, "sentence": "old"}  # fmt: skip

    used = _what_the_shaders_use(case, diagnosis(), {"warnings": []}, elte)
    assert "the shaders use Ks, but the highlight shows (almost) nowhere: check r = reflect(-l, n)" in used["sentence"]
    ks_unused = {"warnings": ["phong.frag:20: uniform Ks is declared but unused (the compiler removed it)"]}
    assert _what_the_shaders_use(case, diagnosis(), ks_unused, elte)["sentence"] == "old"
    # a reviewer's vec3(si): the term is there, unscaled, so zeroing Ks changes nothing and it looked missing
    unscaled = _what_the_shaders_use(case, {"mistakes": [], "terms": {"specular": "missing"}, "sentence": "old"},
                                     ks_unused, elte)  # fmt: skip
    assert unscaled["terms"]["specular"] == "wrong"
    assert unscaled["sentence"].startswith("The specular term is wrong. The shaders never use Ks: multiply the specular "
                                           "term by Ks (if it is, something multiplies it by a constant 0")
    both = {"warnings": [*ks_unused["warnings"], "phong.frag:17: uniform Ls is declared but unused (the compiler removed it)"]}
    unscaled = _what_the_shaders_use(case, {"mistakes": [], "terms": {"specular": "missing"}, "sentence": "old"},
                                     both, elte)  # fmt: skip
    assert unscaled["terms"]["specular"] == "missing"  # none of its factors: not written (a teacher's commented out)
    # ... where missing-specular explains the image; where no mistake does, written without them is said too (a
    # teacher reviewer's white highlight, vec3(1) * pow(...), had been told only that it was not written)
    assert "The shaders never use Ks and Ls: the specular term is not written (or a constant 0" in _what_the_shaders_use(
        case, {**diagnosis(), "terms": {"specular": "missing"}}, both, elte)["sentence"]  # fmt: skip
    assert ("The shaders never use Ks and Ls: the specular term is not written, or written without them (a highlight "
            "in white, say): multiply it by Ls * Ks.") in unscaled["sentence"]
    # a reviewer's point-light-only solution, on a point case, is judged as it is; on a directional one it is told
    directional = load_case(ROOT / "cases" / "02_diffuse_directional_plane.toml")
    dir_unused = {"warnings": ["phong.frag:12: uniform light_dir is declared but unused (the compiler removed it)"]}
    assert _what_the_shaders_use(case, diagnosis(), dir_unused, elte)["mistakes"][0]["id"] == "missing-specular"
    # a name the profile does not find may be the course's own (lightDir): not "not implemented", --profile says
    not_found = {"warnings": ["no uniform for light_direction (light_dir): the harness cannot set it"]}
    assert _what_the_shaders_use(directional, diagnosis(), not_found, elte)["mistakes"][0]["id"] == "missing-specular"
    told = _what_the_shaders_use(directional, diagnosis(), dir_unused, elte)
    assert told["mistakes"] == [] and told["sentence"] == ("The shaders never use light_dir: the directional light is "
                                                           "not implemented (toLight = -normalize(light_dir)).")  # fmt: skip


def test_the_summary_does_not_say_the_headline_twice_nor_cut_a_sentence():
    """A reviewer's page read "point light: 12 of 13 point light cases fail; in 10 of them" (the headline cut out
    of the middle) and "in 1 of them The highlight" (a period lost)."""
    from conformance.grading.batch import _item_lines

    head = "The specular term is wrong; the other terms match."
    row = {"headline": head, "rubric": {
        "specular": {"score": 0.0, "feedback": f"3 of 3 specular cases fail. {head}"},
        "point light": {"score": 0.5, "feedback": f"12 of 13 point light cases fail; in 10 of them: {head}"},
        "Phong": {"score": 0.0, "feedback": f"2 of 2 Phong cases fail; each: {head}"},
        "flat": {"score": None, "feedback": "the submission has no flat shader"}}}  # fmt: skip
    assert _item_lines(row, ["specular", "point light", "Phong", "flat"]) == [
        ("specular", "3 of 3 specular cases fail"),
        ("point light", f"12 of 13 point light cases fail; in 10 of them: {head}"),
        ("Phong", "2 of 2 Phong cases fail")]  # fmt: skip


def test_the_summary_does_not_repeat_a_note_of_the_headline_in_each_item():
    """A teacher's summary said "The shaders declare worldIT but never use it: ..." in the headline and again in
    each of five items; a shader drawing nothing repeated "Nothing of the object was drawn" before its hint."""
    from conformance.grading.batch import _item_lines

    note = "The shaders declare worldIT but never use it: normals go through it."
    head = f"The diffuse term is wrong; the ambient term matches. {note}"
    hint = "Every Gouraud and flat case passes, so look at the Phong shaders."
    row = {"headline": head, "rubric": {
        "diffuse": {"score": 0.5, "feedback": f"1 of 2 diffuse cases fail: the diffuse term is wrong. {note} Also x."},
        "Phong": {"score": 0.0, "feedback": f"2 of 2 Phong cases fail; each: {head} {hint}", "hint": hint}}}  # fmt: skip
    assert _item_lines(row, ["diffuse", "Phong"]) == [
        ("diffuse", "1 of 2 diffuse cases fail: the diffuse term is wrong. Also x."),
        ("Phong", f"2 of 2 Phong cases fail. {hint}")]  # fmt: skip


def test_a_wrong_factor_or_offset_on_any_case_is_not_taken_for_an_output_curve():
    """A reviewer's 0.8 * La * Ka was named "raised to the power 1.07" on case 02 (Ka x 0.5 and x 1.5, lights x 0.9
    and offsets of 0.03 on other cases too): their fitted exponents agree to 0.005-0.017, a curve's to rounding."""
    import numpy as np

    from conformance.cases import load_cases
    from conformance.grading.diagnosis import diagnose_output_curve
    from reference_impl.expectation import mesh_expectation

    named = []
    for case in load_cases(ROOT / "cases"):
        exp = mesh_expectation(case.scene)
        E = np.clip(exp.image, 0.0, 1.0)
        ambient = np.asarray(case.scene.light.La) * np.asarray(case.scene.material.Ka)
        wrong = {"Ka x 0.8": E - 0.2 * ambient * exp.coverage[..., None], "Ka x 1.5": E + 0.5 * ambient * exp.coverage[..., None],
                 "x 0.9": 0.9 * E, "+ 0.03": E + 0.03 * exp.coverage[..., None]}  # fmt: skip
        named += [(case.name, what) for what, image in wrong.items() if diagnose_output_curve(image, exp)]
    assert named == []


def test_a_mistake_whose_terms_would_check_otherwise_is_not_named():
    """A reviewer's pow(specular_power, x) turned every pixel white: the image of "no lighting", which the feedback
    named, while the term check found its ambient and diffuse terms right (no lighting has neither)."""
    from conformance.cases import load_case
    from conformance.grading.diagnosis import _terms_contradict
    from reference_impl.expectation import mesh_expectation

    case = load_case(ROOT / "cases" / "05_sphere_phong.toml")
    expected, observed = mesh_expectation(case.scene), {"ambient": "ok", "diffuse": "ok", "specular": "wrong"}
    assert _terms_contradict(case, "no-lighting", expected, observed, {})
    assert not _terms_contradict(case, "blinn-phong", expected, observed, {})  # its terms check just so
    assert _terms_contradict(case, "missing-ambient", expected, observed, {})
    assert not _terms_contradict(case, "missing-ambient", expected, {"ambient": "missing", "diffuse": "ok",
                                                                     "specular": "ok"}, {})  # fmt: skip


def test_a_normal_matrix_the_shaders_never_read_is_said_where_the_diffuse_term_is_off():
    """A teacher's normal through inverse(transpose(view * world)), worldIT declared and unused, was told to check
    the light vector (a minority light-direction-sign)."""
    from conformance.cases import load_case
    from conformance.grading.grade import _what_the_shaders_use
    from conformance.grading.profiles import load_profile

    case, elte = load_case(ROOT / "cases" / "05_sphere_phong.toml"), load_profile("elte")
    unused = {"warnings": ["phong.vert:9: uniform worldIT is declared but unused (the compiler removed it)"]}
    diagnosis = {"mistakes": [], "terms": {"ambient": "ok", "diffuse": "wrong", "specular": "wrong"}, "sentence": "old"}
    told = _what_the_shaders_use(case, diagnosis, unused, elte, {"worldIT", "MVP", "world"})
    assert told["sentence"].endswith("phong.vert declares worldIT but never uses it: normals go to world space "
                                     "through it, n = (worldIT * vec4(vs_in_norm, 0)).xyz.")  # fmt: skip
    specular_only = {**diagnosis, "terms": {"ambient": "ok", "diffuse": "ok", "specular": "wrong"}}
    assert "worldIT" not in _what_the_shaders_use(case, specular_only, unused, elte, {"worldIT"})["sentence"]


def test_an_eye_position_the_shaders_never_read_rules_out_the_highlight_mistakes():
    """A reviewer's e = normalize(-position) was told reflect-sign in the headline and missing-specular in three items;
    shaders that light in view space (they use the view matrix) need no eye position and are told as before."""
    from conformance.cases import load_case
    from conformance.grading.grade import _what_the_shaders_use
    from conformance.grading.profiles import load_profile

    case, elte = load_case(ROOT / "cases" / "05_sphere_phong.toml"), load_profile("elte")
    diagnosis = {"mistakes": [{"id": "reflect-sign", "description": "d", "fix": "f"}],
                 "terms": {"ambient": "ok", "diffuse": "ok", "specular": "wrong"}, "sentence": "old"}  # fmt: skip
    eye_unused = {"warnings": ["phong.frag:14: uniform eye_pos is declared but unused (the compiler removed it)"]}
    told = _what_the_shaders_use(case, diagnosis, eye_unused, elte, {"eye_pos", "MVP", "world"})
    assert told["mistakes"] == [] and told["sentence"] == (
        "The specular term is wrong; the ambient and diffuse terms match. The shaders never use the eye position "
        "eye_pos: the view vector is e = normalize(eye_pos - position).")  # fmt: skip
    in_view_space = _what_the_shaders_use(case, diagnosis, eye_unused, elte, {"eye_pos", "MVP", "world", "view"})
    assert in_view_space["mistakes"] == diagnosis["mistakes"]
    blinn = {**diagnosis, "mistakes": [{"id": "no-lighting", "description": "d", "fix": "f"}]}
    assert _what_the_shaders_use(case, blinn, eye_unused, elte, {"eye_pos"})["mistakes"] == blinn["mistakes"]


def test_a_term_that_shows_nowhere_though_its_coefficient_is_used_is_told_where_to_look():
    """A reviewer's toLight = normalize(light_pos - eye_pos) lit nothing on some cases: "the diffuse term is missing",
    though the shaders multiply by Kd; and the eye position note was lost where no mistake had been named."""
    from conformance.cases import load_case
    from conformance.grading.grade import _what_the_shaders_use
    from conformance.grading.profiles import load_profile

    case, elte = load_case(ROOT / "cases" / "04_specular_plane.toml"), load_profile("elte")
    diagnosis = {"mistakes": [], "terms": {"ambient": "ok", "diffuse": "missing", "specular": "missing"}, "sentence": "old"}
    told = _what_the_shaders_use(case, diagnosis, {"warnings": []}, elte, {"eye_pos", "Kd", "Ks"})
    assert told["sentence"] == (
        "The diffuse and specular terms are missing; the ambient term matches. The shaders use Ks, but the highlight "
        "shows (almost) nowhere: check r = reflect(-l, n) (the incident direction first, then the normal), dot(e, r) "
        "and the guard ndl > 0. The shaders use Kd, but the diffuse light shows (almost) nowhere: check the light "
        "vector (l = normalize(light_pos - position) for a point light, -normalize(light_dir) for a directional one) "
        "and clamp(dot(l, n), 0, 1).")  # fmt: skip
    eye_unused = {"warnings": ["phong.frag:14: uniform eye_pos is declared but unused (the compiler removed it)"]}
    wrong = {**diagnosis, "terms": {"ambient": "ok", "diffuse": "ok", "specular": "wrong"}}
    assert _what_the_shaders_use(case, wrong, eye_unused, elte, {"eye_pos"})["sentence"].endswith(
        "The shaders never use the eye position eye_pos: the view vector is e = normalize(eye_pos - position).")


def test_only_the_cases_that_broke_alike_are_named():
    """A reviewer's NaN on case 11 and a timeout on case 08 were both listed under the NaN."""
    records = [_record("11_high_exponent_sphere", "error", ["directional"], reason="NaN or infinite output at 3 pixels"),
               _record("08_grazing_light", "error", ["directional"], reason="timeout: the render took longer than 20 s"),
               _record("02_diffuse_directional_plane", "passed", ["directional"])]  # fmt: skip
    said = rubric(records)["directional light"]["feedback"]
    assert said.endswith("NaN or infinite output at 3 pixels (case 11_high_exponent_sphere)"), said


def test_a_render_that_broke_in_one_case_of_an_item_names_the_case():
    """A teacher's NaN on case 11 only: the feedback said where the NaN was in the image, not in which case."""
    records = [_record("11_high_exponent_sphere", "error", ["directional"], reason="NaN or infinite output at 3 pixels"),
               _record("02_diffuse_directional_plane", "passed", ["directional"])]  # fmt: skip
    assert rubric(records)["directional light"]["feedback"] == (
        "1 of 2 directional light cases fail: NaN or infinite output at 3 pixels (case 11_high_exponent_sphere)")


@pytest.mark.parametrize("named, mistake, charged", [(3, "output-curve", False), (3, "srgb-output", False),
                                                     (2, "output-curve", True), (3, "texture-v-flipped", True)])  # fmt: skip
def test_an_output_curve_named_on_most_failures_stands_for_the_unnamed_ones(named, mistake, charged):
    """A teacher's sqrt() output was named output-curve on 16 of 21 cases; the 5 of narrow colour range named
    nothing, their term check found every term wrong, and ambient, diffuse and specular were charged. Where a
    mistake of the output is named on more than half of the failures, such cases count against the mode and the
    light only. Where it is named on half (2 of 4), or the mistake is the texture's (which spares untextured cases),
    the terms are charged as before; and a case that names a lighting mistake is charged whatever the others say."""
    every_term_wrong = {"ambient": "wrong", "diffuse": "wrong", "specular": "not in case"}
    tags = ["ambient", "diffuse", "point", "phong"]
    records = [_record(f"c{i}", "failed", tags, mistakes=[{"id": mistake}]) for i in range(named)]
    records += [_record(f"u{i}", "failed", tags, mistakes=[]) for i in range(2)]
    for r in records[named:]:
        r["diagnosis"]["terms"] = every_term_wrong
    items = rubric(records)
    assert (items["ambient"]["score"] < 1) is charged and (items["diffuse"]["score"] < 1) is charged
    assert items["point light"]["score"] == 0 and items["Phong"]["score"] == 0
    if not charged:  # one more curve keeps the majority: the lighting mistake is charged, the unnamed ones are not
        more = [_record("c", "failed", tags, mistakes=[{"id": mistake}]), _record("m", "failed", tags, mistakes=[
            {"id": "missing-diffuse"}])]  # fmt: skip
        diffuse = rubric([*records, *more])["diffuse"]
        assert (diffuse["passed"], diffuse["judged"]) == (named + 3, named + 4)


def test_a_mistake_the_passing_cases_rule_out_is_not_the_submissions():
    """A teacher's directional light lit as a point at light_dir was named normal-inward on every directional case,
    and that headed the row, though every point-light case passed, which an inward normal fails."""
    from conformance.cases import load_cases
    from conformance.grading.batch import likely_mistakes
    from conformance.grading.grade import _rule_out_by_passes

    cases = load_cases(ROOT / "cases", ["02_*", "05_*", "08_*"])  # directional, point, directional
    inward = [{"id": "normal-inward"}]
    records = [_record("02_diffuse_directional_plane", "failed", ["directional"], mistakes=inward),
               _record("05_sphere_phong", "passed", ["point"]),
               _record("08_grazing_light", "failed", ["directional"], mistakes=inward)]  # fmt: skip
    assert likely_mistakes(records) == ["normal-inward"]
    _rule_out_by_passes(records, cases)
    assert records[1]["ruled_out"] == ["normal-inward"]  # an inward normal fails case 05
    assert likely_mistakes(records) == ["normal-inward"]  # 2 name it, 1 rules it out
    records += [dict(records[1]), dict(records[1])]  # two more passing cases that would show it
    assert likely_mistakes(records) == []  # ruled out by more cases (3) than name it (2)
    # a mistake a passing case cannot show is not ruled out by it: a wrong directional light on a point-light case
    sign = [dict(r, diagnosis={**r["diagnosis"], "mistakes": [{"id": "light-direction-sign"}]}) if r["status"] == "failed"
            else {k: v for k, v in r.items() if k != "ruled_out"} for r in records]  # fmt: skip
    _rule_out_by_passes(sign, cases)
    assert sign[1]["ruled_out"] == [] and likely_mistakes(sign) == ["light-direction-sign"]
    # a mistake named second, beside one with the same image there, is ruled out too (a diff reviewer's finding)
    both = [dict(r, diagnosis={**r["diagnosis"], "mistakes": [{"id": "light-direction-sign"}, {"id": "normal-inward"}]})
            if r["status"] == "failed" else r for r in sign]  # fmt: skip
    _rule_out_by_passes(both, cases)
    assert both[1]["ruled_out"] == ["normal-inward"]


def test_a_mistake_of_one_light_alone_does_not_explain_the_other_lights_failures():
    """A teacher reviewer's squared exponent failed 15 point-light highlights, and its directional item was told
    specular-point-light-only, which changes no point-light case."""
    from conformance.grading.grade import ruled_out

    point = _record("p", "failed", ["point", "specular", "phong"], mistakes=[])
    point["diagnosis"]["terms"] = {"ambient": "ok", "diffuse": "ok", "specular": "wrong"}
    directional = _record("d", "failed", ["directional", "specular", "phong"],
                          mistakes=[{"id": "specular-point-light-only"}])  # fmt: skip
    # two point-light highlights wrong and unexplained outnumber the one directional case that names it
    assert ruled_out("specular-point-light-only", [point, dict(point, case="p2"), directional], {"phong"})
    assert not ruled_out("specular-point-light-only", [point, directional], {"phong"})  # one against one: kept
    assert not ruled_out("specular-point-light-only", [directional], {"phong"})
    # a directional mistake of two terms beside a point-light highlight slip is not ruled out by it
    directional["diagnosis"]["mistakes"] = [{"id": "light-direction-sign"}]
    assert not ruled_out("light-direction-sign", [point, dict(point, case="p2"), directional], {"phong"})


def test_a_position_from_gl_fragcoord_is_the_diagnosis():
    """A teacher reviewer's p = gl_FragCoord.xyz was headed normal-inward, with advice about derivatives."""
    from conformance.cases import load_case
    from conformance.grading.grade import _what_the_shaders_use
    from conformance.grading.profiles import load_profile

    case = load_case(Path(__file__).resolve().parents[2] / "cases" / "05_sphere_phong.toml")
    found = {"mistakes": [{"id": "normal-inward"}], "terms": {"ambient": "ok", "diffuse": "wrong", "specular": "wrong"},
             "sentence": "It looks like the normal points into the surface"}  # fmt: skip
    info = {"warnings": ["phong.frag: reads gl_FragCoord, which is in window coordinates (pixels, and depth ..."]}
    told = _what_the_shaders_use(case, found, info, load_profile("elte"), {"Ka", "Kd", "Ks", "eye_pos"})
    assert told["mistakes"] == [] and told["sentence"].startswith(
        "The diffuse and specular terms are off, and phong.frag reads gl_FragCoord, which is in window coordinates")
    assert _what_the_shaders_use(case, found, {}, load_profile("elte"), {"Ka", "Kd", "Ks", "eye_pos"})["mistakes"]


def test_view_space_shaders_reading_the_world_eye_are_told_where_the_eye_is():
    """A teacher's view-space shader kept eye_pos, a world position: only "the specular term is wrong" was said."""
    from conformance.cases import load_case
    from conformance.grading.grade import _what_the_shaders_use
    from conformance.grading.profiles import load_profile

    case = load_case(Path(__file__).resolve().parents[2] / "cases" / "05_sphere_phong.toml")
    found = {"mistakes": [], "terms": {"ambient": "ok", "diffuse": "ok", "specular": "wrong"}, "sentence": "x"}
    told = _what_the_shaders_use(case, found, {}, load_profile("elte"), {"Ka", "Kd", "Ks", "view", "eye_pos"})
    assert told["view_space"] and ("The shaders light in view space and read eye_pos, which is in world space: in view "
                                   "space the eye is at the origin, e = normalize(-position)") in told["sentence"]
    # no eye uniform at all: the eye is taken from the view matrix (a teacher reviewer's inverse(view)[2].xyz, the
    # wrong column, was told it read eye_pos)
    told = _what_the_shaders_use(case, found, {}, load_profile("elte"), {"Ka", "Kd", "Ks", "view"})
    assert "read eye_pos" not in told["sentence"] and ("The shaders declare no eye position and read view: the eye it "
                                                       "holds is inverse(view)[3].xyz in world space") in told["sentence"]
    # the diffuse light wrong too: not the eye alone (a teacher reviewer's normal alone through view * worldIT)
    found = {"mistakes": [], "terms": {"ambient": "ok", "diffuse": "wrong", "specular": "wrong"}, "sentence": "x"}
    told = _what_the_shaders_use(case, found, {}, load_profile("elte"), {"Ka", "Kd", "Ks", "view", "eye_pos"})
    assert "e = normalize(-position)" not in told["sentence"]
    assert ("The shaders read view, and the diffuse light is wrong too: the position, the normal, the light and the "
            "eye must all be in one space") in told["sentence"]


def test_the_fitted_exponent_is_said_in_the_specular_item():
    """A teacher's halved exponent: the fit was said in the Phong and light items, not in the specular one. Another's
    1.0 / specular_power was told "pow(..., 0.0017 x specular_power)", and "pow(..., 0)" in a case's sentence."""

    def fitted(slip):
        records = []
        for case, power in (("a", 25.0), ("b", 7.5)):
            r = _record(case, "failed", ["point", "specular"], mistakes=[])
            r["diagnosis"].update(terms={"ambient": "ok", "diffuse": "ok", "specular": "wrong"},
                                  specular_power={"case": power, "fitted": slip(power)})  # fmt: skip
            records.append(r)
        return rubric(records)["specular"]["feedback"]

    assert fitted(lambda s: s / 2) == (
        "2 of 2 specular cases fail: the specular term is wrong. The highlights look like pow(..., specular_power / "
        "2) (pow(..., 12.5) where specular_power is 25): use the exponent as it is given.")  # fmt: skip
    assert "look like pow(..., 1 / specular_power) (pow(..., 0.04) where specular_power is 25)" in fitted(lambda s: 1 / s)
    assert "look like pow(..., 32 whatever specular_power is) (pow(..., 32)" in fitted(lambda s: 32.0)
    assert "look like pow(..., 0.3 x specular_power) (pow(..., 7.5)" in fitted(lambda s: 0.3 * s)
    from conformance.grading.diagnosis import sentence

    said = sentence([], {"specular": "wrong"}, specular_power={"case": 24.0, "fitted": 1 / 24})
    assert "The highlight looks like pow(..., 0.04167, which is 1 / specular_power) where specular_power is 24" in said
    # a diff reviewer's: case 11's exponent + 1 read "1.5e+03", and at s = 2 a halved exponent is s - 1 as well
    said = sentence([], {"specular": "wrong"}, specular_power={"case": 1501.0, "fitted": 1502.0})
    assert "pow(..., 1502, which is specular_power + 1) where specular_power is 1501" in said
    said = sentence([], {"specular": "wrong"}, specular_power={"case": 2.0, "fitted": 1.0})
    assert "pow(..., 1) where specular_power is 2" in said


def test_a_ruled_out_mistake_does_not_head_the_summary_row(tmp_path):
    """A teacher's gl_FragCoord position: normal-inward was dropped from the mistakes column (more cases rule it out
    than name it) and still headed the row, through the fallback to the commonest sentence."""
    import json

    from conformance.grading.batch import _row

    inward = [{"id": "normal-inward"}]
    records = [_record("a", "failed", ["point"], mistakes=inward)] + [
        {**_record(c, "passed", ["point"]), "ruled_out": ["normal-inward"]} for c in "bc"]
    records[0]["diagnosis"]["terms"] = {"ambient": "ok", "diffuse": "wrong", "specular": "ok"}
    (tmp_path / "results.json").write_text(json.dumps({"records": records}))
    row = _row("sub", tmp_path, None)
    assert row["mistakes"] == [] and row["headline"] == "The diffuse term is wrong; the ambient and specular terms match."


def test_a_ruled_out_mistake_is_left_out_of_a_sentence_naming_others(tmp_path):
    """A teacher reviewer's Gouraud light_dir sign was headed "light-direction-sign or normal-inward", though the
    passing Gouraud cases rule normal-inward out (it fails them) and the mistakes column had dropped it."""
    from conformance.grading.diagnosis import sentence

    sign = {"id": "light-direction-sign", "description": "the directional light points the other way",
            "fix": "toLight = -normalize(light_dir)"}
    inward = {"id": "normal-inward", "description": "the normal points in", "fix": "make it point out"}
    records = [_record("a", "failed", ["directional"], mistakes=[sign, inward])] + [
        {**_record(c, "passed", ["point"]), "ruled_out": ["normal-inward"]} for c in "bc"]
    lead = "The output reaches 1e+30 at 3 pixels, a million times more than any lighting of this case: ...?"
    records[0]["diagnosis"]["sentence"] = f"{lead} {sentence([sign, inward], {})} A note."
    row = _graded_row(tmp_path, "sub", records)
    assert row["mistakes"] == ["light-direction-sign"]
    # the rest of the sentence stays (a diff reviewer's absurd output had lost its lead)
    assert row["headline"] == (f"{lead} It looks like the directional light points the other way "
                               "(light-direction-sign): toLight = -normalize(light_dir). A note.")


def test_files_the_file_system_cannot_resolve_are_told_not_raised(tmp_path):
    """A teacher's gouraud.vert linked to itself and a 300-character name in shaders.toml ended in tracebacks, and a
    NUL in a name said only "embedded null byte"."""
    folder = _submission(tmp_path)
    (folder / "gouraud.vert").symlink_to("gouraud.vert")
    (folder / "gouraud.frag").write_text((REFERENCE / "phong.frag").read_text())
    sub = load_submission(folder)
    assert "phong" in sub.programs and "a link that leads back to itself" in sub.broken["gouraud"]
    (folder / "shaders.toml").write_text(f'[phong]\nvertex = "{"v" * 300}.vert"\nfragment = "phong.frag"\n')
    with pytest.raises(SubmissionError, match=r"cannot be read \(File name too long\)"):
        load_submission(folder)
    (folder / "shaders.toml").write_text('[phong]\nvertex = "phong.vert\\u0000"\nfragment = "phong.frag"\n')
    with pytest.raises(SubmissionError, match=r"\[phong\] vertex = 'phong.vert\\x00' is no file name"):
        load_submission(folder)


def test_lines_ended_by_a_carriage_return_alone_are_lines():
    """GLSL ends a line at CR too: a teacher's CR-only file was read as one comment line (no output declared), and
    one stray CR hid the uniform eye_pos in the comment before it."""
    from conformance.grading.glsl import declarations

    source = (REFERENCE / "phong.frag").read_text()
    for text in (source.replace("\n", "\r"), source.replace("uniform vec3 eye_pos;", "// the eye\runiform vec3 eye_pos;")):
        folder = Path(tempfile.mkdtemp())
        (folder / "phong.vert").write_text((REFERENCE / "phong.vert").read_text())
        (folder / "phong.frag").write_bytes(text.encode())
        read = load_submission(folder).programs["phong"].fragment_source
        assert "\r" not in read and {"eye_pos", "fs_out_col"} <= {d.name for d in declarations(read)}


def test_the_batchs_copy_of_the_cases_keeps_the_files_they_refer_to_outside_their_folder(tmp_path):
    """A case reviewer's mesh at ../../suite/cases/meshes/torus.obj ran in `run`, and crashed every submission of a
    batch: only the case folder had been copied."""
    from conformance.cases import load_cases
    from conformance.grading.batch import _snapshot

    (tmp_path / "shared").mkdir()
    (tmp_path / "shared" / "torus.obj").write_bytes((ROOT / "cases" / "meshes" / "torus.obj").read_bytes())
    folder = tmp_path / "mine" / "cases"
    folder.mkdir(parents=True)
    text = (ROOT / "cases" / "14_mesh_torus.toml").read_text()
    (folder / "torus.toml").write_text(text.replace('file = "meshes/torus.obj"', 'file = "../../shared/torus.obj"'))
    copy = _snapshot(folder, None, tmp_path / "out" / ".cases")
    (case,) = load_cases(copy)
    assert copy.is_relative_to(tmp_path / "out" / ".cases") and case.files[0].is_relative_to(tmp_path / "out")
    assert case.hash == load_cases(folder)[0].hash


def test_a_shader_that_is_no_regular_file_is_told_so(tmp_path):
    """A teacher's phong.frag made a named pipe was told "missing" (and reading it would block)."""
    folder = _submission(tmp_path)
    (folder / "phong.frag").unlink()
    os.mkfifo(folder / "phong.frag")
    with pytest.raises(SubmissionError, match=r"phong\.frag: not a regular file \(a named pipe"):
        load_submission(folder)


def test_the_headline_keeps_what_more_was_found_after_the_commonest_sentence(tmp_path):
    """A teacher's (s + 2) / (2 pi) highlight: its factor differs from case to case (it is the case's own number), so
    the sentence without it, of the three textured cases, had headed the row."""
    plain = "The specular term is wrong; the ambient and diffuse terms match."
    said = [plain] * 3 + [f"{plain} The specular light is {f} times the model's everywhere." for f in (4.3, 4.3, 2.7)]
    records = [_record(f"c{i}", "failed", ["point", "specular"], mistakes=[]) for i in range(len(said))]
    for r, sentence in zip(records, said):
        r["diagnosis"].update(terms={"ambient": "ok", "diffuse": "ok", "specular": "wrong"}, sentence=sentence)
    assert _graded_row(tmp_path, "w02", records)["headline"] == f"{plain} The specular light is 4.3 times the model's everywhere."
    assert _graded_row(tmp_path, "w02", records[:4])["headline"] == plain  # one case of four says more: the commonest heads


def test_a_light_channel_two_channels_share_is_told_as_either():
    """A diff reviewer's: case 19's Ld = (0.9, 0.9, 0.85) cannot tell Ld.g from Ld.r, and Ld.r alone was told."""
    import numpy as np

    from conformance.grading.diagnosis import fit_light_channel

    rng = np.random.default_rng(1)
    ref = rng.uniform(0.05, 0.5, (2000, 3))
    judged = np.ones(2000, bool)
    light = np.array([0.9, 0.9, 0.85])
    sub = ref * (light[1] / light)  # written with Ld.g
    assert fit_light_channel(sub, ref, sub, judged, light) == [0, 1]
    assert fit_light_channel(ref * 0.5, ref, ref * 0.5, judged, light) == []  # a factor, not a channel
    assert fit_light_channel(sub, ref, sub, judged, np.array([0.8, 0.8, 0.8])) == []  # grey: any channel is it


def test_a_term_written_with_another_lights_colour_is_told_which():
    """A teacher reviewer's ambient Ka * Ld was told "La.g" (case 01's Ld is its La's green) and a specular Ld * Ks
    a factor; another light's colour is told where its ratio to the term's own differs between the channels (else
    it is any factor, and a diff reviewer's halved diffuse light had been told La * Kd), and a light of (1, 1, 1) is
    not told (it is the light left out as well)."""
    from types import SimpleNamespace

    import numpy as np

    from conformance.grading.diagnosis import _factor_said, fit_written, other_lights

    rng = np.random.default_rng(2)
    ref = rng.uniform(0.05, 0.5, (2000, 3))
    judged = np.ones(2000, bool)
    light = SimpleNamespace(La=np.array([0.5, 0.4, 0.3]), Ld=np.array([0.8, 0.8, 0.8]), Ls=np.array([1.0, 0.9, 0.6]))
    sub = ref * (light.Ld / light.La)
    assert fit_written(sub, ref, sub, judged, other_lights(light, "ambient")) == ["Ld"]
    assert fit_written(ref * (light.Ls / light.Ld), ref, ref, judged, other_lights(light, "diffuse")) == ["Ls"]
    assert fit_written(ref * 0.5, ref, ref * 0.5, judged, other_lights(light, "ambient")) == []  # a factor, no light's
    assert fit_written(ref * rng.uniform(1.5, 2.5, ref.shape), ref, ref, judged, other_lights(light, "ambient")) == []
    grey = SimpleNamespace(La=np.full(3, 0.5), Ld=np.full(3, 1.0), Ls=np.full(3, 1.0))
    assert fit_written(ref * 0.5, ref, ref, judged, other_lights(grey, "diffuse")) == []  # La / Ld is one factor
    assert "is it written with La instead of Ld" in _factor_said("diffuse", 0.5, 25.0, grey)
    white = SimpleNamespace(La=light.La, Ld=light.Ld, Ls=np.ones(3))
    assert fit_written(ref / light.La, ref, ref, judged, other_lights(white, "ambient")) == []  # Ka alone, or Ls * Ka


def test_a_term_written_with_a_factors_channels_reordered_is_told_which():
    """A teacher reviewer's Ls.bgr * Ks was told Ld * Ks on the case whose Ld is its Ls reversed, and only that the
    specular term is wrong on the others: each reordering of the light's or the coefficient's channels is tried,
    one that changes no channel's ratio (a grey factor) is not told, nor is a factor or noise."""
    from types import SimpleNamespace

    import numpy as np

    from conformance.grading.diagnosis import _other_light_said, fit_written, swizzles

    rng = np.random.default_rng(3)
    ref = rng.uniform(0.05, 0.5, (2000, 3))
    judged = np.ones(2000, bool)
    light = SimpleNamespace(La=np.full(3, 0.3), Ld=np.full(3, 0.8), Ls=np.array([0.6, 0.8, 1.0]))
    material = SimpleNamespace(Ka=np.full(3, 0.2), Kd=np.full(3, 0.7), Ks=np.array([0.9, 0.5, 0.7]))
    bgr = ref * light.Ls[[2, 1, 0]] / light.Ls
    assert fit_written(bgr, ref, bgr, judged, swizzles(light, material, "specular")) == ["Ls.bgr * Ks"]
    gbr = ref * material.Ks[[1, 2, 0]] / material.Ks
    assert fit_written(gbr, ref, gbr, judged, swizzles(light, material, "specular")) == ["Ls * Ks.gbr"]
    assert fit_written(ref * 0.5, ref, ref * 0.5, judged, swizzles(light, material, "specular")) == []  # a factor
    assert fit_written(ref * rng.uniform(0.5, 1.5, ref.shape), ref, ref, judged, swizzles(light, material, "specular")) == []
    assert fit_written(ref, ref, ref, judged, swizzles(light, material, "diffuse")) == []  # grey Ld and Kd: no order tells
    said = _other_light_said("specular", ["Ls.bgr * Ks"])
    assert said == "The specular light is Ls.bgr * Ks: it is Ls * Ks, each channel its own."
    assert "Ld * Ks or Ls.bgr * Ks: it is Ls * Ks, the specular light's own colour" in _other_light_said(
        "specular", ["Ld * Ks", "Ls.bgr * Ks"])


def test_a_grey_colour_left_out_of_a_term_is_told_by_its_factor():
    """A teacher reviewer's specular Ks * si (Ls = 0.9 left out) was told "1.11 times the model's: look for ... a
    vector that is not of unit length"."""
    from types import SimpleNamespace

    import numpy as np

    from conformance.grading.diagnosis import _factor_said

    light = SimpleNamespace(La=np.full(3, 0.5), Ld=np.full(3, 0.8), Ls=np.full(3, 0.9))
    material = SimpleNamespace(Ka=np.full(3, 0.2), Kd=np.full(3, 0.7), Ks=np.full(3, 0.6))
    assert "which is 1 / Ls: is Ls left out of the specular term (Ls * Ks * ...)?" in _factor_said(
        "specular", 1 / 0.9, 25.0, light, material)
    assert "which is 1 / Kd: is Kd left out" in _factor_said("diffuse", 1 / 0.7, 25.0, light, material)
    assert "left out" not in _factor_said("diffuse", 1.3, 25.0, light, material)  # no colour's inverse


def test_a_constant_added_to_the_colour_is_fitted():
    """A teacher reviewer's La * Ka + 0.05 scored 0 % with every term told right and nothing named."""
    from types import SimpleNamespace

    import numpy as np

    from conformance.grading.diagnosis import fit_constant_offset

    rng = np.random.default_rng(3)
    image = rng.uniform(0.1, 0.8, (40, 40, 3))
    expected = SimpleNamespace(image=image, tolerance=np.full(image.shape, 1e-4))
    judged = np.ones((40, 40), bool)
    np.testing.assert_allclose(fit_constant_offset(image + [0.05, 0.05, 0.02], expected, judged), [0.05, 0.05, 0.02])
    assert fit_constant_offset(image, expected, judged) is None  # right
    assert fit_constant_offset(image * 1.1, expected, judged) is None  # a factor, not a constant
    assert fit_constant_offset(image + rng.uniform(0.0, 0.1, image.shape), expected, judged) is None  # noise
    # a teacher reviewer's exp instead of pow: the model plus Ls Ks where the highlight is 0, inf inside it
    overflowing = image + [0.05, 0.05, 0.02]
    overflowing[:4, :4] = np.inf
    assert fit_constant_offset(overflowing, expected, judged) is None
    saturated = image + [0.05, 0.05, 0.02]
    saturated[:25] = 1.0  # most of the object clipped: the offset is not seen "everywhere"
    assert fit_constant_offset(saturated, expected, judged) is None


def test_every_term_one_factor_off_is_told_as_the_whole_lightings():
    """A teacher reviewer's (ambient + diffuse + specular) / 3.0 was told the diffuse and the specular light 0.333
    times the model's, the ambient only wrong (a term the same everywhere gets no factor of its own)."""
    import numpy as np

    from conformance.grading.diagnosis import _whole_lighting_factor

    rng = np.random.default_rng(3)
    judged = np.ones(500, bool)
    ambient, diffuse = np.full((500, 3), 0.05), rng.uniform(0.05, 0.6, (500, 3))
    third = {"ambient": (ambient / 3, ambient), "diffuse": (diffuse / 3, diffuse)}
    wrong = {"ambient": "wrong", "diffuse": "wrong", "specular": "not in case"}
    rendered = (ambient + diffuse) / 3
    assert abs(_whole_lighting_factor(wrong, third, rendered, judged) - 1 / 3) < 1e-9
    ambient_right = {**third, "ambient": (ambient, ambient)}
    assert _whole_lighting_factor(wrong, ambient_right, rendered, judged) is None
    assert _whole_lighting_factor({**wrong, "ambient": "ok"}, third, rendered, judged) is None
    # a term missing beside two halved ones is no factor of the whole (a diff reviewer's)
    missing = {"ambient": "missing", "diffuse": "wrong", "specular": "wrong"}
    halves = {"ambient": (0 * ambient, ambient), "diffuse": (diffuse / 2, diffuse), "specular": (diffuse / 2, diffuse)}
    assert _whole_lighting_factor(missing, halves, rendered, judged) is None


def test_nan_output_no_mistake_makes_is_told_where_to_look():
    """A teacher reviewer's NaN stripes were an error "NaN or infinite output at 733 pixels" whose diagnosis also
    said "The image differs from the expected one, but no single known mistake or term explains it"."""
    from conformance.grading.diagnosis import sentence

    unknown = dict.fromkeys(("ambient", "diffuse", "specular"), "unknown (NaN output)")
    assert sentence([], unknown).startswith("No known mistake makes NaN or infinity at these pixels: look for a division")
    assert sentence([], dict.fromkeys(unknown, "ok")).startswith("The image differs from the expected one")


def test_a_mistake_the_case_cannot_tell_explains_no_failure():
    """A teacher reviewer's near miss on case 12 (the view and light vectors normalised per vertex) was named 15
    mistakes, among them no-texture and provoking-first, which leave case 12 as the lab's: its grading expectation is
    the middle of the admissible range, and the lab's image nearer the render than that middle."""
    import numpy as np

    from conformance.cases import load_case
    from conformance.grading.diagnosis import diagnose_mistakes, mistakes_shown
    from conformance.grading.variants import MISTAKES, Variant, grading_expectation, render_variant
    from reference_impl.expectation import mesh_expectation

    case = load_case(ROOT / "cases" / "12_nonuniform_scale.toml")
    expected = grading_expectation(case.scene, mesh_expectation(case.scene))
    exact = mesh_expectation(case.scene)
    rendered = render_variant(case.scene, Variant("lab", "the lab's solution"))
    # a near miss: where the admissible range is widest, just beyond it on the lab's side
    away = np.sign(rendered - expected.image)
    wide = (expected.mask == 0) & (np.abs(rendered - expected.image).max(axis=-1) > 1e-4)
    rendered[wide] += 3 * away[wide] * exact.tolerance[wide]
    named = {m["id"] for m in diagnose_mistakes(case, rendered, expected, graded=True)}
    by_id = {m.id: m for m in MISTAKES}
    assert set(mistakes_shown(case, [by_id[i] for i in named], expected)) == named, named
    assert not {"no-texture", "provoking-first", "texture-v-flipped"} & named


def test_a_background_off_by_less_than_a_step_is_output_precision_only_where_it_is_a_rounding():
    """A diff reviewer's: any colour within 1/255 of the background was said to be its rounding (0.251 for 0.25)."""
    import numpy as np

    from conformance.grading.diagnosis import diagnose_background
    from reference_impl.expectation import Expectation

    bg = np.array([0.25, 0.3, 0.35])
    coverage = np.zeros((16, 16), bool)
    expected = Expectation("mesh", np.broadcast_to(bg, (16, 16, 3)).copy(), np.full((16, 16, 3), 1e-6),
                           np.zeros((16, 16), np.uint8), coverage)  # fmt: skip
    half = np.broadcast_to(bg.astype(np.float16).astype(np.float64), (16, 16, 3))
    assert diagnose_background(half, expected, bg)["id"] == "output-precision"
    assert diagnose_background(np.broadcast_to(bg + 0.001, (16, 16, 3)), expected, bg)["id"] == "background"


def test_a_named_mistake_is_charged_only_for_the_terms_its_case_checks_off():
    """A teacher reviewer's view vector from the model-space position (gouraud.vert and flat.vert) was named
    model-space-position, which spoils the diffuse and the specular term, on two flat cases whose own term checks
    found the diffuse term right: the diffuse item lost them. Where the checks find none off, the mistake's terms
    stand; where they are unknown, too."""
    from conformance.grading.diagnosis import blamed_terms

    named = {"mistakes": [{"id": "model-space-position"}]}
    assert blamed_terms({**named, "terms": {"ambient": "ok", "diffuse": "ok", "specular": "wrong"}}) == {"specular"}
    assert blamed_terms({**named, "terms": {"ambient": "ok", "diffuse": "ok", "specular": "ok"}}) == {"diffuse", "specular"}
    assert blamed_terms({**named, "terms": {"diffuse": "unknown", "specular": "wrong"}}) == {"diffuse", "specular"}
    assert blamed_terms(named) == {"diffuse", "specular"}
    # a mistake that spoils every term is charged to all of them, whatever the checks
    assert blamed_terms({"mistakes": [{"id": "no-lighting"}], "terms": {"ambient": "ok", "specular": "wrong"}}) is None


def test_a_sentence_of_the_shaders_is_headed_as_the_shaders_of_the_modes_that_say_it(tmp_path):
    """A teacher reviewer's flat.vert alone lacked the directional light; the summary was headed "The shaders never
    use light_dir" beside Phong and Gouraud shaders that passed every directional case."""
    said = "The shaders never use light_dir: the directional light is not implemented (toLight = -normalize(light_dir))."
    records = []
    for mode in ("phong", "gouraud", "flat"):
        for light in ("point", "directional"):
            r = _record(f"{mode}-{light}", "passed", [light, mode])
            if mode == "flat" and light == "directional":
                r = _record(f"{mode}-{light}", "failed", [light, mode], mistakes=[])
                r["diagnosis"]["sentence"] = said
            records.append({**r, "shading": mode})
    row = _graded_row(tmp_path, "flat-point-light-only", records)
    assert row["headline"] == said.replace("The shaders", "The flat shaders"), row["headline"]
    assert "The flat shaders never use light_dir" in rubric(records)["directional light"]["feedback"]
    # said by every mode's cases: the shaders
    for r in records:
        if "directional" in r["tags"]:
            r.update(status="failed", diagnosis={"mistakes": [], "terms": {}, "sentence": said})
    assert _graded_row(tmp_path, "no-directional-light", records)["headline"] == said
    from conformance.grading.grade import whose_said

    noted = "The specular term is wrong. The shaders never use the eye position eye_pos: the view vector is ..."
    gouraud = [r for r in records if r["shading"] == "gouraud"]
    assert whose_said(noted, gouraud[:1], records) == noted.replace(". The shaders", ". The Gouraud shaders")


def test_failures_of_the_textured_cases_of_one_mode_are_told_to_look_at_that_modes_texture():
    """A teacher reviewer's Phong shader textured the ambient light alone: the Phong item was told to compare the
    lighting formula with the Gouraud one, beside a headline that the lighting is right and the texture differs."""
    records = []
    for mode in ("phong", "gouraud"):
        for light in ("point", "directional"):
            for textured in (True, False):
                tags = [light, mode, "ambient", "diffuse", *(["texture"] if textured else [])]
                failed = mode == "phong" and textured
                r = _record(f"{mode}-{light}-{textured}", "failed" if failed else "passed", tags,
                            mistakes=[] if failed else None)  # fmt: skip
                records.append({**r, "shading": mode})
    feedback = rubric(records)["Phong"]["feedback"]
    assert "Only the textured Phong cases fail" in feedback and "look at how the Phong shaders apply the texture" in feedback
    assert "compare the two" not in feedback, feedback


def test_a_terms_contribution_under_a_huge_highlight_is_judged_to_the_renders_own_rounding():
    """A teacher reviewer's exp(s x) instead of pow lit highlights of 8 000: the float32 step there, 5e-4, made the
    ambient and diffuse contributions (the render less one with Ka or Kd zeroed) look wrong, and charged both items
    for a slip in the highlight. Beside ordinary colours the allowance is nothing."""
    from types import SimpleNamespace

    import numpy as np

    from conformance.grading.diagnosis import RENDER_ROUNDING, _term_status

    reference = np.full((20, 20, 3), 0.06)
    expected = SimpleNamespace(mask=np.zeros((20, 20), np.uint8), tolerance=np.full((20, 20, 3), 1e-6))
    rendered = np.full((20, 20, 3), 0.5)
    rendered[5:15, 5:15] = 8103.08  # exp(9)
    step = np.float32(8103.08) - np.nextafter(np.float32(8103.08), np.float32(0))  # its float32 step, 4.9e-4
    contribution = reference + np.where(rendered > 1, float(step), 0.0)
    assert _term_status(contribution, reference, expected) == "wrong"
    assert _term_status(contribution, reference, expected, RENDER_ROUNDING * rendered) == "ok"
    assert RENDER_ROUNDING * 1.0 < 1e-6  # below 1 the 1e-5 of every bound is far larger
    assert _term_status(reference + 3e-5, reference, expected, RENDER_ROUNDING * np.full_like(rendered, 0.5)) == "wrong"


def test_shaders_that_take_no_derivatives_get_no_advice_about_them():
    """Teacher reviewers' reversed light vectors (normalize(position - light_pos), -normalize(light_pos) in flat.vert)
    were named normal-inward, whose fix spoke of a face normal from dFdx and dFdy the shaders never took."""
    from conformance.cases import load_case
    from conformance.grading.grade import _what_the_shaders_use
    from conformance.grading.profiles import load_profile
    from conformance.grading.variants import MISTAKES

    case, elte = load_case(ROOT / "cases" / "07_sphere_flat.toml"), load_profile("elte")
    inward = next(m for m in MISTAKES if m.id == "normal-inward")
    named = {"mistakes": [{"id": inward.id, "description": inward.description, "fix": inward.fix}], "terms": {},
             "sentence": "old"}  # fmt: skip
    with_them = _what_the_shaders_use(case, named, {"warnings": []}, elte, derivatives=True)
    assert "dFdx" in with_them["mistakes"][0]["fix"]
    without = _what_the_shaders_use(case, named, {"warnings": []}, elte, derivatives=False)
    assert "dFdx" not in without["mistakes"][0]["fix"] and "dFdx" not in without["sentence"]
    assert "check that the light vector points from the surface to the light" in without["sentence"]


def test_a_light_multiplied_in_as_well_is_told_so():
    """A teacher reviewer's Ld * Ls * Ks was asked whether Ld stood for Ls, which its cases where Ld = Ls rule out:
    a factor that is another light's colour is asked about as multiplied in as well, grey or coloured."""
    from types import SimpleNamespace

    import numpy as np

    from conformance.grading.diagnosis import _factor_said, _other_light_said, extra_lights, fit_written

    grey = SimpleNamespace(La=np.full(3, 0.5), Ld=np.full(3, 0.9), Ls=np.full(3, 0.9))
    said = _factor_said("specular", 0.9, 25.0, grey)
    assert "which is Ld: is it written with Ld multiplied in as well (Ld * Ls * Ks)?" in said, said
    rng = np.random.default_rng(4)
    ref = rng.uniform(0.05, 0.5, (2000, 3))
    judged = np.ones(2000, bool)
    coloured = SimpleNamespace(La=np.full(3, 0.3), Ld=np.array([1.0, 0.85, 0.7]), Ls=np.array([0.7, 0.85, 1.0]))
    sub = ref * coloured.Ld
    assert fit_written(sub, ref, sub, judged, extra_lights(coloured, "specular")) == ["Ld * Ls * Ks"]
    assert fit_written(ref * 0.5, ref, ref * 0.5, judged, extra_lights(coloured, "specular")) == []
    assert _other_light_said("specular", ["Ld * Ls * Ks"]) == "The specular light is Ld * Ls * Ks: it is Ls * Ks."
