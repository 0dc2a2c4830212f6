"""The `mitsuba` backend: the lab's model as a Mitsuba 3 integrator, judged against the reference.

A ray tracer (Embree, Dr.Jit) instead of a rasteriser (GLSL): where it and the
reference agree on every case, the reference is confirmed by an independent
implementation. Everything that needs Mitsuba skips, with the reason, where it cannot
be imported or started.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conformance.backends import mitsuba as mb
from conformance.cases import load_case, load_cases
from conformance.judge import cannot_judge, judge
from reference_impl import geometry
from reference_impl import texture as tex
from reference_impl.expectation import analytic_expectation, has_analytic, mesh_expectation
from reference_impl.scene import Texture

ROOT = Path(__file__).resolve().parents[2]
CASES = {c.name: c for c in load_cases(ROOT / "cases")}
PAIRS = [
    (name, kind)
    for name, c in CASES.items()
    for kind in ("mesh", "analytic")
    if kind == "mesh" or has_analytic(c.scene)
]
# One of each kind of work, for the slow scalar fallback (~0.5 s a frame, two frames a render).
SCALAR_PAIRS = [
    ("05_sphere_phong", "mesh"), ("06_sphere_gouraud", "mesh"), ("07_sphere_flat", "mesh"),
    ("12_nonuniform_scale", "analytic"), ("13_texture_modulation", "mesh"), ("16_mesh_torus_flat", "mesh"),
    ("13_texture_modulation", "analytic"),
]  # fmt: skip

needs_mitsuba = pytest.mark.skipif(importlib.util.find_spec("mitsuba") is None, reason="mitsuba is not installed")
_EXPECTATIONS: dict = {}


def expected(case, kind):
    key = (case.name, kind, case.hash)
    if key not in _EXPECTATIONS:
        _EXPECTATIONS[key] = (mesh_expectation if kind == "mesh" else analytic_expectation)(case.scene)
    return _EXPECTATIONS[key]


def _backend(**options) -> mb.MitsubaBackend:
    backend = mb.MitsubaBackend(**options)
    availability = backend.availability()
    if not availability.ok:
        pytest.skip(f"mitsuba backend unavailable: {availability.reason}")
    return backend


@pytest.fixture(scope="module")
def auto():
    """The backend as `conformance run` makes it: llvm_ad_rgb where LLVM is usable."""
    return _backend()


@pytest.fixture(scope="module")
def scalar():
    return _backend(variant="scalar_rgb")


def _verdict(backend, case, kind):
    render = backend.render(case, kind)
    verdict = judge(render.image, expected(case, kind), case.masked_share_cap, case.extra_tolerance)
    return render, verdict


# --------------------------------------------------------------------------------------
# Every shipped case, both expectations
# --------------------------------------------------------------------------------------
@needs_mitsuba
@pytest.mark.parametrize("name,kind", PAIRS, ids=[f"{n}-{k}" for n, k in PAIRS])
def test_every_case_conforms(auto, name, kind):
    render, verdict = _verdict(auto, CASES[name], kind)
    assert verdict.status == "passed", verdict.summary()
    assert set(render.seconds) == {"scene_build", "first_render", "render"}
    assert render.info["repeat_identical"], "a second render of the same scene gave another image"
    assert render.image.shape == (CASES[name].scene.camera.height, CASES[name].scene.camera.width, 3)
    assert render.image.dtype == np.float32


@needs_mitsuba
@pytest.mark.parametrize("name,kind", SCALAR_PAIRS, ids=[f"{n}-{k}" for n, k in SCALAR_PAIRS])
def test_scalar_fallback_conforms(scalar, name, kind):
    """The fallback used where no LLVM >= 17 exists, forced; Mitsuba switches variants in-process."""
    assert scalar.variant == "scalar_rgb"
    env = scalar.environment()
    assert env["threads"] == 1 and env["variant"] == "scalar_rgb" and "not used" in env["llvm"]
    _, verdict = _verdict(scalar, CASES[name], kind)
    assert verdict.status == "passed", verdict.summary()


@needs_mitsuba
def test_environment_variable_forces_scalar(monkeypatch):
    monkeypatch.setenv(mb.VARIANT_ENV, "scalar_rgb")
    backend = _backend()
    assert backend.variant == "scalar_rgb"
    assert backend.environment()["variant_source"] == f"{mb.VARIANT_ENV}=scalar_rgb"


def test_unknown_variant_is_unavailable_with_the_fix():
    availability = mb.MitsubaBackend(variant="cuda_ad_rgb").availability()
    assert not availability.ok and availability.fatal and "llvm_ad_rgb or scalar_rgb" in availability.reason


def test_a_backend_is_made_with_the_command_line_options_it_takes():
    from conformance.backends.base import create_backend

    backend = create_backend("mitsuba", shaders="x", gl_renderer="any", variant="scalar_rgb")  # what the CLI passes
    assert isinstance(backend, mb.MitsubaBackend) and backend._requested == "scalar_rgb"


# --------------------------------------------------------------------------------------
# A pixel computed by hand; the texture's orientation
# --------------------------------------------------------------------------------------
# The plane y = 0 seen from straight above: eye (0, 2, 0), an odd image so that the
# centre pixel's ray goes straight down and hits p = (0, 0, 0) with n = (0, 1, 0).
# Directional light travelling along d = (0, -1, -1): l = -d/|d| = (0, 1, 1)/sqrt(2).
#   ambient  = La*Ka = 0.2 * (1, 0.5, 0.25)                         = (0.2, 0.1, 0.05)
#   ndl      = l.n = 1/sqrt(2);  diffuse = ndl * Ld*Kd = 0.70710678 * (0.4, 0.6, 0.8)
#                                                                    = (0.28284271, 0.42426407, 0.56568542)
#   r        = 2 ndl n - l = (0, 1, -1)/sqrt(2);  e = (c - p)/|c - p| = (0, 1, 0)
#   e.r      = 1/sqrt(2);  si = (1/sqrt(2))^2 = 0.5;  specular = 0.5 * Ls*Ks = 0.5 * 0.3 = 0.15
#   colour   = (0.63284271, 0.67426407, 0.76568542)
HAND_PIXEL = (0.2 + 0.5**0.5 * 0.4 + 0.15, 0.1 + 0.5**0.5 * 0.6 + 0.15, 0.05 + 0.5**0.5 * 0.8 + 0.15)
HAND_LIGHT = {"light_direction": [0.0, -1.0, -1.0], "La": [0.2] * 3, "Ld": [1.0] * 3, "Ls": [1.0] * 3,
              "Ka": [1.0, 0.5, 0.25], "Kd": [0.4, 0.6, 0.8], "Ks": [0.3] * 3, "specular_power": 2.0}  # fmt: skip
HAND_XML = """<scene version="3.0.0">
  <integrator type="lab_phong">
    <vector name="light_direction" x="0" y="-1" z="-1"/>
    <rgb name="La" value="0.2"/> <rgb name="Ld" value="1"/> <rgb name="Ls" value="1"/>
    <rgb name="Ka" value="1, 0.5, 0.25"/> <rgb name="Kd" value="0.4, 0.6, 0.8"/> <rgb name="Ks" value="0.3"/>
    <float name="specular_power" value="2"/>
  </integrator>
  <sensor type="perspective">
    <float name="fov" value="60"/> <string name="fov_axis" value="y"/>
    <transform name="to_world"><lookat origin="0, 2, 0" target="0, 0, 0" up="0, 0, -1"/></transform>
    <sampler type="stratified"><integer name="sample_count" value="1"/><boolean name="jitter" value="false"/></sampler>
    <film type="hdrfilm"><integer name="width" value="33"/><integer name="height" value="33"/>
      <string name="pixel_format" value="rgba"/><rfilter type="box"/></film>
  </sensor>
  <shape type="rectangle">
    <transform name="to_world"><rotate x="1" angle="-90"/><scale value="2"/></transform>
  </shape>
</scene>"""


@needs_mitsuba
def test_hand_checked_pixel_from_a_users_scene_dict_and_xml(auto):
    """A user's own scene (dict and XML, no eye given: taken from the sensor) shows the hand-computed colour."""
    mi, _ = auto._activate()
    sensor = mb.sensor_dict(CASES["01_ambient_only"].scene.camera)
    sensor.update(fov=60.0, to_world=mi.ScalarTransform4f().look_at(origin=[0, 2, 0], target=[0, 0, 0], up=[0, 0, -1]))
    sensor["film"].update(width=33, height=33)
    scene = mi.load_dict({
        "type": "scene",
        "integrator": {"type": "lab_phong", **HAND_LIGHT},
        "sensor": sensor,
        "plane": {"type": "rectangle", "to_world": mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale(2)},
    })  # fmt: skip
    from_dict = np.array(mi.render(scene))
    from_xml = np.array(mi.render(mi.load_string(HAND_XML)))
    for image in (from_dict, from_xml):
        assert image.shape == (33, 33, 4)
        np.testing.assert_allclose(image[16, 16, :3], HAND_PIXEL, rtol=0, atol=2e-6)
        assert image[16, 16, 3] == 1.0
        # Every pixel of a plane under a directional light sees the same l and n: only e varies,
        # so the ambient + diffuse part is the same everywhere and the specular never exceeds 0.3.
        assert np.all(image[..., :3] >= np.array(HAND_PIXEL) - 0.15 - 1e-6)


@needs_mitsuba
def test_integrator_parameters_update_through_traverse(auto):
    """mi.traverse(integrator): a new La changes the ambient term and, on LLVM, compiles nothing new."""
    mi, dr = auto._activate()
    scene = mi.load_string(HAND_XML)
    mi.render(scene)
    params = mi.traverse(scene.integrator())
    params["La"] = mi.Color3f(0.6, 0.6, 0.6)  # ambient = La * Ka grows by 0.4 * (1, 0.5, 0.25)
    params.update()
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        dr.kernel_history()
        image = np.array(mi.render(scene))
        compiled = [k for k in dr.kernel_history() if "hash" in k and not k.get("cache_hit")]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    np.testing.assert_allclose(image[16, 16, :3], np.add(HAND_PIXEL, [0.4, 0.2, 0.1]), rtol=0, atol=2e-6)
    assert not compiled or auto.variant != "llvm_ad_rgb", "a parameter update compiled a new kernel"


@needs_mitsuba
@pytest.mark.parametrize("kind", ["mesh", "analytic"])
@pytest.mark.parametrize("backend_name", ["auto", "scalar"])
def test_uv_origin_is_the_first_texel_row(request, backend_name, kind):
    """uv (0, 0) is texels[0, 0] (row 0 of the array), u along columns, v along rows: known answer."""
    backend = request.getfixturevalue(backend_name)
    texels = np.array([[[1, 0, 0], [0, 1, 0]], [[0, 0, 1], [1, 1, 1]]], dtype=np.float64)  # red green / blue white
    case = _variant_case(
        CASES["01_ambient_only"], "uv-origin", texture=Texture(texels, "nearest", "clamp"), shading="phong",
        camera={"eye": np.array([0.0, 3.0, 0.0]), "up": np.array([0.0, 0.0, -1.0]), "width": 32, "height": 32},
        world=np.eye(4), material={"Ka": np.ones(3), "Kd": np.zeros(3), "Ks": np.zeros(3)},
        light={"La": np.ones(3)}, surface={"size": (2.0, 2.0)},
    )  # fmt: skip
    # Seen from above with up = -z: image right is +x (u), image top is -z (v = 0).
    image = backend.render(case, kind).image
    np.testing.assert_array_equal(image[12, 12], [1, 0, 0])  # u, v < 1/2: texels[0, 0]
    np.testing.assert_array_equal(image[12, 19], [0, 1, 0])  # u > 1/2: texels[0, 1]
    np.testing.assert_array_equal(image[19, 12], [0, 0, 1])  # v > 1/2: texels[1, 0]
    np.testing.assert_array_equal(image[19, 19], [1, 1, 1])
    assert judge(image, expected(case, kind)).status == "passed"


@needs_mitsuba
@pytest.mark.parametrize("filt,wrap", [("linear", "repeat"), ("nearest", "clamp"), ("linear", "clamp")])
@pytest.mark.parametrize("kind", ["mesh", "analytic"])
def test_textured_sphere_seam_and_poles(auto, filt, wrap, kind):
    """A checker on the sphere (not in the shipped cases): Mitsuba's sphere uv, mapped, is the lab's uv."""
    texels = tex.checker((8, 4), [[0.9, 0.7, 0.2], [0.2, 0.4, 0.9]], 1)
    case = _variant_case(
        CASES["12_nonuniform_scale"], f"checker-{filt}-{wrap}", texture=Texture(texels, filt, wrap),
        camera={"eye": np.array([2.2, 2.2, 1.4])},  # sees the seam (+x) and the north pole (+y)
    )  # fmt: skip
    _, verdict = _verdict(auto, case, kind)
    assert verdict.status == "passed", verdict.summary()


def _variant_case(
    case, tag, texture=None, shading=None, camera=None, world=None, material=None, light=None, surface=None
):
    """``case`` with some scene parameters replaced; ``tag`` names the variant (expectations are cached by it)."""
    s = case.scene
    scene = dataclasses.replace(
        s,
        texture=texture if texture is not None else s.texture,
        shading=shading or s.shading,
        camera=dataclasses.replace(s.camera, **(camera or {})),
        world=s.world if world is None else world,
        material=dataclasses.replace(s.material, **(material or {})),
        light=dataclasses.replace(s.light, **(light or {})),
        surface=dataclasses.replace(s.surface, **(surface or {})),
    )
    return dataclasses.replace(case, name=f"{case.name}-{tag}", scene=scene, hash=f"{case.hash}-{tag}")


STRESS_CASES = [load_case(p) for p in sorted((ROOT / "tests" / "backends" / "data").glob("*.toml"))]
STRESS_PAIRS = [(c, kind) for c in STRESS_CASES for kind in ("mesh", "analytic") if kind == "mesh" or has_analytic(c.scene)]


@needs_mitsuba
@pytest.mark.parametrize("case,kind", STRESS_PAIRS, ids=[f"{c.name}-{k}" for c, k in STRESS_PAIRS])
def test_cases_found_by_stress_runs_conform(auto, case, kind):
    """tests/backends/data: cases from stress runs that once failed somewhere (each file's description says where:
    gouraud_slivers, the vertex lighting weighted by Mesh.eval_attribute_3's barycentrics; small_sphere, the radius
    is the sphere plugin's own, not a scale of the instance; far_from_origin and floor_through_near_plane, the
    rounding of the positions themselves; far_outline, item 8b's band). A `mesh` render is judged as the harness
    judges Mitsuba: a ray may slip through at a shared edge (light_at_vertex's 128 triangles show one such crack),
    and the outline moves by the rounding of the world coordinates it is handed."""
    from reference_impl.expectation import ray_caster_expectation

    exp = expected(case, kind)
    if kind == "mesh":
        exp = ray_caster_expectation(case.scene, exp, auto.world_coordinates, auto.watertight)
    unjudgeable = cannot_judge(exp, case.masked_share_cap, case.extra_tolerance)
    # the harness skips it too (a squashed sphere's analytic outline is all of it); but one too loose to tell a
    # mistake (judge.SWAMPED_SHARE) must still bound the render: the error model's claim holds there too
    if unjudgeable and "its tolerance is above 1/64" not in unjudgeable:
        pytest.skip(unjudgeable)
    verdict = judge(auto.render(case, kind).image, exp, case.masked_share_cap, case.extra_tolerance)
    assert verdict.status == "passed", verdict.summary()


@needs_mitsuba
@pytest.mark.parametrize("backend_name", ["auto", "scalar"])
def test_gouraud_in_a_scene_of_two_meshes(request, backend_name):
    """Each hit takes the vertex lighting of the mesh it hit: the two meshes drawn together show what each
    shows alone."""
    backend = request.getfixturevalue(backend_name)
    mi, _ = backend._activate()
    case = CASES["06_sphere_gouraud"]
    small = dataclasses.replace(case.scene.camera, width=48, height=48)
    left, right = (dataclasses.replace(case.scene, camera=small, world=geometry.translation((dx, 0, 0)) @ case.scene.world)
                   for dx in (-1.1, 1.1))  # fmt: skip
    base = mb.scene_dict(dataclasses.replace(case, scene=left), "mesh")
    base.pop("lab_mesh")

    def render(*scenes):
        shapes = {f"mesh_{k}": mb.mesh_shape(s) for k, s in enumerate(scenes)}
        return np.array(mi.render(mi.load_dict({**base, **shapes})))

    both, alone = render(left, right), [render(s) for s in (left, right)]
    for image in alone:
        covered = image[..., 3] > 0
        assert covered.sum() > 100
        np.testing.assert_array_equal(both[covered], image[covered])


# --------------------------------------------------------------------------------------
# Mistakes are caught; what Mitsuba itself cannot do
# --------------------------------------------------------------------------------------
@needs_mitsuba
def test_normals_through_world_instead_of_inverse_transpose_fail(auto, monkeypatch):
    from reference_impl import geometry

    monkeypatch.setattr(geometry, "normal_matrix", lambda world: world)  # the classic mistake
    _, verdict = _verdict(auto, CASES["12_nonuniform_scale"], "mesh")
    assert verdict.status == "failed"


@needs_mitsuba
def test_mesh_render_is_not_the_analytic_sphere(auto):
    """The two expectations differ by the tessellation: a mesh judged against the ideal sphere fails."""
    case = CASES["05_sphere_phong"]
    image = auto.render(case, "mesh").image
    assert judge(image, expected(case, "analytic")).status == "failed"


@needs_mitsuba
def test_plain_sphere_plugin_cannot_be_an_ellipsoid(auto):
    """Why the analytic sphere goes through an instance: 'sphere' keeps only centre and radius."""
    mi, _ = auto._activate()
    case = CASES["12_nonuniform_scale"]
    d = mb.scene_dict(case, "analytic")
    instance = d.pop("lab_sphere")
    d.pop("lab_sphere_group")
    d["plain"] = {"type": "sphere", "to_world": instance["to_world"]}
    level = mi.log_level()
    mi.set_log_level(mi.LogLevel.Error)  # it warns: "shouldn't contain non-uniform scaling"
    try:
        scene = mi.load_dict(d)
    finally:
        mi.set_log_level(level)
    image = np.array(mi.render(scene))[..., :3]
    assert judge(image, expected(case, "analytic")).status == "failed"


@needs_mitsuba
def test_vertex_normals_are_uploaded_unnormalised(auto):
    """Under non-uniform scale the lab interpolates worldIT * n unnormalised: Mitsuba must not renormalise."""
    mi, _ = auto._activate()
    from reference_impl.expectation import drawn_mesh
    from reference_impl.geometry import normal_matrix

    scene = CASES["12_nonuniform_scale"].scene
    shape = mb.mesh_shape(scene)
    uploaded = np.array(mi.traverse(shape)["vertex_normals"]).reshape(-1, 3)
    wanted = drawn_mesh(scene).normals @ normal_matrix(scene.world)[:3, :3].T
    np.testing.assert_allclose(uploaded, wanted, rtol=1e-6, atol=1e-7)
    assert np.ptp(np.linalg.norm(uploaded, axis=1)) > 0.5


# --------------------------------------------------------------------------------------
# Speed: constants do not recompile kernels
# --------------------------------------------------------------------------------------
@needs_mitsuba
def test_new_constants_reuse_the_kernel(auto):
    if auto.variant != "llvm_ad_rgb":
        pytest.skip("kernels are compiled only on the LLVM variant")
    _, dr = auto._activate()
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        hashes = []
        # Two point-light Phong meshes with other light, material, camera and geometry.
        for name in ("03_diffuse_point_plane", "04_specular_plane", "10_light_behind_sphere"):
            dr.kernel_history()  # clears it
            auto.render(CASES[name], "mesh")
            hashes.append({k["hash"] for k in dr.kernel_history() if "hash" in k and k.get("operation_count", 0) > 200})
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert hashes[1] and hashes[1] == hashes[2], "a new case compiled a new rendering kernel"


# --------------------------------------------------------------------------------------
# Variant selection never aborts the process
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "path,major",
    [("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1", 19), ("/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1", 15),
     ("/usr/lib/x86_64-linux-gnu/libLLVM-14.0.6.so.1", 14), ("/usr/lib/llvm-18/lib/libLLVM.so.1", 18),
     ("/opt/homebrew/opt/llvm/lib/libLLVM.dylib", None)],
)  # fmt: skip
def test_llvm_version_from_the_file_name(path, major):
    assert mb._llvm_major(path) == major


@needs_mitsuba
@pytest.mark.parametrize("lib", ["libLLVM-15.so.1", "libLLVM-14.so.1"])
def test_an_unusable_llvm_is_refused_in_a_test_process(tmp_path, lib):
    """Dr.Jit aborts the process on LLVM 15/16 and refuses 14: the probe reports it, we survive."""
    path = f"/usr/lib/x86_64-linux-gnu/{lib}"
    if not os.path.exists(path):
        pytest.skip(f"{path} is not installed")
    result = mb.probe_llvm(path, cache=tmp_path)
    assert not result["ok"] and path in result["reason"]
    assert json.loads((tmp_path / "llvm-probe.json").read_text())  # cached for the next run


def test_a_probe_that_aborts_is_a_reason_not_a_crash(tmp_path, monkeypatch):
    """What Dr.Jit does on LLVM 15/16 when it compiles min/max ("LLVM ERROR: Cannot select"): abort()."""
    monkeypatch.setattr(mb, "_PROBE", "import os, sys; print('LLVM ERROR: Cannot select', file=sys.stderr); os.abort()")
    lib = tmp_path / "libLLVM-18.so"
    lib.write_bytes(b"")
    result = mb.probe_llvm(str(lib), cache=tmp_path)
    assert not result["ok"] and "exit -6" in result["reason"] and "Cannot select" in result["reason"]


def test_importing_the_backend_does_not_load_mitsuba():
    code = (
        "import sys; from conformance.backends.base import backend_names, create_backend; "
        "assert 'mitsuba' in backend_names(); create_backend('mitsuba'); "
        "assert 'mitsuba' not in sys.modules and 'drjit' not in sys.modules, 'Mitsuba was imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


@needs_mitsuba
def test_a_ray_tracer_outside_python_declares_what_it_is_to_the_images_backend(auto, tmp_path):
    """A port judged through its images can say that it is handed world coordinates and may crack (a stress
    review: only a Backend class could): Mitsuba's render of a sphere at x = 10 000, written as a port would."""
    from conformance.export import write_pfm

    data = ROOT / "tests" / "backends" / "data"
    export = tmp_path / "export"

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "conformance.cli", *args], cwd=ROOT, capture_output=True,
                              text=True, check=False)  # fmt: skip

    assert cli("export", "--cases", str(data), "--case", "far_outline", "--out", str(export)).returncode == 0
    write_pfm(export / "renders" / "far_outline.pfm", auto.render(load_case(data / "far_outline.toml"), "mesh").image)
    status = {}
    for flags in ((), ("--images-world-coordinates", "--images-cracks")):
        out = tmp_path / f"out{len(flags)}"
        cli("run", "--backend", "images", "--images", str(export), "--cases", str(data), "--case", "far_outline",
            "--out", str(out), "--quiet", *flags)  # fmt: skip
        (record,) = json.loads((out / "results.json").read_text())["records"]
        status[flags] = record["status"]
    assert status == {(): "failed", ("--images-world-coordinates", "--images-cracks"): "passed"}


@needs_mitsuba
def test_cli_run_records_variant_and_llvm(auto, tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "conformance.cli", "run", "--backend", "mitsuba", "--case", "07_*",
           "--case", "13_*", "--out", str(out), "--quiet"]  # fmt: skip
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    results = json.loads((out / "results.json").read_text())
    env = results["environment"]["mitsuba"]
    assert env["variant"] in ("llvm_ad_rgb", "scalar_rgb") and env["llvm"] and env["drjit"] and env["mitsuba"]
    records = [r for r in results["records"] if r["backend"] == "mitsuba"]
    assert {(r["case"][:2], r["expectation"], r["status"]) for r in records} == {
        ("07", "mesh", "passed"),
        ("07", "analytic", "passed"),
        ("13", "mesh", "passed"),
        ("13", "analytic", "passed"),
    }
    assert all({"scene_build", "first_render", "render"} <= set(r["seconds"]) for r in records)


@needs_mitsuba
@pytest.mark.parametrize("path", [ROOT / "tests" / "backends" / "data" / "ellipsoid_near_outline.toml",
                                  ROOT / "tests" / "backends" / "data" / "small_sphere.toml",
                                  ROOT / "cases" / "05_sphere_phong.toml", ROOT / "cases" / "12_nonuniform_scale.toml"],
                         ids=lambda p: p.stem)  # fmt: skip
def test_mitsubas_sphere_normals_stay_within_item_7d(auto, path):
    """Mitsuba's own shading normal at every pixel centre (an `aov` integrator) against the float64 cast: within
    EPS_DIR plus item 7d's bound. The bound before 7d's rewrite was exceeded 3x on the ellipsoid."""
    from reference_impl.analytic import intersect
    from reference_impl.tolerance import EPS_DIR

    case = load_case(path)
    mi, _ = auto._activate()
    scene = mb.scene_dict(case, "analytic")
    scene["integrator"] = {"type": "aov", "aovs": "nn:sh_normal"}
    normals = np.array(mi.render(mb._load_quietly(mi, scene), spp=1), dtype=np.float64).reshape(-1, 3)
    hits = intersect(case.scene)
    exact = hits.normal / np.linalg.norm(hits.normal, axis=1, keepdims=True)
    ratio = np.linalg.norm(normals[hits.pix] - exact, axis=1) / (EPS_DIR + hits.normal_error)
    assert ratio.max() <= 1, f"{np.count_nonzero(ratio > 1)} pixels beyond the bound, up to {ratio.max():.2f}x"
