"""The `gl` backend against the reference: real GLSL on a headless EGL context.

Paired in moderngl's spirit: the reference's emulation (``reference_impl``) and the
driver (``moderngl``) must agree on every case, and every known mistake must not.
Everything here skips, with the reason, where no EGL context can be created.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conformance.backends.base import BackendError
from conformance.backends.gl import GLBackend
from conformance.cases import load_case, load_cases
from conformance.harness import run_cases
from conformance.judge import judge
from conformance.results import reason_headline
from reference_impl import expectation as expectation_module
from reference_impl.expectation import mesh_expectation, mesh_raster, mvp_matrix

ROOT = Path(__file__).resolve().parents[2]
CASES = load_cases(ROOT / "cases")
MISTAKES = sorted(p for p in (ROOT / "shaders" / "mistakes").iterdir() if p.is_dir())


@pytest.fixture(scope="module")
def expectations():
    return {c.name: mesh_expectation(c.scene) for c in CASES}


def _backend(shaders, **kw) -> GLBackend:
    backend = GLBackend(shaders=shaders, **kw)
    availability = backend.availability()
    if not availability.ok:
        backend.close()
        pytest.skip(f"gl backend unavailable: {availability.reason}")
    return backend


@pytest.fixture(scope="module")
def reference_gl():
    backend = _backend(ROOT / "shaders" / "reference")
    yield backend
    backend.close()


def _verdicts(backend, expectations, cases=CASES):
    out = {}
    for case in cases:
        if backend.supports(case, "mesh"):
            continue
        try:
            out[case.name] = judge(backend.render(case, "mesh").image, expectations[case.name])
        except BackendError as exc:
            out[case.name] = exc
    return out


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_reference_shaders_conform(reference_gl, expectations, case):
    render = reference_gl.render(case, "mesh")
    verdict = judge(render.image, expectations[case.name], case.masked_share_cap)
    assert verdict.status == "passed", verdict.summary()
    assert set(render.seconds) == {"context", "compile", "render", "readback"}


def _smaller_slope(monkeypatch):
    """The sample-position term as it was before it took each pixel's own triangle: the smaller difference (and
    no slope of a lone pixel's triangle evaluated on it)."""
    with_sample_position = expectation_module._with_sample_position
    monkeypatch.setattr(expectation_module, "_with_sample_position",
                        lambda tolerance, image, coverage, owner=None: with_sample_position(tolerance, image, coverage))
    monkeypatch.setattr(expectation_module, "_own_slope_where_alone", lambda *args: None)


def test_gouraud_on_triangles_seen_edge_on_conforms(reference_gl, monkeypatch):
    """A case from a stress run that failed before error model item 7c (interpolation on edge-on triangles). Since
    item 7e counts the window positions' rounding over a triangle's height, which is small edge-on, it covers this
    case too: without both it fails. So does the sample-position term's slope of a pixel alone in its triangle (the
    larger difference), which is every pixel of a triangle seen edge-on: without it too (:func:`_smaller_slope`)."""
    case = load_case(Path(__file__).parent / "data" / "gouraud_edge_on.toml")
    image = reference_gl.render(case, "mesh").image
    verdict = judge(image, mesh_expectation(case.scene), case.masked_share_cap)
    assert verdict.status == "passed", verdict.summary()
    if "llvmpipe" in reference_gl.environment()["GL_RENDERER"]:  # measured there; a GPU may interpolate better
        _smaller_slope(monkeypatch)
        monkeypatch.setattr(expectation_module, "interpolation_error", lambda slope, width, height: np.zeros(len(slope)))
        monkeypatch.setattr(expectation_module, "setup_error", lambda aspect: np.zeros(len(aspect)))
        assert judge(image, mesh_expectation(case.scene), case.masked_share_cap).status == "failed"


@pytest.mark.parametrize("name", ["phong_tilted_normals", "gouraud_flattened_sphere_slivers"])
def test_thin_and_divergent_triangles_need_item_7e(reference_gl, monkeypatch, name):
    """A case reviewer's cases: they conform, and without item 7e (a thin triangle's plane set-up, the window
    positions' rounding included; for Phong, on the normal) the lab's shaders fail them on llvmpipe, where the
    sample-position term takes the smaller difference (the larger one, of a pixel alone in its thin triangle, covers
    them too)."""
    case = load_case(Path(__file__).parent / "data" / f"{name}.toml")
    image = reference_gl.render(case, "mesh").image
    assert judge(image, mesh_expectation(case.scene), case.masked_share_cap).status == "passed"
    if "llvmpipe" in reference_gl.environment()["GL_RENDERER"]:  # measured there; a GPU may interpolate better
        _smaller_slope(monkeypatch)
        monkeypatch.setattr(expectation_module, "setup_error", lambda aspect: np.zeros(len(aspect)))
        assert judge(image, mesh_expectation(case.scene), case.masked_share_cap).status == "failed"


def test_a_plane_whose_diagonal_passes_the_viewport_corners_conforms(reference_gl, monkeypatch):
    """A case reviewer's plane seen from above failed the lab's shaders on its diagonal: llvmpipe's clipper drew a
    sliver there (error model item 7f)."""
    case = load_case(Path(__file__).parent / "data" / "plane_diagonal_through_corners.toml")
    image = reference_gl.render(case, "mesh").image
    assert judge(image, mesh_expectation(case.scene), case.masked_share_cap).status == "passed"
    if "llvmpipe" in reference_gl.environment()["GL_RENDERER"]:  # measured there; a GPU's clipper may differ
        monkeypatch.setattr(expectation_module, "clip_slivers", lambda *args: [])
        exp = mesh_expectation(case.scene)
        verdict = judge(image, exp, case.masked_share_cap)
        assert verdict.status == "failed"
        # the report's diagnosis: pixels on an edge, which the driver, being OpenGL, is not told to rasterise as
        from conformance.cli import _likely_mistake

        render = reference_gl.render(case, "mesh")
        (mistake,) = _likely_mistake(case, reference_gl, render, exp, verdict)["diagnosis"]["mistakes"]
        assert mistake["id"] == "coverage" and "a gap in the error model" in mistake["fix"]


STRESS_CASES = sorted((Path(__file__).parent / "data").glob("*.toml"))


@pytest.mark.parametrize("path", STRESS_CASES, ids=[p.stem for p in STRESS_CASES])
def test_cases_found_by_stress_runs_conform(reference_gl, path):
    """tests/backends/data: cases from stress runs that once failed somewhere (each description says why)."""
    case = load_case(path)
    verdict = judge(reference_gl.render(case, "mesh").image, mesh_expectation(case.scene), case.masked_share_cap)
    assert verdict.status == "passed", verdict.summary()


def test_reference_shaders_conform_on_random_cases(reference_gl, tmp_path):
    """A small stress run (conformance random-cases); seed 9 held, when written, a case (r9_004) that needed item 7c."""
    from conformance.random_cases import write_random_cases

    write_random_cases(tmp_path, 24, seed=9)
    cases = load_cases(tmp_path)
    failed = []
    for case in cases:
        verdict = judge(reference_gl.render(case, "mesh").image, mesh_expectation(case.scene), case.masked_share_cap)
        if verdict.status != "passed":
            failed.append(f"{case.name}: {verdict.summary()}")
    assert not failed, "\n".join(failed)


def test_renderer_is_recorded(reference_gl):
    env = reference_gl.environment()
    assert env["GL_RENDERER"] and env["GL_VERSION"]


def test_coverage_and_triangle_ownership_match_the_driver(reference_gl):
    """The NumPy rasteriser picks the same triangle as the driver wherever it is not ambiguous."""
    from conformance.backends.gl_worker import create_context

    ctx = create_context()
    case = next(c for c in CASES if c.name == "05_sphere_phong")
    scene = case.scene
    from reference_impl.expectation import drawn_mesh

    mesh = drawn_mesh(scene)
    W, H = scene.camera.width, scene.camera.height
    prog = ctx.program(
        vertex_shader="#version 330 core\nin vec3 p; uniform mat4 MVP; void main(){ gl_Position = MVP * vec4(p, 1); }",
        fragment_shader="#version 330 core\nout vec4 c; void main(){ c = vec4(float(gl_PrimitiveID), 1, 0, 1); }",
    )
    prog["MVP"].write(mvp_matrix(scene).T.astype("f4").tobytes())
    vao = ctx.vertex_array(prog, [(ctx.buffer(mesh.positions.astype("f4").tobytes()), "3f", "p")],
                           ctx.buffer(mesh.triangles.astype("i4").tobytes()))  # fmt: skip
    fbo = ctx.framebuffer([ctx.texture((W, H), 4, dtype="f4")], ctx.depth_renderbuffer((W, H)))
    fbo.use()
    ctx.enable(ctx.DEPTH_TEST)
    fbo.clear(0, 0, 0, 0, depth=1.0)
    vao.render()
    img = np.frombuffer(fbo.read(components=4, dtype="f4"), "f4").reshape(H, W, 4)[::-1]
    gl_owner = np.where(img[..., 1] > 0, img[..., 0].round().astype(int), -1).ravel()
    raster = mesh_raster(scene)
    ambiguous = np.zeros(W * H, bool)
    ambiguous[raster.alt_pix] = True
    ambiguous[raster.bg_alt_pix] = True
    assert np.array_equal(gl_owner >= 0, raster.owner >= 0), "coverage differs from the driver"
    differ = np.flatnonzero(gl_owner != raster.owner)
    assert ambiguous[differ].all(), f"unambiguous pixels owned by another triangle: {differ[~ambiguous[differ]][:5]}"
    ctx.release()


def test_every_known_mistake_fails_a_case(expectations, capsys):
    caught = {}
    for folder in MISTAKES:
        backend = _backend(folder)
        verdicts = _verdicts(backend, expectations)
        backend.close()
        caught[folder.name] = sorted(
            name for name, v in verdicts.items() if isinstance(v, BackendError) or v.status != "passed"
        )
    with capsys.disabled():
        print("\nknown mistakes and the cases that catch them:")
        for name, cases in caught.items():
            print(f"  {name:24s} {', '.join(c[:2] for c in cases)}")
    assert all(caught.values()), f"slipped through every case: {[n for n, c in caught.items() if not c]}"
    # The cases that exist to catch one mistake do catch it (SPEC §4).
    assert {"09_light_behind_grazing_even", "21_gouraud_light_behind", "24_flat_light_behind"} <= set(caught["no-ndl-guard"])
    assert "12_nonuniform_scale" in caught["normal-world-matrix"]
    assert "11_high_exponent_sphere" in caught["blinn-phong"]


def test_template_fails_every_lit_case(expectations):
    backend = _backend(ROOT / "shaders" / "template")
    verdicts = _verdicts(backend, expectations)
    backend.close()
    lit = [c for c in CASES if {"diffuse", "specular"} & set(c.tags)]
    assert len(verdicts) == len(CASES)
    for case in lit:
        assert verdicts[case.name].status == "failed", case.name


def _submission(tmp_path, frag=None, vert=None, name="sub") -> Path:
    folder = tmp_path / name
    folder.mkdir()
    ref = ROOT / "shaders" / "reference"
    (folder / "phong.vert").write_text(vert if vert is not None else (ref / "phong.vert").read_text())
    (folder / "phong.frag").write_text(frag if frag is not None else (ref / "phong.frag").read_text())
    return folder


REF_FRAG = (ROOT / "shaders" / "reference" / "phong.frag").read_text()
CASE = next(c for c in CASES if c.name == "05_sphere_phong")


def _render_error(folder) -> str:
    backend = _backend(folder)
    try:
        with pytest.raises(BackendError) as info:
            backend.render(CASE, "mesh")
    finally:
        backend.close()
    return str(info.value)


def test_compile_error_names_file_line_and_fix(tmp_path):
    frag = REF_FRAG.replace("vec3 ambient = La * Ka;", "vec3 ambient = La * Kx;")  # an undeclared name
    message = _render_error(_submission(tmp_path, frag=frag))
    line = next(i for i, text in enumerate(frag.splitlines(), 1) if "La * Kx" in text)
    assert message.startswith("compile error:") and "Fix: correct the GLSL at the line given" in message
    assert f"phong.frag:{line}:" in message and "Kx" in message


def test_recursion_is_placed_at_its_function(tmp_path):
    """Mesa reports static recursion at 0:0; a teacher's student could not tell where."""
    frag = REF_FRAG.replace("void main()", "float fact(float n) { return n <= 1.0 ? 1.0 : n * fact(n - 1.0); }\n\n"
                            "void main()")  # fmt: skip
    message = _render_error(_submission(tmp_path, frag=frag))
    line = next(i for i, text in enumerate(frag.splitlines(), 1) if text.startswith("float fact"))
    assert (f"phong.frag:{line}:1: error: function `float fact(float)' has static recursion: GLSL has no recursion; "
            "write it as a loop") in message  # fmt: skip


def _render_with_version(tmp_path, line: str):
    """The lab's Phong shaders with ``#version 330 core`` rewritten as ``line``: the render and its warnings."""
    vert = (ROOT / "shaders" / "reference" / "phong.vert").read_text().replace("#version 330 core", line)
    backend = _backend(_submission(tmp_path, frag=REF_FRAG.replace("#version 330 core", line), vert=vert))
    try:
        render = backend.render(CASE, "mesh")
    finally:
        backend.close()
    return render, render.info.get("warnings", [])


def test_a_version_newer_than_the_drivers_is_graded_as_its_newest(tmp_path):
    """A teacher's correct #version 460 core scored 0 %: Mesa llvmpipe compiles GLSL up to 4.50."""
    render, warnings = _render_with_version(tmp_path, "#version 460 core")
    if not any("#version 460 is newer than this grader's OpenGL supports" in w for w in warnings):
        pytest.skip("this driver compiles GLSL 4.60")  # a newer Mesa: nothing to lower
    assert any(w.startswith("phong.vert:1: #version 460") and "graded as #version 450" in w for w in warnings)
    assert judge(render.image, mesh_expectation(CASE.scene)).status == "passed"


@pytest.mark.parametrize("version", ["330", "460"])
def test_the_compatibility_profile_is_graded_as_core(tmp_path, version):
    """A teacher's correct #version 330 compatibility scored 0 %: Mesa's contexts are core only. 460 compatibility
    needs both rewrites, one after the other."""
    render, warnings = _render_with_version(tmp_path, f"#version {version} compatibility")
    if not any("has no compatibility profile" in w for w in warnings):
        pytest.skip("this driver has a compatibility profile")
    assert any(w.startswith(f"phong.frag:1: #version {version} compatibility") and "graded as" in w
               and "core" in w for w in warnings)  # fmt: skip
    assert judge(render.image, mesh_expectation(CASE.scene)).status == "passed"


def test_a_compatibility_shader_that_needs_the_profile_is_told_why(tmp_path):
    frag = REF_FRAG.replace("#version 330 core", "#version 330 compatibility").replace("fs_out_col =", "gl_FragColor =")
    frag = frag.replace("out vec4 fs_out_col;", "")
    message = _render_error(_submission(tmp_path, frag=frag))
    assert "gl_FragColor" in message, message

@pytest.mark.parametrize("frag, said", [
    # a teacher's renamed entry point had been headed "link error: Program"
    (REF_FRAG.replace("void main()", "void mainImage()"), "phong.frag: has no void main() (it defines mainImage(): "),
    ("#version 330 core\n// only a comment\n", "phong.frag: has no void main() (it holds only comments"),
    (REF_FRAG.replace("#version 330 core", "#version 3.30 core"), "phong.frag:1: #version takes 330, not 3.30"),
    (REF_FRAG.replace("#version 330 core", "#define LAB 8\n#version 330 core"), "#version must be the first line"),
    (REF_FRAG.replace("fs_out_col", "fragColor").replace("out vec4 fragColor;", "out vec4 fragColor;\nout vec4 bright;"),
     "phong.frag: declares no colour output fs_out_col; it declares 2 vec4 outputs (fragColor, bright)"),
])  # fmt: skip
def test_a_missing_main_a_misplaced_version_and_two_outputs_are_told_what_to_write(tmp_path, frag, said):
    message = _render_error(_submission(tmp_path, frag=frag))
    assert said in message, message


def test_an_include_is_told_not_raised(tmp_path):
    """A teacher's #include "common.glsl" ended every case in moderngl's KeyError and a traceback."""
    frag = REF_FRAG.replace("void main()", '#include "common.glsl"\nvoid main()')
    (folder := _submission(tmp_path, frag=frag)).joinpath("common.glsl").write_text("float unused;\n")
    line = next(i for i, text in enumerate(frag.splitlines(), 1) if text.startswith("#include"))
    message = _render_error(folder)
    assert message.startswith(f'phong.frag:{line}: #include "common.glsl": GLSL has no #include') and "Traceback" not in message


def test_a_shader_without_a_version_line_is_told_to_begin_with_one(tmp_path):
    frag = REF_FRAG.replace("#version 330 core\n", "")
    message = _render_error(_submission(tmp_path, frag=frag))
    assert "phong.frag: has no #version line, so it is read as GLSL 1.10" in message and "phong.vert: has" not in message


def test_link_error_is_an_error(tmp_path):
    vert = (ROOT / "shaders" / "reference" / "phong.vert").read_text().replace(
        "uniform mat4 world;", "uniform mat4 world;\nuniform vec3 La;\nout vec3 dummy;"
    ).replace("vs_out_tex0 = vs_in_tex0;", "vs_out_tex0 = vs_in_tex0; dummy = La;")
    frag = REF_FRAG.replace("uniform vec3 La;", "uniform vec4 La;").replace("La * Ka", "La.rgb * Ka")
    message = _render_error(_submission(tmp_path, frag=frag, vert=vert))
    assert "link error" in message
    # moderngl's "Program" title is no headline, and a link error has no line to correct (a teacher's)
    assert not re.search(r"(?m)^Program$", message) and "the linker checks the two shaders together" in message
    assert "at the line given" not in message


def test_an_interpolation_qualifier_on_one_side_is_told_as_the_declaration_to_write(tmp_path):
    """A teacher's student left flat off flat.frag's input: told only to correct what the linker names."""
    vert = (ROOT / "shaders" / "reference" / "phong.vert").read_text()
    assert "out vec2 vs_out_tex0;" in vert
    message = _render_error(_submission(tmp_path, vert=vert.replace("out vec2 vs_out_tex0;", "flat out vec2 vs_out_tex0;")))
    line = next(i for i, text in enumerate(REF_FRAG.splitlines(), 1) if text.startswith("in vec2 vs_out_tex0;"))
    assert message.startswith(f"link error:\nphong.frag:{line}: declare the input as the vertex shader declares its "
                              "output, flat in vec2 vs_out_tex0; (the two must agree on flat interpolation)"), message


def test_input_never_written_by_the_vertex_shader(tmp_path):
    frag = REF_FRAG.replace("in vec2 vs_out_tex0;", "in vec2 vs_out_tex0;\nin vec3 vs_out_colour;").replace(
        "fs_out_col = vec4(", "fs_out_col = vec4(vs_out_colour + "
    )
    message = _render_error(_submission(tmp_path, frag=frag))
    assert "reads `in vec3 vs_out_colour` but phong.vert never declares it. Fix: declare" in message
    # a teacher's geometry shader between the two, which the harness does not link, is named
    folder = _submission(tmp_path, frag=frag, name="with-geometry")
    (folder / "phong.geom").write_text("#version 330 core\nlayout(triangles) in;\nvoid main() {}\n")
    assert "never declares it (phong.geom is not used: the harness links phong.vert and phong.frag alone" in (
        _render_error(folder))


def test_a_shader_without_a_colour_output_is_told_to_declare_one(tmp_path):
    frag = REF_FRAG.replace("out vec4 fs_out_col;", "").replace("fs_out_col = vec4(", "gl_FragColor = vec4(")
    message = _render_error(_submission(tmp_path, frag=frag))
    # a teacher's GLSL 1.x student wrote gl_FragColor, and was told only that no output is declared
    assert ("phong.frag: declares no colour output fs_out_col; it writes gl_FragColor, which the core profile removed "
            "(GLSL 1.x). Fix: declare `out vec4 fs_out_col;`") in message  # fmt: skip


def test_a_character_glsl_does_not_allow_is_pointed_at(tmp_path):
    """The compiler says only "syntax error" at a non-ASCII character (a reviewer's Latin-2 byte in code)."""
    frag = REF_FRAG.replace("vec3 ambient = La * Ka;", "vec3 ambiént = La * Ka;")
    message = _render_error(_submission(tmp_path, frag=frag))
    assert "compile error" in message and "holds 'é': GLSL allows only ASCII outside comments" in message
    # the cause first, before the compiler's "syntax error": the summary's headline is the first line (a teacher's)
    assert reason_headline(message).startswith("compile error: phong.frag:") and "holds 'é'" in reason_headline(message)
    commented = REF_FRAG.replace("vec3 ambient = La * Ka;", "vec3 ambient = La * Ka oops; // ambiens fény")
    message = _render_error(_submission(tmp_path, frag=commented, name="commented"))
    assert "compile error" in message and "holds" not in message  # a Hungarian comment is not the cause


def test_wrong_uniform_type(tmp_path):
    frag = REF_FRAG.replace("uniform float specular_power;", "uniform int specular_power;").replace(
        "specular_power);", "float(specular_power));"
    )
    message = _render_error(_submission(tmp_path, frag=frag))
    assert "specular_power is declared int" in message and "Fix: declare `uniform float specular_power;`" in message


@pytest.mark.parametrize("name", ["05_sphere_phong", "02_diffuse_directional_plane", "13_texture_modulation"])
def test_struct_members_and_a_mat3_normal_matrix_bind_through_a_profile(name):
    """A reviewer's course keeps material and light in structs (material.ambient) and passes a mat3 normalMatrix:
    the colours stayed 0 and the matrix was refused."""
    folder = ROOT / "tests" / "backends" / "data" / "struct_course"
    verdict, render = _judged(_backend(folder, profile=str(folder / "profile.toml")), name)
    assert verdict.status == "passed", verdict.summary()
    assert not render.info.get("warnings"), render.info


@pytest.mark.parametrize("name", ["05_sphere_phong", "02_diffuse_directional_plane"])
def test_uniforms_a_macro_names_bind(tmp_path, name):
    """A teacher reviewer's correct shaders declared their uniforms through macros (#define LIGHT_POSITION light_pos,
    then uniform vec3 LIGHT_POSITION): the text names no light_pos, the program does, and they scored 6 % with the
    light, the eye and the exponent never set."""
    macros = {"light_pos": "LIGHT_POSITION", "light_dir": "LIGHT_DIRECTION", "eye_pos": "EYE", "specular_power": "SHININESS"}
    frag = REF_FRAG
    for name_, macro in macros.items():
        frag = re.sub(rf"\b{name_}\b", macro, frag)
    frag = frag.replace("#version 330 core\n", "#version 330 core\n" + "".join(f"#define {m} {n}\n" for n, m in macros.items()))
    verdict, render = _judged(_backend(_submission(tmp_path, frag=frag)), name)
    assert verdict.status == "passed", verdict.summary()
    assert not render.info.get("warnings"), render.info


def test_every_binding_problem_is_named_at_once(tmp_path):
    """A reviewer's shaders with a float Ka, the position under another name and shininess for specular_power
    learnt of one problem per attempt."""
    vert = (ROOT / "shaders" / "reference" / "phong.vert").read_text().replace("vs_in_pos", "position")
    frag = REF_FRAG.replace("uniform vec3 Ka;", "uniform float Ka;").replace("La * Ka", "La * vec3(Ka)")
    frag = frag.replace("specular_power", "shininess")
    message = _render_error(_submission(tmp_path, vert=vert, frag=frag))
    assert "uniform Ka is declared float" in message and "no active vertex position attribute" in message
    assert "Not declared under the elte profile's names either: specular_power" in message


@pytest.mark.parametrize("name", ["05_sphere_phong", "13_texture_modulation"])
def test_vec4_attributes_get_w_from_gl(tmp_path, name):
    """A teacher's `in vec4 vs_in_pos` (MVP * vs_in_pos) and `in vec4 vs_in_norm` were errors; GL fills the
    missing w of a 3-component attribute with 1, and w = 1 through worldIT changes no normal."""
    vert = _edited((ROOT / "shaders" / "reference" / "phong.vert").read_text(), {
        "in vec3 vs_in_pos;": "in vec4 vs_in_pos;", "in vec3 vs_in_norm;": "in vec4 vs_in_norm;",
        "vec4(vs_in_pos, 1)": "vs_in_pos", "vec4(vs_in_norm, 0)": "vs_in_norm"})  # fmt: skip
    assert _verdict(_submission(tmp_path, vert=vert), name).status == "passed"


def _edited(source: str, replacements: dict) -> str:
    """``source`` with each key replaced by its value; each must be there."""
    for old, new in replacements.items():
        assert old in source, old
        source = source.replace(old, new)
    return source


def _verdict(folder, name: str):
    """The judgement of the shaders in ``folder`` on case ``name``."""
    return _judged(_backend(folder), name)[0]


def _judged(backend, name: str):
    """``(verdict, render)`` of ``backend`` on case ``name``, against its mesh expectation; the backend is closed."""
    case = next(c for c in CASES if c.name == name)
    try:
        render = backend.render(case, "mesh")
    finally:
        backend.close()
    return judge(render.image, mesh_expectation(case.scene)), render


@pytest.mark.parametrize("name", ["02_diffuse_directional_plane", "03_diffuse_point_plane"])
def test_vec4_light_uniforms_of_the_light_a_case_does_not_use_are_zero(tmp_path, name):
    """A teacher reviewer's correct shader chose its light by `light_pos != vec4(0)`: the harness had set the
    unused position to (0, 0, 0, 1), a point light at the origin, and every directional case failed."""
    frag = _edited(REF_FRAG, {
        "uniform vec3 light_pos;": "uniform vec4 light_pos;", "uniform vec3 light_dir;": "uniform vec4 light_dir;",
        "light_dir != vec3(0) ? -normalize(light_dir) : normalize(light_pos - vs_out_pos)":
        "light_pos != vec4(0) ? normalize(light_pos.xyz - vs_out_pos) : -normalize(light_dir.xyz)"})  # fmt: skip
    assert _verdict(_submission(tmp_path, frag=frag), name).status == "passed"


def test_missing_position_attribute(tmp_path):
    vert = (ROOT / "shaders" / "reference" / "phong.vert").read_text().replace("vs_in_pos", "position")
    message = _render_error(_submission(tmp_path, vert=vert))
    assert "no active vertex position attribute" in message and "in vec3 vs_in_pos" in message
    # the name it does declare, and the two fixes (a teacher reviewer's LearnOpenGL aPos was not pointed at)
    assert "it declares in vec3 position: if that is the position, name it vs_in_pos, or grade with a --profile" in message


def test_declared_but_unused_uniform_warns(tmp_path):
    frag = REF_FRAG.replace("vec3 ambient = La * Ka;", "vec3 ambient = vec3(0.1);")  # La and Ka now unused
    backend = _backend(_submission(tmp_path, frag=frag))
    render = backend.render(CASE, "mesh")
    backend.close()
    warnings = render.info["warnings"]
    assert any(w.startswith("phong.frag:") and "uniform La is declared but unused" in w for w in warnings), warnings


def test_a_uniform_no_role_sets_warns(tmp_path):
    """A teacher reviewer's `uniform float intensity;` times the colour stayed 0, and no message named it."""
    frag = REF_FRAG.replace("uniform float specular_power;", "uniform float specular_power;\nuniform float intensity;")
    frag = frag.replace("fs_out_col = vec4(", "fs_out_col = intensity * vec4(")
    backend = _backend(_submission(tmp_path, frag=frag))
    warnings = backend.render(CASE, "mesh").info["warnings"]
    backend.close()
    assert any(w.startswith("phong.frag:") and "uniform float intensity is none of the elte profile's uniforms: the "
               "harness never sets it, so it stays 0" in w for w in warnings), warnings  # fmt: skip
    reference = _backend(ROOT / "shaders" / "reference")
    assert not any("is none of the" in w for w in reference.render(CASE, "mesh").info.get("warnings", []))
    reference.close()
    # one declared with a value keeps it (a teacher reviewer's `uniform float shininess = 25.0;` was told it stayed 0)
    given = _backend(_submission(tmp_path, name="given", frag=frag.replace("uniform float intensity;",
                                                                       "uniform float intensity = 0.5;")))  # fmt: skip
    warnings = given.render(CASE, "mesh").info["warnings"]
    given.close()
    assert any("uniform float intensity is none of the elte profile's uniforms: the harness never sets it, so it "
               "keeps the value it is declared with, 0.5" in w for w in warnings), warnings  # fmt: skip
    # a bool's value is said as GLSL writes it (a teacher reviewer's `uniform bool use_texture = true;` was told 1)
    flag = frag.replace("uniform float intensity;", "uniform bool lit = true;").replace("intensity * vec4(", "float(lit) * vec4(")
    given = _backend(_submission(tmp_path, name="flag", frag=flag))
    warnings = given.render(CASE, "mesh").info["warnings"]
    given.close()
    assert any("uniform bool lit is none of the elte profile's uniforms: the harness never sets it, so it keeps the "
               "value it is declared with, true" in w for w in warnings), warnings  # fmt: skip


def test_a_flat_input_of_phong_shading_warns_and_flat_shadings_own_do_not(tmp_path):
    """A teacher reviewer's flat position and flat normal in phong.frag were told only that two terms are wrong."""
    from conformance.grading.glsl import FLAT_INPUT

    vert = (ROOT / "shaders" / "reference" / "phong.vert").read_text().replace("out vec3 vs_out_norm;",
                                                                               "flat out vec3 vs_out_norm;")  # fmt: skip
    backend = _backend(_submission(tmp_path, frag=REF_FRAG.replace("in vec3 vs_out_norm;", "flat in vec3 vs_out_norm;"),
                                   vert=vert))  # fmt: skip
    warnings = backend.render(CASE, "mesh").info["warnings"]
    backend.close()
    assert any(w.startswith("phong.frag:") and f"in vs_out_norm is {FLAT_INPUT}" in w for w in warnings), warnings
    reference = _backend(ROOT / "shaders" / "reference")
    flat_case = next(c for c in CASES if c.scene.shading == "flat")
    assert not any(FLAT_INPUT in w for w in reference.render(flat_case, "mesh").info.get("warnings", []))
    reference.close()


def test_a_second_sampler_warns(tmp_path):
    """A teacher reviewer's detail map, a second sampler2D the harness never binds, read the one texture bound (unit
    0) again, and the student was told only that the texture differs. One sampler under another name is no warning."""
    frag = _edited(REF_FRAG, {"uniform sampler2D texImage;": "uniform sampler2D texImage;\nuniform sampler2D detail;",
                              "texture(texImage, vs_out_tex0.st)": "texture(texImage, vs_out_tex0.st) * texture(detail, vs_out_tex0.st * 4.0)"})  # fmt: skip
    backend = _backend(_submission(tmp_path, frag=frag))
    warnings = backend.render(CASE, "mesh").info["warnings"]
    backend.close()
    line = frag.splitlines().index("uniform sampler2D detail;") + 1
    assert [w for w in warnings if "sampler" in w] == [
        (f"phong.frag:{line}: uniform sampler2D detail: the harness binds one texture, the elte profile's texImage, to "
        "unit 0, and a sampler it does not set reads unit 0 too: detail samples that same texture (the lab's model "
        "has one texture)")], warnings  # fmt: skip
    renamed = _backend(_submission(tmp_path, frag=re.sub(r"\btexImage\b", "colourMap", REF_FRAG), name="renamed"))
    assert not any("sampler" in w for w in renamed.render(CASE, "mesh").info.get("warnings", []))
    renamed.close()


def test_a_position_from_gl_fragcoord_warns(tmp_path):
    """A teacher reviewer's p = gl_FragCoord.xyz was headed normal-inward, with advice about derivatives."""
    frag = REF_FRAG.replace("normalize(light_pos - vs_out_pos)", "normalize(light_pos - gl_FragCoord.xyz)")
    backend = _backend(_submission(tmp_path, frag=frag))
    warnings = backend.render(CASE, "mesh").info["warnings"]
    backend.close()
    assert any(w.startswith("phong.frag: reads gl_FragCoord, which is in window coordinates") for w in warnings)
    # its own depth handed back (another reviewer's correct gl_FragDepth = gl_FragCoord.z) is no position
    frag = REF_FRAG.replace("fs_out_col = vec4(", "gl_FragDepth = gl_FragCoord.z;\n\tfs_out_col = vec4(")
    backend = _backend(_submission(tmp_path, frag=frag, name="depth"))
    render = backend.render(CASE, "mesh")
    backend.close()
    assert not any("gl_FragCoord" in w or "gl_FragDepth" in w for w in render.info.get("warnings", []))
    # another depth is warned (a teacher reviewer's gl_FragDepth = 0.5 showed the far side)
    frag = REF_FRAG.replace("fs_out_col = vec4(", "gl_FragDepth = 0.5;\n\tfs_out_col = vec4(")
    backend = _backend(_submission(tmp_path, frag=frag, name="constant"))
    warnings = backend.render(CASE, "mesh").info["warnings"]
    backend.close()
    assert any(w.startswith("phong.frag: writes gl_FragDepth, so the depth test compares that") for w in warnings)


def test_nan_output_is_an_error(tmp_path, expectations):
    frag = REF_FRAG.replace("fs_out_col = vec4(", "fs_out_col = vec4(vec3(0.0) / 0.0 + ")
    backend = _backend(_submission(tmp_path, frag=frag))
    verdict = judge(backend.render(CASE, "mesh").image, expectations[CASE.name])
    backend.close()
    assert verdict.status == "error" and "NaN or infinite output" in verdict.reason


# llvmpipe cuts every loop at 65,535 iterations, so one endless loop ends in time;
# eight long sequential loops of transcendentals take ~18 s at 256 x 256 here, far
# past the 2 s limit the test sets (a GPU has no such cut: a real hang stays a hang).
HANG = "float burn(vec2 seed)\n{\n\tfloat acc = 0.0;\n" + "".join(
    f"\tfor (int i = 0; i < 60000; i++) acc += sin(seed.x * float(i) + {n}.0) * cos(seed.y * float(i) + acc);\n"
    for n in range(8)
) + "\treturn acc;\n}\n"


def test_a_hanging_shader_times_out_and_the_run_goes_on(tmp_path):
    frag = REF_FRAG.replace("void main()", HANG + "\nvoid main()").replace(
        "fs_out_col = vec4(", "fs_out_col = vec4(vec3(burn(vs_out_tex0) * 1e-30) + "
    )
    folder = _submission(tmp_path, frag=frag)
    ref = ROOT / "shaders" / "reference"
    for ext in ("vert", "frag"):  # a healthy Gouraud pair beside the hanging Phong one
        (folder / f"gouraud.{ext}").write_text((ref / f"gouraud.{ext}").read_text())
    backend = _backend(folder, timeout=2)
    cases = [c for c in CASES if c.name in ("05_sphere_phong", "06_sphere_gouraud")]
    results = run_cases(cases, [backend], tmp_path / "out", quiet=True)
    by_case = {r["case"]: r for r in results["records"]}
    assert by_case["05_sphere_phong"]["status"] == "error"
    assert by_case["05_sphere_phong"]["reason"].startswith("timeout")
    assert by_case["06_sphere_gouraud"]["status"] == "passed"
    assert json.loads((tmp_path / "out" / "results.json").read_text())["records"][1]["status"] == "passed"


def test_wrong_renderer_stops_the_run(tmp_path):
    probe = GLBackend(shaders=ROOT / "shaders" / "reference")
    if not probe.availability().ok:
        probe.close()
        pytest.skip(f"gl backend unavailable: {probe.availability().reason}")
    probe.close()
    cmd = [sys.executable, "-m", "conformance.cli", "run", "--backend", "gl", "--gl-renderer", "NoSuchGPU",
           "--case", "01_*", "--out", str(tmp_path), "--quiet"]  # fmt: skip
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "does not contain 'NoSuchGPU'" in proc.stderr and "Refusing to run" in proc.stderr
    assert not (tmp_path / "results.json").exists()


def test_skips_say_why(tmp_path):
    folder = _submission(tmp_path)  # Phong only
    frag = REF_FRAG.replace("uniform vec3 light_dir;\t\t// directional light: the direction the light travels\n", "")
    frag = frag.replace("light_dir != vec3(0) ? -normalize(light_dir) : ", "")
    (folder / "phong.frag").write_text(frag)
    backend = GLBackend(shaders=folder)
    gouraud = next(c for c in CASES if c.scene.shading == "gouraud")
    directional = next(c for c in CASES if c.scene.shading == "phong" and c.scene.light.kind == "directional")
    assert backend.supports(gouraud, "mesh") == "the submission has no gouraud shader (gouraud.vert + gouraud.frag)"
    assert backend.supports(directional, "mesh").startswith("the shader declares no uniform for directional lights")
    assert backend.supports(CASE, "mesh") is None
    backend.close()
    # the declaration in a block the preprocessor leaves out (a teacher's #if 0) is none
    (folder / "phong.frag").write_text(REF_FRAG.replace("uniform vec3 light_dir;", "#if 0\nuniform vec3 light_dir;\n#endif")
                                       .replace("light_dir != vec3(0) ? -normalize(light_dir) : ", ""))  # fmt: skip
    backend = GLBackend(shaders=folder)
    assert backend.supports(directional, "mesh").startswith("the shader declares no uniform for directional lights")
    backend.close()


def test_a_texture_beyond_the_drivers_largest_is_skipped_with_the_reason():
    """Beyond GL_MAX_TEXTURE_SIZE a driver draws black, which a reviewer's case saw diagnosed as missing-ambient."""
    textured = next(c for c in CASES if not c.scene.texture.is_white)
    backend = _backend(ROOT / "shaders" / "reference")
    largest = backend.environment()["GL_MAX_TEXTURE_SIZE"]
    assert largest >= 1024 and backend.supports(textured, "mesh") is None  # GL 3.3 promises 1024
    backend._info["GL_MAX_TEXTURE_SIZE"] = 4  # a driver that takes less than this case's texture
    h, w = textured.scene.texture.texels.shape[:2]
    assert backend.supports(textured, "mesh") == (f"the texture is {w} x {h} texels, beyond this driver's "
                                                  "GL_MAX_TEXTURE_SIZE of 4")  # fmt: skip
    backend.close()


def test_a_light_uniform_declared_but_unused_is_judged_and_named(tmp_path):
    """The lab's starting point declares every uniform; a point-light-only solution leaves light_dir unused. It
    was skipped, and scored 100 % where a student who tried the directional light and slipped scored 67 %."""
    from conformance.grading.grade import rubric

    frag = REF_FRAG.replace("light_dir != vec3(0) ? -normalize(light_dir) : ", "")  # declared, never used
    backend = _backend(_submission(tmp_path, frag=frag))
    directional = next(c for c in CASES if c.scene.shading == "phong" and c.scene.light.kind == "directional")
    assert backend.supports(directional, "mesh") is None
    results = run_cases([directional, CASE], [backend], tmp_path / "out", quiet=True)
    failed, passed = results["records"]
    assert failed["status"] == "failed" and passed["status"] == "passed"
    feedback = rubric(results["records"])["directional light"]["feedback"]
    assert "the shaders never use light_dir: implement the directional light" in feedback, feedback


def test_a_shader_that_always_adds_both_lights_fails(tmp_path, expectations):
    """A teacher's shader summed the point and the directional light in every case and scored 100 %: the harness
    sets light_pos = (0, 0, 0) in a directional case, and every directional case's object held the origin, where
    such a light lights nothing the camera sees. Case 19's sphere keeps clear of it."""
    diffuse = "vec3 diffuse = Ld * Kd * di;"
    assert diffuse in REF_FRAG
    both = REF_FRAG.replace(diffuse, diffuse + "\n\tif (light_dir != vec3(0))  // the point light too\n\t\tdiffuse += "
                            "Ld * Kd * clamp(dot(normalize(light_pos - vs_out_pos), normal), 0.0f, 1.0f);")
    case = next(c for c in CASES if c.name == "19_wide_viewport")
    backend = _backend(_submission(tmp_path, frag=both))
    try:
        assert _verdicts(backend, expectations, [case])[case.name].status == "failed"
    finally:
        backend.close()


def test_a_built_in_the_core_profile_removed_is_warned_of(tmp_path):
    frag = REF_FRAG.replace("texture(texImage, vs_out_tex0.st)", "texture2D(texImage, vs_out_tex0.st)")
    assert frag != REF_FRAG
    backend = _backend(_submission(tmp_path, frag=frag))
    try:  # Mesa compiles it
        warnings = backend.render(CASE, "mesh").info["warnings"]
    finally:
        backend.close()
    assert any(w.startswith("phong.frag:") and "texture2D is not in GLSL 330 core profile" in w for w in warnings)


def test_a_colour_output_at_another_location_is_an_error(tmp_path):
    """A teacher's layout(location = 1) out vec4 fs_out_col overrode the harness's location 0, whose attachment then
    showed stripes, diagnosed as every lighting term wrong."""
    frag = REF_FRAG.replace("out vec4 fs_out_col;", "layout(location = 1) out vec4 fs_out_col;")
    assert frag != REF_FRAG
    backend = _backend(_submission(tmp_path, frag=frag))
    try:
        with pytest.raises(BackendError, match=r"phong.frag:8: out fs_out_col is at location 1, and the harness reads "
                                               r"the colour at location 0"):  # fmt: skip
            backend.render(CASE, "mesh")
    finally:
        backend.close()
    at_zero = _backend(_submission(tmp_path, frag=frag.replace("location = 1", "location = 0"), name="at-zero"))
    try:
        assert judge(at_zero.render(CASE, "mesh").image, mesh_expectation(CASE.scene)).status == "passed"
    finally:
        at_zero.close()


def test_an_attribute_at_another_location_than_the_labs_is_an_error(tmp_path):
    """A teacher reviewer's layout(location = 1, 2, 3) on the three attributes scored 100 %: the harness binds them by
    name, where the lab's program binds position, normal and texture coordinate to 0, 1 and 2, which the qualifier
    overrides, and draws the normals as positions."""
    vert = (ROOT / "shaders" / "reference" / "phong.vert").read_text()
    moved = vert.replace("in vec3 vs_in_pos;", "layout(location = 1) in vec3 vs_in_pos;").replace(
        "in vec3 vs_in_norm;", "layout(location = 0) in vec3 vs_in_norm;")  # fmt: skip
    assert moved != vert
    message = _render_error(_submission(tmp_path, vert=moved))
    assert "phong.vert:5: in vs_in_pos is at location 1, and the program feeds the position at location 0" in message
    assert "there vs_in_pos would read the normals. Fix: layout(location = 0) in vec3 vs_in_pos;" in message
    assert "in vs_in_norm is at location 0" in message and "would read the positions" in message
    at_the_labs = moved.replace("location = 1", "location = 7").replace("location = 0", "location = 1").replace(
        "location = 7", "location = 0")  # fmt: skip
    backend = _backend(_submission(tmp_path, vert=at_the_labs, name="at-the-labs"))
    try:
        assert judge(backend.render(CASE, "mesh").image, mesh_expectation(CASE.scene)).status == "passed"
    finally:
        backend.close()
    # a course whose program reads the locations back leaves [attribute_locations] out of its profile
    profile = tmp_path / "by-name.toml"
    profile.write_text('name = "by-name"\n[attributes]\nposition = ["vs_in_pos"]\n')
    backend = _backend(_submission(tmp_path, vert=moved, name="by-name"), profile=str(profile))
    try:
        assert judge(backend.render(CASE, "mesh").image, mesh_expectation(CASE.scene)).status == "passed"
    finally:
        backend.close()


def test_a_colour_output_never_written_is_an_error(tmp_path, reference_gl):
    """A teacher's shader declared fs_out_col and wrote outColor: Mesa put outColor where fs_out_col was, and it
    scored 100 %; a strict driver draws nothing. Warned of, another teacher's (the colour left in a local) was
    diagnosed as code the compiler removed, or as NaN output: GLSL leaves the output undefined, so nothing is judged."""
    frag = REF_FRAG.replace("out vec4 fs_out_col;", "out vec4 fs_out_col;\nout vec4 outColor;").replace(
        "fs_out_col = vec4(", "outColor = vec4(")
    backend = _backend(_submission(tmp_path, frag=frag))
    try:
        with pytest.raises(BackendError, match=r"phong.frag:8: out fs_out_col is declared but never written.* Fix: "
                                               r"write the colour to fs_out_col"):  # fmt: skip
            backend.render(CASE, "mesh")
        lab = reference_gl.render(CASE, "mesh").info.get("warnings", [])
    finally:
        backend.close()
    assert not any("never written" in w for w in lab)


@pytest.mark.parametrize("line, error", [
    ("", r"phong.vert: gl_Position is never written, so nothing is drawn. Fix: set gl_Position = MVP \* vec4"),
    ("gl_Position = vec4(vs_in_pos, 1);", r"phong.vert: no active transform: declare `uniform mat4 MVP;`"),
])  # fmt: skip
def test_a_vertex_shader_without_a_transform_is_told_what_it_lacks(tmp_path, line, error):
    """A teacher's vertex shader that never wrote gl_Position was told to declare the MVP it declared."""
    vert = (ROOT / "shaders" / "reference" / "phong.vert").read_text()
    transform = "gl_Position = MVP * vec4(vs_in_pos, 1);"
    assert transform in vert
    backend = _backend(_submission(tmp_path, vert=vert.replace(transform, line)))
    try:
        with pytest.raises(BackendError, match=error):
            backend.render(CASE, "mesh")
    finally:
        backend.close()


@pytest.mark.parametrize("stage, plain, block, error", [
    ("frag", "uniform vec3 La;\nuniform vec3 Ld;", "layout(std140) uniform Lighting {\n\tvec3 La;\n\tvec3 Ld;\n};",
     (r"phong.frag:\d+: the uniform block Lighting holds La, Ld: the harness sets plain uniforms .* Fix: declare them "
     r"as plain uniforms \(uniform vec3 La; uniform vec3 Ld;\)")),
    ("frag", "uniform float specular_power;", "uniform Shine { float specular_power; } shine;",
     r"the uniform block Shine holds specular_power: .*\(uniform float specular_power;\)$"),
    ("vert", "uniform mat4 MVP;", "uniform Transform { mat4 MVP; };",
     r"^phong.vert:\d+: the uniform block Transform holds MVP: [^\n]*\(uniform mat4 MVP;\)$"),  # not "declare MVP"
])  # fmt: skip
def test_roles_in_a_uniform_block_are_an_error_that_says_so(tmp_path, stage, plain, block, error):
    """A teacher's std140 block of the colours was told "no uniform for Ka" (and "nothing was drawn")."""
    sources = {"frag": REF_FRAG, "vert": (ROOT / "shaders" / "reference" / "phong.vert").read_text()}
    assert plain in sources[stage]
    sources[stage] = sources[stage].replace(plain, block)
    if "shine" in block:
        sources[stage] = sources[stage].replace("specular_power)", "shine.specular_power)")
    backend = _backend(_submission(tmp_path, frag=sources["frag"], vert=sources["vert"]))
    try:
        with pytest.raises(BackendError, match=re.compile(error, re.MULTILINE)):
            backend.render(CASE, "mesh")
    finally:
        backend.close()


def test_a_uniform_block_the_code_never_reads_is_no_error(tmp_path):
    """A leftover block with the eye in it, in shaders that never read it, is the same as an unused declaration."""
    frag = REF_FRAG.replace("void main()", "layout(std140) uniform Camera { vec3 eye; };\nvoid main()", 1)
    backend = _backend(_submission(tmp_path, frag=frag))
    try:
        assert backend.render(CASE, "mesh").image.shape[:2] == (CASE.scene.camera.height, CASE.scene.camera.width)
    finally:
        backend.close()


@pytest.mark.parametrize("body, written", [
    ("fs_out_col = vec4(1);", True), ("fs_out_col.rgb *= 2.0;", True), ("shade(fs_out_col);", True),
    ("fs_out_col.rgb.r = 1.0;", True), ("fs_out_col . a = 1.0;", True), ("fs_out_col[3] = 1.0;", True),
    ("fs_out_col[k[0]] = 1.0;", True), ("fs_out_col++;", True), ("--fs_out_col;", True), ("x = -fs_out_col;", False),
    ("outColor = vec4(1);", False), ("vec4 c = vec4(1); outColor = c == fs_out_col ? c : c;", False),
])  # fmt: skip
def test_whether_the_colour_output_is_written_is_read_from_the_source(body, written):
    """Without a GPU: a macro may write it, its declarations do not ("out vec4 fs_out_col, other;")."""
    from conformance.backends.gl_worker import _written

    source = f"#version 330 core\nout vec4 fs_out_col, outColor;\nvoid main() {{ {body} }}\n"
    assert _written(source, "fs_out_col") is written
    macro = "#version 330 core\n#define OUT fs_out_col\nout vec4 fs_out_col;\nvoid main() { OUT = vec4(1); }\n"
    assert _written(macro, "fs_out_col")


def test_code_the_preprocessor_leaves_out_warns_of_nothing(tmp_path):
    """A teacher reviewer's debugging block under #if 0, and a branch for GLSL before 1.30 under #if __VERSION__ <
    130, had a correct shader headed by gl_FragDepth, gl_FragCoord and discard warnings; the same lines compiled
    are warned of."""
    dead = ("#if __VERSION__ < 130\n\tif (ndl < -0.5) discard;\n\tgl_FragDepth = 0.5;\n#endif\n"
            "#if 0\n\tfs_out_col = vec4(vec3(gl_FragCoord.z), 1);\n\tgl_FragDepth = 0.5;\n#endif\n")  # fmt: skip
    frag = REF_FRAG.replace("\tfs_out_col = vec4(", dead + "\tfs_out_col = vec4(")
    backend = _backend(_submission(tmp_path, frag=frag))
    render = backend.render(CASE, "mesh")
    backend.close()
    assert not render.info.get("warnings"), render.info
    live = frag.replace("#if __VERSION__ < 130", "#if __VERSION__ >= 330")
    backend = _backend(_submission(tmp_path, frag=live, name="live"))
    warnings = backend.render(CASE, "mesh").info["warnings"]
    backend.close()
    assert any("writes gl_FragDepth" in w for w in warnings) and any("discards fragments" in w for w in warnings)
    assert not any("gl_FragCoord" in w for w in warnings)  # still under #if 0
