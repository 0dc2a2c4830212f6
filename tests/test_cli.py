"""The command line as a user meets it."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conformance.cases import TAGS

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "conformance.cli", *args], check=False, capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)  # fmt: skip


def test_help_explains_the_backends():
    proc = _cli("run", "--help")
    assert proc.returncode == 0
    for word in ("reference", "gl", "--shaders", "--gl-renderer", "--timeout", "results.json", "Exit status"):
        assert word in proc.stdout


def test_reference_run_writes_results_for_every_case(tmp_path):
    proc = _cli("run", "--backend", "reference", "--out", str(tmp_path), "--quiet")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["schema"] == "conformance-results/1"
    cases = {r["case"]: r for r in results["records"]}
    assert len(cases) >= 14
    assert set().union(*(r["tags"] for r in cases.values())) == set(TAGS)
    mesh = [r for r in results["records"] if r["expectation"] == "mesh"]
    assert all(r["status"] == "passed" and not r["informational"] for r in mesh)
    analytic = [r for r in results["records"] if r["expectation"] == "analytic"]
    assert all(r["informational"] for r in analytic)
    assert all(len(r["case_hash"]) == 16 for r in results["records"])
    record = mesh[0]
    for key in ("ssim", "psnr", "max_abs_error", "mean_abs_error", "rmse", "failing_pixels", "masked_pixels",
                "covered_pixels", "worst_pixel"):  # fmt: skip
        assert key in record["metrics"]
    assert (tmp_path / record["images"]["rendered"]).is_file()


def test_bad_case_file_is_a_clear_error(tmp_path):
    (tmp_path / "bad.toml").write_text('description = "x"\ntags = []\nshading = "phong"\n[camera]\neye = [0, 0]\n')
    proc = _cli("run", "--backend", "reference", "--cases", str(tmp_path), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    assert "bad.toml: [camera] target: missing. Fix: add target = [0.0, 0.0, 0.0]" in proc.stderr
    assert "Nothing was run: fix the file, or leave it out with --case" in proc.stderr  # a case reviewer's question
    assert "Traceback" not in proc.stderr


def test_no_matching_case(tmp_path):
    proc = _cli("run", "--backend", "reference", "--case", "nothing*", "--out", str(tmp_path))
    assert proc.returncode == 2 and "no case" in proc.stderr


@pytest.mark.parametrize("command", ["run", "grade"])
def test_a_cases_folder_that_does_not_exist_is_named(tmp_path, command):
    args = [str(ROOT / "shaders" / "reference")] if command == "grade" else []
    proc = _cli(command, *args, "--cases", str(tmp_path / "nowhere"), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and f"{tmp_path / 'nowhere'}: no such folder; --cases takes a folder" in proc.stderr


def test_paths_are_told_as_the_user_gave_them(tmp_path):
    # run makes its paths absolute (a port may change the working directory); its messages had said them so
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "01_a.toml").write_text('name = "a"\n')
    runs = {("--cases", "mine"): "bad case file: mine/01_a.toml: name: unknown field. Fix: a case is named by its "
                                 "file name (01_a); remove the field",
            ("--cases", "nowhere"): "conformance: nowhere: no such folder",
            ("--backend", "gl", "--shaders", "nowhere"): "backend gl: nowhere: not a folder",
            ("--backend", "images", "--images", "nowhere"): "backend images: nowhere/manifest.json: cannot be read"}
    for args, message in runs.items():
        backend = () if "--backend" in args else ("--backend", "reference")
        proc = subprocess.run([sys.executable, "-m", "conformance.cli", "run", *backend, *args, "--case", "01_*",
                               "--out", "out"], check=False, capture_output=True, text=True, timeout=300,
                              cwd=tmp_path)  # fmt: skip
        assert proc.returncode == 2 and message in proc.stderr, (args, proc.stderr)
        assert str(tmp_path) not in proc.stderr


def test_random_cases_are_valid_reproducible_and_varied(tmp_path):
    from conformance.cases import load_cases

    for folder in ("a", "b"):
        proc = _cli("random-cases", str(tmp_path / folder), "--count", "30", "--seed", "5")
        assert proc.returncode == 0, proc.stderr
        assert "conformance run --cases" in proc.stdout
    texts = [sorted(p.read_text() for p in (tmp_path / f).glob("*.toml")) for f in ("a", "b")]
    assert len(texts[0]) == 30 and texts[0] == texts[1]  # the same seed, the same files
    cases = load_cases(tmp_path / "a")  # every file validates, tags included
    tags = set().union(*(c.tags for c in cases))
    assert {"plane", "sphere", "mesh", "flat", "gouraud", "phong", "point", "directional", "texture"} <= tags
    assert _cli("random-cases", str(tmp_path / "c"), "--count", "0").returncode == 2


def test_extreme_random_cases_reach_far_tiny_and_huge_scenes(tmp_path):
    """--extreme scales each scene by 0.01-1000 and moves it up to 30 000 away; the files still validate."""
    import numpy as np

    from conformance.cases import load_cases
    from conformance.random_cases import write_random_cases

    write_random_cases(tmp_path / "x", 30, 7, extreme=True)
    cases = load_cases(tmp_path / "x")
    eye = np.array([np.linalg.norm(c.scene.camera.eye) for c in cases])
    scale = np.array([np.abs(np.linalg.svd(np.asarray(c.scene.world)[:3, :3], compute_uv=False)).min() for c in cases])
    assert eye.max() > 1000 and eye.min() < 100  # far from the origin, and not
    assert scale.min() <= 0.01 * 1.8 and scale.max() >= 10 * 0.5  # tiny and huge


def test_random_cases_of_ones_own_mesh(tmp_path):
    """``--mesh``: every case shows the given mesh, scaled to its size; a mesh that cannot be read is bad input."""
    from conformance.cases import load_cases

    lines = (ROOT / "tests" / "backends" / "data" / "meshes" / "cube.obj").read_text().splitlines()

    def moved(name, scale, offset):
        path = tmp_path / name
        path.write_text("\n".join(f"v {' '.join(str(scale * float(x) + o) for x, o in zip(ln.split()[1:], offset))}"
                                 if ln.startswith("v ") else ln for ln in lines))  # fmt: skip
        return str(path)

    # 100 times larger, and 20 times smaller far from the origin: the camera, light and clip planes follow
    meshes = [moved("big.obj", 100.0, (0, 0, 0)), moved("far.obj", 0.05, (5, 0, 0))]
    proc = _cli("random-cases", str(tmp_path / "a"), "--count", "8", "--seed", "3", "--mesh", meshes[0], "--mesh", meshes[1])
    assert proc.returncode == 0, proc.stderr
    cases = load_cases(tmp_path / "a")
    assert len(cases) == 8 and all(c.scene.surface.kind == "mesh" for c in cases)
    names = {c.name: Path(c.scene.surface.mesh_path).name for c in cases}
    assert set(names.values()) == {"m0_big.obj", "m1_far.obj"}
    assert all(c.scene.camera.far >= 1e4 for c in cases if names[c.name] == "m0_big.obj")
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 0\nf 1//1 2//1 3//1\n")
    proc = _cli("random-cases", str(tmp_path / "b"), "--mesh", str(tmp_path / "bad.obj"))
    assert proc.returncode == 2 and "bad.obj:5" in proc.stderr and "length zero" in proc.stderr
    assert "Traceback" not in proc.stderr


PORT = '''
import numpy as np
from conformance.backends.base import Availability, Backend, Render
from conformance.grading.variants import MISTAKES, render_variant
from reference_impl.expectation import analytic_expectation, mesh_expectation


class Port(Backend):
    """A port that renders the reference's own image; it takes no options at all."""

    name = "port"

    def availability(self):
        return Availability(True)

    def render(self, case, expectation):
        return Render(mesh_expectation(case.scene).image.astype(np.float32))


class Missing(Port):
    name = "missing"

    def availability(self):
        return Availability(False, "libmyrenderer.so not found")


class RayCaster(Port):
    """The ideal surface, cast at pixel centres, but declared as a rasteriser (judged against the triangles)."""

    name = "raycaster"

    def render(self, case, expectation):
        return Render(analytic_expectation(case.scene, dtype=np.float32).image)


class BlinnPort(Port):
    """A port with Blinn-Phong's half vector in place of the reflection vector."""

    name = "blinn-port"

    def render(self, case, expectation):
        blinn = next(m for m in MISTAKES if m.id == "blinn-phong")
        return Render(render_variant(case.scene, blinn).astype(np.float32))


class NarrowFovPort(Port):
    """A port whose projection takes fov_y 10 % narrower: the object comes out larger."""

    name = "narrow-fov-port"

    def render(self, case, expectation):
        from dataclasses import replace

        camera = replace(case.scene.camera, fov_y=case.scene.camera.fov_y * 0.9)
        return Render(mesh_expectation(replace(case.scene, camera=camera)).image.astype(np.float32))


class BlackBackgroundPort(Port):
    """A port that clears to black whatever the case's background."""

    name = "black-background-port"

    def render(self, case, expectation):
        from dataclasses import replace

        return Render(mesh_expectation(replace(case.scene, background=np.zeros(3))).image.astype(np.float32))


class HalfFloatPort(Port):
    """A port that hands its image back in float16."""

    name = "half-float-port"

    def render(self, case, expectation):
        return Render(mesh_expectation(case.scene).image.astype(np.float16).astype(np.float32))


class Float16Port(Port):
    """A port that computes the lighting in float16 (GLSL ES mediump), on the reference's coverage: positions and
    normals interpolated in float64, then the model evaluated in half precision. Untextured Phong cases only."""

    name = "float16-port"

    def render(self, case, expectation):
        from reference_impl.expectation import drawn_mesh, mesh_raster
        from reference_impl.geometry import normal_matrix
        from reference_impl.lighting import evaluate_lighting, normalize

        scene = case.scene
        mesh, raster, world = drawn_mesh(scene), mesh_raster(scene), scene.world
        corners = mesh.triangles[raster.tri]  # (N, 3) vertex ids
        position = np.einsum("nk,nkc->nc", raster.bary, mesh.positions[corners]) @ world[:3, :3].T + world[:3, 3]
        normal = np.einsum("nk,nkc->nc", raster.bary, mesh.normals[corners]) @ normal_matrix(world)[:3, :3].T
        half = np.float16
        with np.errstate(all="ignore"):
            terms = evaluate_lighting(position.astype(half), normalize(normal.astype(half)), scene.camera.eye,
                                      scene.light, scene.material, dtype=half)
        H, W = scene.camera.height, scene.camera.width
        image = np.tile(np.asarray(scene.background, np.float32), (H * W, 1))
        image[raster.pix] = terms.total.astype(np.float32)
        return Render(image.reshape(H, W, 3))


class DirSignPort(Port):
    """A port whose directional light is taken the wrong way."""

    name = "dirsign-port"

    def render(self, case, expectation):
        sign = next(m for m in MISTAKES if m.id == "light-direction-sign")
        return Render(render_variant(case.scene, sign).astype(np.float32))


class NoDevice(Port):
    name = "no-device"

    def __init__(self):
        import os

        os.environ["MYPORT_DEVICE_XYZ"]  # raises KeyError: not a lookup of the backend's name


class Impostor(Port):
    name = "gl"


class OffPort(Port):
    """A port whose image is off by a constant no known mistake explains."""

    name = "off-port"

    def render(self, case, expectation):
        return Render(mesh_expectation(case.scene).image.astype(np.float32) + 0.01)
'''


def test_a_port_outside_the_suite_is_run_by_file_and_class(tmp_path):
    """docs/backends.md: --backend FILE.py:CLASS. A reviewer had to write a wrapper script, and a backend without
    **options crashed on the command line's options."""
    (tmp_path / "myport.py").write_text(PORT)
    proc = _cli("run", "--backend", f"{tmp_path / 'myport.py'}:Port", "--case", "05_*", "--out", str(tmp_path / "o"),
                "--quiet")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "05_sphere_phong  port/mesh" in proc.stdout and "passed" in proc.stdout


def test_a_port_computing_in_float16_is_told_so_and_a_small_mistake_is_not(tmp_path):
    """A case reviewer's float16 port failed every case with no diagnosis: its error is the model's own in float16.
    A constant 0.01 off is not."""
    (tmp_path / "port.py").write_text(PORT)
    for port, said in (("Float16Port", True), ("OffPort", False)):
        proc = _cli("run", "--backend", f"{tmp_path / 'port.py'}:{port}", "--case", "05_*", "--case", "10_*",
                    "--out", str(tmp_path / port), "--quiet")  # fmt: skip
        assert proc.returncode == 1, proc.stderr
        records = json.loads((tmp_path / port / "results.json").read_text())["records"]
        named = [[m["id"] for m in (r.get("diagnosis") or {}).get("mistakes", [])] for r in records]
        assert all(r["status"] == "failed" for r in records) and len(records) == 2
        assert all(("half-precision" in n) == said for n in named), named
        if said:
            assert "compute in float32 at least (a GLSL ES port: highp, not mediump)" in records[0]["diagnosis"]["sentence"]


def test_a_port_file_imports_its_siblings(tmp_path):
    """A reviewer's raycast.py imported its own port.py beside it: ModuleNotFoundError, unless PYTHONPATH was set."""
    (tmp_path / "portmaths.py").write_text(PORT)
    (tmp_path / "wrapper.py").write_text("from portmaths import Port as Wrapped\n")
    proc = _cli("run", "--backend", f"{tmp_path / 'wrapper.py'}:Wrapped", "--case", "05_*", "--out", str(tmp_path / "o"),
                "--quiet")  # fmt: skip
    assert proc.returncode == 0, proc.stderr


def test_a_ray_caster_judged_as_a_rasteriser_is_told_which_expectation_it_wants(tmp_path):
    """A port-checker's ray caster failed 27 674 pixels of the triangles with no hint of --images-expectation analytic."""
    import json

    (tmp_path / "myport.py").write_text(PORT)
    _cli("run", "--backend", f"{tmp_path / 'myport.py'}:RayCaster", "--case", "05_*", "--out", str(tmp_path / "o"),
         "--quiet")  # fmt: skip
    (record,) = json.loads((tmp_path / "o" / "results.json").read_text())["records"]
    assert record["status"] == "failed"
    (mistake,) = record["diagnosis"]["mistakes"]
    assert mistake["id"] == "ray-cast-surface" and "--images-expectation analytic" in record["diagnosis"]["sentence"]
    assert mistake["evidence"]["failing_pixels_analytic"] == 0 < mistake["evidence"]["failing_pixels_mesh"]


def test_a_backend_asked_for_but_unavailable_is_never_a_green_run(tmp_path):
    (tmp_path / "myport.py").write_text(PORT)
    proc = _cli("run", "--backend", f"{tmp_path / 'myport.py'}:Missing", "--case", "05_*", "--out", str(tmp_path / "o"),
                "--quiet")  # fmt: skip
    assert proc.returncode == 1 and "backend missing was asked for but is unavailable: libmyrenderer.so" in proc.stderr


@pytest.mark.parametrize("spec, message", [
    ("nosuch", "unknown backend 'nosuch'; known: "),
    ("nowhere.py:Port", "backend 'nowhere.py:Port' cannot be loaded: FileNotFoundError: nowhere.py does not exist"),
    ("json:dumps", "backend 'json:dumps': dumps is not a subclass of conformance.backends.base.Backend"),
    ("json:Nope", "backend 'json:Nope': json defines no Nope (and no Backend class)"),
    ("myport.py", "backend 'myport.py': say which class in it is the backend: --backend myport.py:CLASS"),
])  # fmt: skip
def test_a_backend_that_cannot_be_found_is_bad_input(tmp_path, spec, message):
    proc = _cli("run", "--backend", spec, "--case", "05_*", "--out", str(tmp_path / "o"), "--quiet")
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr





def test_a_run_that_judged_nothing_is_never_green(tmp_path):
    # This mistake's folder has Phong shaders only: every record of a flat case is skipped, and nothing was tested.
    proc = _cli("run", "--backend", "gl", "--shaders", str(ROOT / "shaders" / "mistakes" / "normal-world-matrix"),
                "--case", "07_*",
                "--out", str(tmp_path), "--quiet")  # fmt: skip
    if "unavailable" in proc.stderr:
        pytest.skip(f"no GL here: {proc.stderr.strip()}")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "nothing was judged: every record was skipped" in proc.stderr


@pytest.mark.parametrize("args, message", [
    (["run", "--timeout", "-1"], "argument --timeout: -1 is not a time limit: give seconds above 0"),
    (["run", "--timeout", "abc"], "argument --timeout: 'abc' is not a number of seconds"),
    (["grade", "x", "--jobs", "0"], "argument --jobs: 0: give at least 1"),
    (["random-cases", "OUT", "--count", "0"], "argument --count: 0: give at least 1"),
    (["run", "--backend", "reference", "--out", "README.md"], "--out README.md: is a file; give a folder to write to"),
    (["random-cases", "OUT", "--mesh", "nowhere.obj"], "--mesh nowhere.obj: no such file; give a Wavefront OBJ file"),
])  # fmt: skip
def test_a_bad_option_value_is_bad_input_before_any_work(tmp_path, args, message):
    args = [str(tmp_path / "o") if a == "OUT" else a for a in args]
    proc = _cli(*args)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr


def test_an_option_for_a_backend_that_does_not_run_is_said_to_be_ignored(tmp_path):
    proc = _cli("run", "--backend", "reference", "--case", "01_*", "--shaders", "/nonexistent", "--images", "x",
                "--out", str(tmp_path), "--quiet")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "--images ignored: no images backend runs" in proc.stderr
    assert "--shaders ignored: no gl backend runs" in proc.stderr
    # a port engineer's hung render ran on under --timeout 5: a port's constructor that takes none is told
    (tmp_path / "port.py").write_text(PORT)
    proc = _cli("run", "--backend", f"{tmp_path / 'port.py'}:Port", "--backend", "reference", "--case", "01_*",
                "--timeout", "5", "--out", str(tmp_path / "t"), "--quiet")  # fmt: skip
    assert proc.stderr.count("--timeout ignored") == 1 and ("--timeout ignored by the port backend: its constructor "
                                                           "takes no timeout, so its renders are not bounded") in proc.stderr
    proc = _cli("run", "--backend", f"{tmp_path / 'port.py'}:Port", "--case", "01_*", "--timeout", "20", "--out",
                str(tmp_path / "u"), "--quiet")  # fmt: skip
    assert "--timeout ignored" in proc.stderr  # the default's value, given: told too (a diff review)


@pytest.mark.parametrize("content, message", [
    ("[]", "not a results file (the top level is a JSON list"),
    ("{}", 'not a results file (no "schema" field'),
    ('{"schema": "conformance-results/1", "records": {}}', '"records" must be a list of records, not dict'),
    (('{"schema": "conformance-results/1", "records": [{"case": "a", "backend": "b", "expectation": "mesh", '
      '"status": "weird"}]}'), "records[0].status is 'weird'; expected one of passed, failed, error, skipped"),
    (('{"schema": "conformance-results/1", "records": [{"case": "a", "backend": "b", "expectation": "mesh", '
      '"status": "passed", "metrics": {"ssim": "x"}}]}'), "records[0].metrics.ssim must be a number or null, not 'x'"),
])  # fmt: skip
def test_report_names_what_is_wrong_with_a_results_file(tmp_path, content, message):
    (tmp_path / "results.json").write_text(content)
    proc = _cli("report", str(tmp_path / "results.json"))
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr


def test_an_unexplained_failure_of_a_mesh_case_is_a_result(tmp_path):
    """A reviewer's slightly wrong shaders on the torus crashed `conformance run` (no results.json, no report): the
    ray-caster check asked a mesh from a file for its analytic surface."""
    (tmp_path / "port.py").write_text(PORT)
    proc = _cli("run", "--backend", f"{tmp_path / 'port.py'}:OffPort", "--case", "16_*", "--out", str(tmp_path / "o"),
                "--quiet")  # fmt: skip
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    (record,) = json.loads((tmp_path / "o" / "results.json").read_text())["records"]
    assert record["status"] == "failed" and (tmp_path / "o" / "index.html").exists()


def test_run_names_the_likely_mistake_of_a_failed_render(tmp_path):
    """README: the report shows the likely mistake. A reviewer's port got only numbers from `conformance run`."""
    import json

    (tmp_path / "port.py").write_text(PORT)
    proc = _cli("run", "--backend", f"{tmp_path / 'port.py'}:BlinnPort", "--case", "05_*", "--out", str(tmp_path / "o"),
                "--quiet")  # fmt: skip
    assert proc.returncode == 1
    (record,) = json.loads((tmp_path / "o" / "results.json").read_text())["records"]
    assert [m["id"] for m in record["diagnosis"]["mistakes"]] == ["blinn-phong"]


def test_run_tells_a_port_whose_object_is_drawn_elsewhere_to_place_its_vertices(tmp_path):
    """Pixels outside the object's outline show it: the projection, not the lighting, is what differs."""
    import json

    (tmp_path / "port.py").write_text(PORT)
    _cli("run", "--backend", f"{tmp_path / 'port.py'}:NarrowFovPort", "--case", "05_*", "--out", str(tmp_path / "o"),
         "--quiet")  # fmt: skip
    (record,) = json.loads((tmp_path / "o" / "results.json").read_text())["records"]
    (mistake,) = record["diagnosis"]["mistakes"]
    assert mistake["id"] == "outline" and mistake["fix"].startswith("place the vertices as OpenGL does")


def test_run_drops_the_mistakes_a_passing_case_rules_out(tmp_path):
    """A port engineer's directional light taken the wrong way was told "the diffuse term is missing, or ..." on the
    directional plane, though the point-light cases, which a missing diffuse term fails, passed. On that plane the
    direction taken for a position (normalize(light_dir - p)) also points into it: the same image, named with it."""
    import json

    (tmp_path / "port.py").write_text(PORT)
    _cli("run", "--backend", f"{tmp_path / 'port.py'}:DirSignPort", "--case", "02_*", "--case", "03_*", "--out",
         str(tmp_path / "o"), "--quiet")  # fmt: skip
    records = {r["case"]: r for r in json.loads((tmp_path / "o" / "results.json").read_text())["records"]}
    assert records["03_diffuse_point_plane"]["status"] == "passed"
    directional = records["02_diffuse_directional_plane"]["diagnosis"]
    named = [m["id"] for m in directional["mistakes"]]
    assert named[0] == "light-direction-sign" and set(named) <= {"light-direction-sign", "light-direction-as-position"}, named
    assert "missing-diffuse" in directional["ruled_out"] and "missing-diffuse" not in directional["sentence"]


def test_a_port_whose_constructor_raises_key_error_is_named(tmp_path):
    """A diff reviewer's: a constructor's KeyError was taken for an unknown backend's (no name, exit 2)."""
    (tmp_path / "port.py").write_text(PORT)
    proc = _cli("run", "--backend", f"{tmp_path / 'port.py'}:NoDevice", "--case", "05_*", "--out", str(tmp_path / "o"))
    assert proc.returncode == 1 and "NoDevice cannot be made: KeyError: 'MYPORT_DEVICE_XYZ'" in proc.stderr


def test_a_port_may_not_take_a_built_in_backends_name(tmp_path):
    """A port engineer's class called itself gl: its records read gl/mesh, as the lab's shaders' do."""
    (tmp_path / "port.py").write_text(PORT)
    proc = _cli("run", "--backend", f"{tmp_path / 'port.py'}:Impostor", "--case", "05_*", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "calls itself 'gl', a built-in backend's name: give it a name of its own" in proc.stderr


def test_run_tells_a_port_that_ignores_the_background(tmp_path):
    """A port engineer's port cleared to black: no case had another background, and then no cause was named."""
    import json

    (tmp_path / "port.py").write_text(PORT)
    _cli("run", "--backend", f"{tmp_path / 'port.py'}:BlackBackgroundPort", "--case", "22_*", "--out",
         str(tmp_path / "o"), "--quiet")  # fmt: skip
    (record,) = json.loads((tmp_path / "o" / "results.json").read_text())["records"]
    (mistake,) = record["diagnosis"]["mistakes"]
    assert mistake["id"] == "background" and "shows (0, 0, 0), where the case's background is (0.25, 0.3, 0.35)" in (
        mistake["description"])
    # a background that is right but for its rounding is not told to be another colour (a case reviewer's float16)
    _cli("run", "--backend", f"{tmp_path / 'port.py'}:HalfFloatPort", "--case", "22_*", "--out",
         str(tmp_path / "h"), "--quiet")  # fmt: skip
    (record,) = json.loads((tmp_path / "h" / "results.json").read_text())["records"]
    assert [m["id"] for m in record["diagnosis"]["mistakes"]] == ["output-precision"], record["diagnosis"]
    assert "shows the background (0.25, 0.3, 0.35) off by" in record["diagnosis"]["mistakes"][0]["description"]


def test_a_port_outside_python_is_judged_on_the_images_it_renders_from_an_export(tmp_path):
    """SPEC §1's images backend: export, render (here: the float32 reference, written bottom row first as a GL
    read-back), judge. A missing image and a case changed since the export are errors, not passes."""
    import json

    import numpy as np

    from conformance.cases import load_cases
    from conformance.export import read_pfm, write_pfm
    from reference_impl.expectation import mesh_expectation

    export = tmp_path / "export"
    assert _cli("export", "--out", str(export), "--case", "05_*", "--case", "13_*").returncode == 0
    described = json.loads((export / "13_texture_modulation" / "case.json").read_text())
    assert described["texture"]["file"] == "texture.pfm" and (export / "13_texture_modulation" / "mesh.obj").is_file()
    texels = next(c for c in load_cases(ROOT / "cases", ["13_*"])).scene.texture.texels
    np.testing.assert_array_equal(read_pfm(export / "13_texture_modulation" / "texture.pfm")[::-1],
                                  texels.astype(np.float32))  # texel row 0 (v = 0) first in the file
    (case,) = load_cases(ROOT / "cases", ["05_*"])
    write_pfm(export / "renders" / f"{case.name}.pfm", mesh_expectation(case.scene, dtype=np.float32).image)
    proc = _cli("run", "--backend", "images", "--images", str(export), "--case", "05_*", "--case", "13_*",
                "--out", str(tmp_path / "o"), "--quiet")  # fmt: skip
    records = {r["case"]: r for r in json.loads((tmp_path / "o" / "results.json").read_text())["records"]}
    assert records["05_sphere_phong"]["status"] == "passed"
    assert records["13_texture_modulation"]["status"] == "error" and "rendered nothing" in records["13_texture_modulation"]["reason"]
    assert proc.returncode == 1
    manifest = json.loads((export / "manifest.json").read_text())
    manifest["cases"]["05_sphere_phong"]["hash"] = "0123456789abcdef"  # exported from another version
    (export / "manifest.json").write_text(json.dumps(manifest))
    _cli("run", "--backend", "images", "--images", str(export), "--case", "05_*", "--out", str(tmp_path / "p"), "--quiet")
    (stale,) = json.loads((tmp_path / "p" / "results.json").read_text())["records"]
    assert stale["status"] == "error" and "export again" in stale["reason"]


def test_the_images_backend_refuses_what_it_cannot_judge_truly(tmp_path):
    """A reviewer's export route: a render left from before a re-export of a changed case was judged as current;
    a PNG, a grey or scale-0 PFM, and two renders of one case need saying so."""
    import json
    import os
    from dataclasses import replace

    import numpy as np

    from conformance.backends.base import BackendError, BackendSkip
    from conformance.backends.images import ImagesBackend
    from conformance.cases import load_cases
    from conformance.export import export_cases, write_pfm

    (case,) = load_cases(ROOT / "cases", ["05_*"])
    renders = tmp_path / "renders"
    export_cases([case], tmp_path)
    write_pfm(renders / f"{case.name}.pfm", np.zeros((256, 256, 3), np.float32))
    exported = json.loads((tmp_path / "manifest.json").read_text())["cases"][case.name]["exported"]
    os.utime(renders / f"{case.name}.pfm", (exported, exported))  # rendered right after the export
    export_cases([case], tmp_path)  # the same version again: the render stays current
    backend = ImagesBackend(images=tmp_path)
    assert backend.availability().ok and backend.render(case, "mesh").image.shape == (256, 256, 3)
    changed = replace(case, hash="0123456789abcdef")
    export_cases([changed], tmp_path)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    manifest["cases"][case.name]["exported"] = exported + 60  # a minute after the render (beyond the 2 s of slack)
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    backend = ImagesBackend(images=tmp_path)
    assert backend.availability().ok

    def error(c=changed) -> str:
        with pytest.raises(BackendError) as info:
            backend.render(c, "mesh")
        return str(info.value)

    assert "was written before this version of 05_sphere_phong was exported, so it may be of an earlier" in error()
    np.save(renders / f"{case.name}.npy", np.zeros((256, 256, 3), np.float32))
    assert "both 05_sphere_phong.pfm and 05_sphere_phong.npy" in error()
    for suffix in (".pfm", ".npy"):
        (renders / f"{case.name}{suffix}").unlink()
    (renders / f"{case.name}.png").write_bytes(b"not looked at")
    assert "05_sphere_phong.png is there, but 8-bit images cannot hold the precision judged" in error()
    backend._manifest["cases"][case.name]["exported"] = exported  # renders written from here on are current
    for header, message in ((b"Pf\n256 256\n-1.0\n", "a grey PFM (Pf); write colour, PF"),
                            (b"PF\n256 256\n0\n", "a size and a non-zero scale are needed")):  # fmt: skip
        (renders / f"{case.name}.pfm").write_bytes(header + bytes(4 * 256 * 256 * 3))
        assert message in error()
    # A port-checker's: an EXR was "no image", and a grey, 8-bit or float16 .npy got messages without the file
    # (the grey one was told to render at the case's size, the float16 one failed 47 427 pixels unexplained).
    (renders / f"{case.name}.pfm").unlink()
    (renders / f"{case.name}.png").unlink()
    (renders / f"{case.name}.exr").write_bytes(b"not looked at")
    assert "05_sphere_phong.exr is there, but only .pfm and .npy are read" in error()
    (renders / f"{case.name}.exr").unlink()
    (renders / f"{case.name}.PFM").write_bytes(b"not looked at")  # a port reviewer's: told to write PFM
    assert "05_sphere_phong.PFM is there: name it in lower case, 05_sphere_phong.pfm" in error()
    (renders / f"{case.name}.PFM").unlink()
    npy = renders / f"{case.name}.npy"
    for array, message in ((np.zeros((256, 256), np.float32), "with no colour axis: give (H, W, 3)"),
                           (np.zeros((256, 256, 3), np.uint8), "an array of uint8"),
                           (np.zeros((256, 256, 3), np.float16), "float16, whose 11 significant bits"),
                           (np.zeros((256, 256, 2), np.float32), "2 channels: give 3 (RGB) or 4"),
                           (np.zeros((3, 256, 256), np.float32), "channels first: give (H, W, 3), channels last"),
                           (np.zeros((128, 256, 3), np.float32), "render at the case's width and height")):  # fmt: skip
        np.save(npy, array)
        said = error()
        assert said.startswith(f"{npy}: ") and message in said, said
    npy.unlink()
    nan = np.zeros((256, 256, 3), np.float32)
    nan[3, 1, 2] = np.nan  # a case reviewer's one NaN pixel was told without the file it is in
    write_pfm(renders / f"{case.name}.pfm", nan)
    assert error() == f"{renders / case.name}.pfm: NaN or infinite output at 1 pixels, first at (row 3, col 1)"
    with pytest.raises(BackendSkip, match="an export with --case leaves the others out"):
        backend.render(replace(case, name="99_other"), "mesh")


ODD_PORTS = '''
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from conformance.backends.base import Availability, Backend, Render


@dataclass
class Settings:  # dataclasses look the module up in sys.modules while it loads
    alpha: float = 0.0


class Rgba(Backend):
    """Fails every case, with an alpha channel."""

    name = "rgba"

    def availability(self):
        return Availability(True)

    def render(self, case, expectation):
        cam = case.scene.camera
        return Render(np.full((cam.height, cam.width, 4), Settings().alpha, np.float32))


class NeedsArg(Rgba):
    name = "needs-arg"

    def __init__(self, device):
        self.device = device


class Flaky(Rgba):
    name = "flaky"

    def availability(self):
        raise OSError("no such device")


class Wanders(Rgba):
    name = "wanders"

    def __init__(self):  # a renderer library loading its assets
        import os

        os.chdir(os.path.dirname(os.path.abspath(__file__)))
'''


def test_a_ports_odd_behaviour_never_costs_the_run(tmp_path):
    """A reviewer of the change: an RGBA image that fails crashed the diagnosis; a port module with a dataclass could
    not be loaded; a constructor or an availability() that raises gave a traceback."""
    import json

    (tmp_path / "ports.py").write_text(ODD_PORTS)
    port = f"{tmp_path / 'ports.py'}"
    proc = _cli("run", "--backend", f"{port}:Rgba", "--case", "05_*", "--out", str(tmp_path / "o"), "--quiet")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    (record,) = json.loads((tmp_path / "o" / "results.json").read_text())["records"]
    assert record["status"] == "failed"
    proc = _cli("run", "--backend", f"{port}:NeedsArg", "--case", "05_*", "--out", str(tmp_path / "p"), "--quiet")
    assert proc.returncode == 1 and f"backend {port}:NeedsArg cannot be made: TypeError" in proc.stderr
    proc = _cli("run", "--backend", f"{port}:Flaky", "--case", "05_*", "--out", str(tmp_path / "q"), "--quiet")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "the flaky backend raised OSError: no such device (in availability" in proc.stderr
    # a port reviewer's changed the working directory: the output went to /out, the summary naming ../out
    relative = os.path.relpath(tmp_path / "w", ROOT)
    proc = _cli("run", "--backend", f"{port}:Wanders", "--case", "05_*", "--out", relative, "--quiet")
    assert proc.returncode == 1 and (tmp_path / "w" / "results.json").is_file(), proc.stderr


def test_pfm_files_from_other_writers(tmp_path):
    import numpy as np

    from conformance.export import read_pfm

    pixels = np.arange(2 * 3 * 3, dtype="<f4").reshape(2, 3, 3)
    (tmp_path / "crlf.pfm").write_bytes(b"PF\r\n3 2\r\n-1.0\r\n" + pixels.tobytes())  # a header in text mode
    np.testing.assert_array_equal(read_pfm(tmp_path / "crlf.pfm"), pixels[::-1])
    (tmp_path / "long.pfm").write_bytes(b"PF\n3 2\n-1.0\n" + pixels.tobytes() + b"\0")
    with pytest.raises(ValueError, match="holds 73 bytes of pixels, its header says 3 x 2 x 3 float32"):
        read_pfm(tmp_path / "long.pfm")
    (tmp_path / "comment.pfm").write_bytes(b"PF\n# written by myport\n3 2\n-1.0\n" + pixels.tobytes())
    with pytest.raises(ValueError, match=r"its header holds a comment \(a line starting with #\), which PFM has not"):
        read_pfm(tmp_path / "comment.pfm")
    # a port engineer's byte order against the scale's sign was told "NaN output at 312 pixels", blaming the render
    colours = np.linspace(0.05, 0.95, 18, dtype=np.float32).reshape(2, 3, 3)
    (tmp_path / "swapped.pfm").write_bytes(b"PF\n3 2\n-1.0\n" + colours.astype(">f4").tobytes())
    with pytest.raises(ValueError, match=r"read as big-endian, but its scale -1.0 says otherwise: write the scale as 1.0"):
        read_pfm(tmp_path / "swapped.pfm")
    (tmp_path / "big.pfm").write_bytes(b"PF\n3 2\n1.0\n" + colours.astype(">f4").tobytes())  # big-endian, said so
    np.testing.assert_array_equal(read_pfm(tmp_path / "big.pfm"), colours[::-1])


def test_a_zipped_submission_gets_a_row_that_says_to_unpack_it(tmp_path):
    """A teacher's batch with one student's .zip only told stderr: the summary said nothing of that student."""
    import csv
    import zipfile

    packed = tmp_path / "carol.zip"
    with zipfile.ZipFile(packed, "w") as z:
        z.write(ROOT / "shaders" / "reference" / "phong.vert", "phong.vert")
    (tmp_path / "README.txt").write_text("a stray file a glob caught\n")
    (tmp_path / "phong.frag").write_text("void main() {}\n")  # a teacher reviewer's lone file and typo had no row
    (tmp_path / "alice").symlink_to(ROOT / "shaders" / "reference")  # and alice -> reference was named reference
    proc = _cli("grade", str(ROOT / "shaders" / "reference"), str(packed), str(tmp_path / "README.txt"),
                str(tmp_path / "phong.frag"), str(tmp_path / "kovacs-typo"), str(tmp_path / "alice"),
                "--case", "01_*", "--out", str(tmp_path / "out"), "--jobs", "1")  # fmt: skip
    rows = {r["submission"]: r for r in csv.DictReader((tmp_path / "out" / "summary.csv").open())}
    assert set(rows) == {"reference", "alice", "carol.zip", "phong.frag", "kovacs-typo"}  # the README: stderr only
    assert rows["carol.zip"]["status"] == "error" and "unpack it (e.g. unzip carol.zip -d carol)" in rows["carol.zip"]["problem"]
    assert "is one shader file, not a folder: put the student's phong.vert" in rows["phong.frag"]["problem"]
    assert "kovacs-typo: no such file or folder (a typo in its name?)" in rows["kovacs-typo"]["problem"]
    assert rows["alice"]["score"] == rows["reference"]["score"]
    from conformance.grading.batch import path_problem

    (tmp_path / "bob").symlink_to(tmp_path / "gone")
    assert "bob is a symbolic link to " in path_problem(tmp_path / "bob") and "which does not exist" in path_problem(tmp_path / "bob")
    assert "carol.zip is an archive" in proc.stderr and "README.txt: not a folder" in proc.stderr
    assert proc.returncode == 1  # a submission could not be graded
    lone = _cli("grade", str(packed), "--case", "01_*", "--out", str(tmp_path / "out2"))  # only archives: rows still
    assert lone.returncode == 1 and "unpack it" in lone.stderr
    assert [r["submission"] for r in csv.DictReader((tmp_path / "out2" / "summary.csv").open())] == ["carol.zip"]
    from conformance.grading.batch import archive_problem

    (tmp_path / "dave.tar.gz").write_bytes(b"")
    assert "mkdir dave && tar -xf dave.tar.gz -C dave" in archive_problem(tmp_path / "dave.tar.gz")
    assert archive_problem(tmp_path / "typo.zip") is None  # no such file: not called an archive


def test_a_render_judged_an_error_without_pixels_is_not_taken_for_a_ray_caster():
    """An error verdict that judged no pixel (a non-finite tolerance) has no failing pixels to compare: the
    ray-caster check says nothing rather than crash the run."""
    from conformance.cases import load_case
    from conformance.cli import _ray_cast
    from conformance.judge import Verdict
    from reference_impl.expectation import analytic_expectation

    case = load_case(ROOT / "cases" / "02_diffuse_directional_plane.toml")
    assert _ray_cast(case, analytic_expectation(case.scene).image, Verdict("error", "the tolerance is not finite")) == []


def test_run_tells_an_admissible_way_it_judges_strictly(tmp_path):
    """A case reviewer's port normalised the normal per vertex too, which grading admits: run failed case 12 on
    20 938 pixels and said nothing of why."""
    import json

    _cli("run", "--backend", "gl", "--shaders", str(ROOT / "shaders" / "admissible" / "vertex-normalized"), "--case",
         "12_*", "--out", str(tmp_path / "o"), "--quiet")  # fmt: skip
    (record,) = json.loads((tmp_path / "o" / "results.json").read_text())["records"]
    if record["status"] == "skipped":
        pytest.skip(record["reason"])
    (mistake,) = record["diagnosis"]["mistakes"]
    assert mistake["id"] == "vertex-normalized" and "conformance grade accepts it" in mistake["fix"]


def test_run_tells_an_admissible_way_whose_rounding_is_wider(tmp_path):
    """A case reviewer's run of shaders/admissible/flat-normal-from-derivatives failed flat cases by a few times the
    lab's tolerance (2850 pixels of a fine sphere), one of them told a coverage gap in the error model to report."""
    import json

    _cli("run", "--backend", "gl", "--shaders", str(ROOT / "shaders" / "admissible" / "flat-normal-from-derivatives"),
         "--case", "07_*", "--out", str(tmp_path / "o"), "--quiet")  # fmt: skip
    (record,) = json.loads((tmp_path / "o" / "results.json").read_text())["records"]
    if record["status"] == "skipped":
        pytest.skip(record["reason"])
    assert record["status"] == "failed"  # run judges the lab's one formula, strictly
    (mistake,) = record["diagnosis"]["mistakes"]
    assert mistake["id"] == "flat-normal-from-derivatives" and "within the wider rounding" in mistake["description"]


def test_an_export_of_other_cases_says_which_folder_to_run_with(tmp_path):
    """A case reviewer exported their own cases and ran the images backend without --cases: every shipped case was
    skipped as "not in the export", with no word of the folder the export holds."""
    import json
    import shutil

    mine = tmp_path / "mine"
    mine.mkdir()
    shutil.copy(ROOT / "cases" / "05_sphere_phong.toml", mine / "my_sphere.toml")
    proc = _cli("export", "--out", str(tmp_path / "exp"), "--cases", str(mine))
    assert f"--images {tmp_path / 'exp'} --cases {mine}" in proc.stdout, proc.stdout
    _cli("run", "--backend", "images", "--images", str(tmp_path / "exp"), "--case", "05_*", "--out",
         str(tmp_path / "o"), "--quiet")  # fmt: skip
    (record,) = json.loads((tmp_path / "o" / "results.json").read_text())["records"]
    assert record["status"] == "skipped" and f"it holds the cases of {mine.resolve()}; run with --cases" in record["reason"]


def test_catches_says_which_known_mistakes_each_case_catches(tmp_path):
    """A case author's check: a case reviewer's exponent of 1e5 let Blinn-Phong pass, and nothing said the case
    could not tell it. Case 09 is the one plane that catches a missing ndl > 0 guard, case 11 catches Blinn-Phong
    (SPEC §4); neither catches the other's."""
    out = tmp_path / "catches.json"
    proc = _cli("catches", "--case", "09_*", "--case", "11_*", "--json", str(out), "--quiet")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    found = json.loads(out.read_text())["cases"]
    guard, blinn = found["09_light_behind_grazing_even"], found["11_high_exponent_sphere"]
    assert "no-ndl-guard" in guard["caught"] and "blinn-phong" in guard["missed"]
    assert "blinn-phong" in blinn["caught"] and "no-ndl-guard" in blinn["missed"]
    line = next(s for s in proc.stdout.splitlines() if s.startswith("11_high_exponent_sphere"))
    assert "no other case here:" in line and "blinn-phong" in line.split("no other case here:")[1]
    assert "misses:" in proc.stdout and "caught by no case here" in proc.stdout
    bad = _cli("catches", "--cases", str(tmp_path / "none"))
    assert bad.returncode == 2 and "--cases" in bad.stderr
