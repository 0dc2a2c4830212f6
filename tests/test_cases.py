"""Case files (conformance.cases): every shipped case loads, and bad files are rejected with the file,
the field and the fix."""

import re
import shutil
from pathlib import Path

import pytest

from conformance.cases import TAGS, CaseError, load_case, load_cases

CASES_DIR = Path(__file__).resolve().parents[1] / "cases"

GOOD = """\
description = "A test sphere: catches nothing, it only has to load."
tags = ["sphere", "ambient", "diffuse", "specular", "point", "phong"]
shading = "phong"

[camera]
eye = [0.0, 0.5, 3.0]
target = [0.0, 0.0, 0.0]
fov_y = 45.0
width = 32
height = 32

[object]
kind = "sphere"
radius = 1.0
slices = 16
stacks = 8

[material]
Ka = [0.1, 0.1, 0.1]
Kd = [0.6, 0.5, 0.4]
Ks = [0.5, 0.5, 0.5]
specular_power = 21.0

[light]
kind = "point"
position = [2.0, 2.0, 3.0]
La = [0.5, 0.5, 0.5]
Ld = [0.8, 0.8, 0.8]
Ls = [0.9, 0.9, 0.9]
"""


def write(tmp_path, text, name="case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def edited(old: str, new: str) -> str:
    assert old in GOOD
    return GOOD.replace(old, new)


def test_the_good_file_loads(tmp_path):
    case = load_case(write(tmp_path, GOOD))
    assert case.name == "case" and case.scene.surface.kind == "sphere" and case.scene.light.kind == "point"
    assert list(case.scene.background) == [0, 0, 0]
    coloured = load_case(write(tmp_path, edited('shading = "phong"', 'shading = "phong"\nbackground = [0.2, 0.3, 0.4]')))
    assert list(coloured.scene.background) == [0.2, 0.3, 0.4]


@pytest.mark.parametrize("text, where, problem", [
    (edited("specular_power", "specular_pow"), r"\[material\] specular_pow", r"unknown field.*did you mean 'specular_power'\?"),
    # another course's word for the field (a docs reviewer's)
    (edited("specular_power", "shininess"), r"\[material\] shininess", r"unknown field.*did you mean 'specular_power'\?"),
    (edited("fov_y", "fov"), r"\[camera\] fov", r"unknown field.*did you mean 'fov_y'\?"),
    (edited("Kd = [0.6, 0.5, 0.4]\n", ""), r"\[material\] Kd", r"missing.*Fix: add Kd = "),
    (edited("width = 32", 'width = "32"'), r"\[camera\] width", r"must be a whole number.*Fix: write width = 32$"),  # unquoted
    (edited("fov_y = 45.0", "fov_y = [45.0]"), r"\[camera\] fov_y", "must be a finite number"),
    (edited('"phong"]', '"phong", "cube"]'), "tags", r"unknown tag 'cube'.*Fix: remove 'cube'; tags are from: plane"),
    (edited('"specular", "point"', '"speculr", "point", "textur"'), "tags",
     (r"unknown tag 'speculr'; unknown tag 'textur'; missing specular .*"
      r"Fix: write 'specular' for 'speculr'; remove 'textur'; tags are from: ")),  # texture does not apply here
    (edited('"phong"]', '"phong", "sphere"]'), "tags", r"'sphere' listed more than once.*Fix: list 'sphere' once"),
    (edited('"specular", ', ""), "tags", r"missing specular \(they follow from the parameters\).*Fix: add 'specular'"),
    (edited('"point", ', '"point", "texture", '), "tags", r"texture do not apply.*Fix: remove 'texture'"),
    (edited("position = [2.0, 2.0, 3.0]", "position = [2.0, 2.0, 3.0]\ndirection = [0.0, -1.0, 0.0]"),
     r"\[light\] direction", r"a point light has no direction.*Fix: remove it and give position"),
    (GOOD + "\n[tolerance]\nextra_abs = 0.01\n", r"\[tolerance\] reason", r"an override needs a written reason"),
    (edited("eye = [0.0, 0.5, 3.0]", "eye = [0.0, 0.2, 0.5]"), r"\[camera\] eye", r"is inside the sphere.*Fix: move the camera"),
    (edited("[camera]", "[camera"), "TOML", r"Fix: fix the TOML syntax"),
    (edited('kind = "sphere"', 'kind = "mesh"\nfile = "meshes/nothing.obj"').replace("radius = 1.0\nslices = 16\nstacks = 8\n", "")
     .replace('"sphere"', '"mesh"'), r"\[object\] file", r"'meshes/nothing.obj' does not exist"),
    (edited('kind = "sphere"', 'kind = "mesh"\nfile = "."').replace("radius = 1.0\nslices = 16\nstacks = 8\n", "")
     .replace('"sphere"', '"mesh"'), r"\[object\] file", r"'\.' is a folder.*Fix: give an OBJ file's path"),
    (edited("fov_y = 45.0\n", ""), r"\[camera\] fov_y", r"missing.*Fix: add fov_y = 45.0"),
    (edited("fov_y = 45.0", "fov_y = 1e-30"), r"\[camera\] fov_y", r"must be at least 0.01 and below 180 degrees"),
    (edited("fov_y = 45.0", "fov_y = 45.0\nup = [0.0, 0.0, 0.0]"), r"\[camera\] up", r"is the zero vector"),
    (edited('shading = "phong"', 'shading = "phong"\nbackground = [0.0, -1.0, 0.0]'), "background", "colours must be >= 0"),
    (edited("Kd = [0.6, 0.5, 0.4]", "Kd = [-0.6, 0.5, 0.4]"), r"\[material\] Kd", r"got \[-0.6, 0.5, 0.4\]\. Fix"),
    (GOOD[: GOOD.index("[light]")], r"\[light\]", r"missing.*Fix: add a \[light\] section with kind, La, Ld, Ls"),
    (GOOD + '\n[texture]\nkind = "image"\n', r"\[texture\] file", r"an image texture needs a file"),
    (edited('kind = "point"', 'kind = "spot"'), r"\[light\] kind", r"'spot' is not one of point, directional"),
    (edited('description = "A test sphere: catches nothing, it only has to load."', 'description = "  "'),
     "description", "is empty"),
    (edited("[light]", "[lights]"), r"\[lights\]", r"unknown section.*did you mean \[light\]\?"),
    (edited("radius = 1.0", "radius = 1.0\nsize = [9.0, 9.0]"), r"\[object\] size",
     r"does not apply to kind = 'sphere'.*Fix: remove it, or set kind = 'plane'"),
    (GOOD + '\n[texture]\nkind = "checker"\nfile = "wood.png"\n', r"\[texture\] file",
     r"does not apply to kind = 'checker'.*Fix: remove it, or set kind = 'image'"),
    (GOOD + '\n[texture]\nkind = "image"\nfile = "."\n', r"\[texture\] file", r"'\.' is a folder"),
    (edited("specular_power = 21.0", "specular_power = 1e40"), r"\[material\] specular_power",
     r"1e\+40 is beyond float32 \(3\.4e38\): a GPU gets infinity"),
    # a port reviewer's: Mitsuba's NaN showed as black at 1e-40, and the reference's own float32 failed at 1e-46
    (edited("specular_power = 21.0", "specular_power = 1e-40"), r"\[material\] specular_power",
     r"1e-40 is below float32's smallest normal number \(1\.2e-38\).*Fix: give an exponent of 1e-6 or more"),
    (edited("radius = 1.0", "radius = 1e-30"), r"\[object\] radius",
     r"makes the object 2e-30 across, below 1e-09.*Fix: scale the whole scene up"),
    (edited("stacks = 8", "stacks = 8\nscale = [1e-12, 1e-12, 1e-12]"), r"\[object\] scale", r"below 1e-09"),
    (edited("Ld = [0.8, 0.8, 0.8]", "Ld = [1e39, 0.0, 0.0]"), r"\[light\] Ld",
     r"beyond what float32 holds once lit.*Fix: give light colours of at most 1e\+37"),
    # a reviewer's: float32 cannot square these, and every backend failed them, the reference's float32 too
    (edited("position = [2.0, 2.0, 3.0]", "position = [1e20, 1e20, 1e20]"), r"\[light\] position",
     r"has length 1.73e\+20, beyond what float32 can square.*Fix: scale the scene down"),
    (edited('kind = "point"\nposition = [2.0, 2.0, 3.0]', 'kind = "directional"\ndirection = [0.0, -1e-22, -1e-22]')
     .replace('"point"]', '"directional"]'), r"\[light\] direction", r"too short for float32 to normalise"),
    (edited("Kd = [0.6, 0.5, 0.4]", "Kd = [178, 89, 64]"), r"\[material\] Kd",
     r"reflects over 10 times.*Fix: write linear RGB in \[0, 1\]: divide 0-255 values by 255"),
    ("\ufeff" + GOOD, "file", r"starts with a byte order mark.*Fix: save the file as UTF-8 without BOM"),
    # a reviewer's: these had NumPy allocate 74 GiB and end the whole run with a traceback
    (edited("slices = 16\nstacks = 8", "slices = 100000\nstacks = 1000"), r"\[object\] slices/stacks",
     r"makes 199800000 triangles, more than the 1048576 a case may have"),
    (GOOD + '\n[texture]\nkind = "checker"\ncells = [1000, 1]\ntexels_per_cell = 20\n', r"\[texture\] cells/texels_per_cell",
     r"make 20000 x 20 texels, more than 16384 on a side"),
    # a case reviewer's: near = 1e-30 ended the whole run (a singular projection), Mitsuba drew nothing at far = 1e40
    (edited("height = 32", "height = 32\nnear = 1e-30"), r"\[camera\] near",
     r"far / near is 1e\+32, beyond 1e\+12.*Fix: raise near to at least 1e-10, or lower far"),
    (edited("height = 32", "height = 32\nfar = 1e40"), r"\[camera\] far", r"1e\+40 is beyond float32 \(3\.4e38\)"),
    # the Fix keeps what the author meant: not the first option, not the example's values
    (edited('shading = "phong"', 'shading = "Gouraud"'), "shading", r"'Gouraud' is not one of.*Fix: write shading = \"gouraud\""),
    ('fov_y = 45.0\n' + GOOD, r"fov_y", r"unknown field\. Fix: did you mean \[camera\] fov_y\? Move it"),  # a port reviewer's
    (GOOD.replace("[camera]\n", "[camera]\nwidth = 64\n", 1), r"TOML", r"a key is given twice .*Fix: keep one of the two"),
    (GOOD + '\n[texture]\nkind = "checker"\ncolors = [[2.0, 2.0, 2.0], [0.25, 0.25, 0.25]]\n', r"\[texture\] colors",
     r"must be two RGB triples in \[0, 1\] \(texels\).*raise Kd"),  # a port reviewer's: passed gl's float texture only
    (GOOD + '\n[texture]\nkind = "checker"\nwrap = "clamp_to_edge"\n', r"\[texture\] wrap", r"Fix: write wrap = \"clamp\""),
    (edited("Ld = [0.8, 0.8, 0.8]", "Ld = 0.9"), r"\[light\] Ld", r"Fix: write Ld = \[0\.9, 0\.9, 0\.9\]"),
    # a case reviewer's: a plane scaled by 1e-20 failed on every backend (worldIT makes its normal 1e20 long), a
    # rotation axis of 1e-200 made the world matrix NaN (its length had squared to 0), and NaN factors were told to
    # write a zero scale
    (edited("stacks = 8", "stacks = 8\nscale = [1.0, 1e-20, 1.0]").replace('"phong"]', '"phong", "nonuniform-scale"]'),
     r"\[object\] scale", r"has a factor of 1e-20.*Fix: use factors within 1e-18 to 1e18"),
    (edited("stacks = 8", "stacks = 8\nrotate_axis = [1e-200, 0.0, 0.0]\nrotate_deg = 30.0"), r"\[object\] rotate_axis",
     r"has length 1e-200, too short for float32 to normalise"),
    (edited("stacks = 8", "stacks = 8\nscale = [nan, 1.0, 1.0]"), r"\[object\] scale",
     r"Fix: write scale = \[1\.0, 1\.0, 1\.0\]"),
    (edited('shading = "phong"', 'shading = "phong"\nbackground = [0.5, 0.5, 0.5, 1.0]'), "background",
     r"Fix: write background = \[0\.5, 0\.5, 0\.5\]"),
    (GOOD + '\n[tolerance]\nmasked_share_cap = 1.5\nreason = "r"\n', r"\[tolerance\] masked_share_cap", r"got 1\.5"),
])  # fmt: skip
def test_bad_files_name_the_file_the_field_and_the_fix(tmp_path, text, where, problem):
    path = write(tmp_path, text)
    with pytest.raises(CaseError, match=re.escape(str(path)) + ": " + where + ": .*" + problem):
        load_case(path)


def test_a_mesh_file_that_cannot_be_read_is_named(tmp_path):
    (tmp_path / "broken.obj").write_text("v 0 0 0\nf 1/2 1 1\n")
    text = edited('kind = "sphere"\nradius = 1.0\nslices = 16\nstacks = 8', 'kind = "mesh"\nfile = "broken.obj"')
    text = text.replace('"sphere"', '"mesh"')
    path = write(tmp_path, text)
    with pytest.raises(CaseError, match=r"\[object\] file: .*broken.obj:2: .*vt index 2 refers to no vt record"):
        load_case(path)


def test_a_mesh_without_texture_coordinates_takes_no_texture(tmp_path):
    (tmp_path / "bare.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    text = edited('kind = "sphere"\nradius = 1.0\nslices = 16\nstacks = 8', 'kind = "mesh"\nfile = "bare.obj"')
    assert load_case(write(tmp_path, text.replace('"sphere"', '"mesh"'))).scene.surface.kind == "mesh"
    textured = text.replace('"sphere"', '"mesh"').replace('tags = ["mesh"', 'tags = ["texture", "mesh"') + \
        '\n[texture]\nkind = "checker"\n'
    with pytest.raises(CaseError, match=r"\[texture\]: not every face corner of the mesh bare.obj has texture coordinates"):
        load_case(write(tmp_path, textured, "textured.toml"))


def test_an_obj_comment_in_another_encoding_does_not_matter(tmp_path):
    """A Latin-1 comment (a reviewer's exporter) is no reason to refuse a mesh; the records decide."""
    from reference_impl.geometry import load_obj

    records = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\n"
    (tmp_path / "plain.obj").write_bytes(records)
    (tmp_path / "latin1.obj").write_bytes(b"# r\xe9sum\xe9 of the caf\xe9 mesh\n" + records)
    plain, latin1 = load_obj(tmp_path / "plain.obj"), load_obj(tmp_path / "latin1.obj")
    assert latin1.triangles.tolist() == plain.triangles.tolist() == [[0, 1, 2]]


def test_a_mesh_of_zero_area_triangles_is_refused(tmp_path):
    """A case reviewer's mesh whose triangles all had collinear corners was judged "out of view"."""
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    text = edited('kind = "sphere"\nradius = 1.0\nslices = 16\nstacks = 8', 'kind = "mesh"\nfile = "flat.obj"')
    text = text.replace('tags = ["sphere"', 'tags = ["mesh"')
    with pytest.raises(CaseError, match=r"\[object\] file: every triangle of flat\.obj has zero area"):
        load_case(write(tmp_path, text))


def _image_case(tmp_path, save) -> Path:
    save(tmp_path / "tex.img")
    return write(tmp_path, edited('tags = ["sphere"', 'tags = ["texture", "sphere"') +
                 '\n[texture]\nkind = "image"\nfile = "tex.img"\n')  # fmt: skip


def test_a_16_bit_grey_png_texture_is_read_to_its_full_range(tmp_path):
    """Pillow's convert("RGB") would clip 16-bit values to 255 (a stress by a reviewer: a plane lit uniformly white)."""
    import numpy as np
    from PIL import Image

    ramp = np.arange(8 * 16, dtype=np.uint16).reshape(8, 16) * 480
    case = load_case(_image_case(tmp_path, lambda p: Image.fromarray(ramp).save(p, format="PNG")))
    np.testing.assert_array_equal(case.scene.texture.texels, np.repeat(ramp[..., None] / 65535.0, 3, axis=-1))


def _save_16_bit_rgb_png(path):
    """A 1 x 2 PNG of 16 bits per channel in RGB, written by hand: Pillow writes none."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    row = b"\x00" + struct.pack(">6H", 65535, 971, 1000, 0, 32768, 257)  # filter 0, two texels
    header = struct.pack(">IIBBBBB", 2, 1, 16, 2, 0, 0, 0)  # 2 x 1, bit depth 16, colour type 2 (RGB)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(row))
                     + chunk(b"IEND", b""))  # fmt: skip


@pytest.mark.parametrize("save, problem", [
    (lambda p: p.write_text("hello"), r"tex.img is not an image that can be read .*Fix: give a PNG or JPEG file"),
    (lambda p: __import__("PIL.Image").Image.fromarray(__import__("numpy").ones((4, 4), "f4")).save(p, format="TIFF"),
     r"tex.img has 32-bit float pixels, whose range is not defined.*Fix: save it as an 8-bit or 16-bit PNG"),
    # wider than a GL driver need take: it rendered black on llvmpipe and was diagnosed as a shader's mistake
    (lambda p: __import__("PIL.Image").Image.new("1", (17000, 1)).save(p, format="PNG"),
     r"tex.img is 17000 x 1 texels, more than 16384 on a side.*Fix: scale the image down"),
    # Pillow reads it as 8-bit RGB without a word: 971 and 1000 both became 3
    (_save_16_bit_rgb_png, r"tex.img is a 16-bit colour PNG, .*cut to 8 bits per channel.*Fix: save it as an 8-bit PNG"),
])  # fmt: skip
def test_a_texture_file_that_is_no_usable_image_is_a_case_error(tmp_path, save, problem):
    with pytest.raises(CaseError, match=r"\[texture\] file: " + problem):
        load_case(_image_case(tmp_path, save))


SHIPPED = load_cases(CASES_DIR)


def test_every_shipped_case_loads_and_they_cover_the_vocabulary():
    assert len(SHIPPED) >= 14
    assert set().union(*(c.tags for c in SHIPPED)) == set(TAGS)
    for case in SHIPPED:
        assert case.description.strip(), case.name
        assert len(case.hash) == 16
    assert len({c.hash for c in SHIPPED}) == len(SHIPPED)


def test_the_hash_changes_with_the_file_and_with_the_mesh_it_refers_to(tmp_path):
    mesh_case = next(c for c in SHIPPED if c.scene.surface.kind == "mesh")
    (tmp_path / "meshes").mkdir()
    shutil.copy(mesh_case.scene.surface.mesh_path, tmp_path / "meshes" / "torus.obj")
    path = tmp_path / "mesh_case.toml"
    shutil.copy(mesh_case.path, path)
    first = load_case(path).hash
    assert load_case(path).hash == first  # stable
    path.write_text(path.read_text() + "\n# a comment\n")
    second = load_case(path).hash
    assert second != first
    with open(tmp_path / "meshes" / "torus.obj", "a") as obj:
        obj.write("# edited\n")
    assert load_case(path).hash != second


def test_every_bad_file_in_a_folder_is_named_at_once(tmp_path):
    write(tmp_path, GOOD, "a_good.toml")
    write(tmp_path, edited("width = 32", "width = 0"), "b_bad.toml")
    write(tmp_path, edited("[light]", "[lights]"), "c_bad.toml")
    with pytest.raises(CaseError) as info:
        load_cases(tmp_path)
    message = str(info.value)
    assert message.startswith("2 case files cannot be used:\n")
    assert "b_bad.toml: [camera] width" in message and "c_bad.toml: [lights]: unknown section" in message


def test_a_case_file_that_is_no_utf8_text_or_a_folder_is_a_case_error(tmp_path):
    """A reviewer's byte 0xff and a folder named x.toml gave tracebacks, and lost the whole run."""
    path = tmp_path / "latin1.toml"
    path.write_bytes(GOOD.replace("A test sphere", "A t\xe9st sphere").encode("latin-1"))
    with pytest.raises(CaseError, match=r"latin1.toml: file: is not UTF-8 text \(byte 0xe9 at offset \d+\)"):
        load_case(path)
    (tmp_path / "folder.toml").mkdir()
    with pytest.raises(CaseError, match=r"folder.toml: file: is a folder"):
        load_case(tmp_path / "folder.toml")


def test_a_tolerance_override_and_its_reason_reach_every_record(tmp_path):
    from conformance.backends.reference import ReferenceBackend
    from conformance.harness import Run

    plain = load_case(write(tmp_path, GOOD))
    text = GOOD + '\n[tolerance]\nextra_abs = 0.01\nreason = "a driver rounds its texture weights to 6 bits"\n'
    widened = load_case(write(tmp_path, text, "widened.toml"))
    assert plain.tolerance_override() is None
    expected = {"masked_share_cap": 0.10, "extra_abs": 0.01, "reason": "a driver rounds its texture weights to 6 bits"}
    assert widened.tolerance_override() == expected
    run = Run([ReferenceBackend()], tmp_path / "out")
    assert {r["tolerance_override"] == expected for r in run.case(widened)} == {True}
    assert {r["tolerance_override"] for r in run.case(plain)} == {None}
    from conformance.report import write_reports

    html, _ = write_reports(run.close(), tmp_path / "out")
    page = html.read_text()
    assert page.count("Tolerance overridden by the case.") == 1
    assert "masked share cap 0.1, extra 0.01: a driver rounds its texture weights to 6 bits" in page
