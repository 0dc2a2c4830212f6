"""The harness's judgement of backends by what they are: a ray caster that is not watertight may see cracks,
one handed float32 world coordinates may move a far object's outline by their rounding."""

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from conformance.backends.base import Availability, Backend, Render
from conformance.cases import load_case, load_cases
from conformance.harness import run_cases
from conformance.judge import judge
from reference_impl.expectation import mesh_expectation, ray_caster_expectation, with_cracks
from reference_impl.tolerance import MASK_CODES

CASE = next(c for c in load_cases(Path(__file__).resolve().parents[1] / "cases") if c.name == "05_sphere_phong")
CASE = replace(CASE, scene=replace(CASE.scene, camera=replace(CASE.scene.camera, width=96, height=96)))


def _crack_pixel(exp) -> int:
    """A covered pixel next to an edge between two triangles, not masked for another reason."""
    alt = np.unique(exp.raster.alt_pix)
    return int(alt[exp.mask.reshape(-1)[alt] == 0][0])


def _image_with_a_crack(exp):
    image = exp.image.copy().reshape(-1, 3)
    image[_crack_pixel(exp)] = CASE.scene.background  # the ray slipped through
    return image.reshape(exp.image.shape)


def test_cracks_are_dont_care_only_next_to_edges_between_triangles():
    exp = mesh_expectation(CASE.scene)
    cracked = with_cracks(exp, CASE.scene.background)
    crack = np.flatnonzero(cracked.mask.reshape(-1) == MASK_CODES["crack"])
    assert len(crack) and set(crack) <= set(exp.raster.alt_pix.tolist())
    unchanged = cracked.mask.reshape(-1) != MASK_CODES["crack"]
    np.testing.assert_array_equal(cracked.mask.reshape(-1)[unchanged], exp.mask.reshape(-1)[unchanged])
    image = _image_with_a_crack(exp)
    assert judge(image, exp).status == "failed" and judge(image, cracked).status == "passed"


class _RayCaster(Backend):
    """Renders the reference's own image with one pixel seen through a crack."""

    name = "test-ray-caster"

    def availability(self):
        return Availability(True)

    def render(self, case, expectation):
        return Render(_image_with_a_crack(mesh_expectation(case.scene)))


class _Rasteriser(_RayCaster):
    name = "test-rasteriser"


def test_the_harness_allows_cracks_only_to_backends_that_are_not_watertight(tmp_path):
    caster, rasteriser = _RayCaster(), _Rasteriser()
    caster.watertight = False
    results = run_cases([CASE], [caster, rasteriser], tmp_path, quiet=True)
    status = {r["backend"]: r["status"] for r in results["records"]}
    assert status == {"test-ray-caster": "passed", "test-rasteriser": "failed"}
    assert "crack" in results["mask_reasons"]


FAR = load_case(Path(__file__).resolve().parent / "backends" / "data" / "far_outline.toml")
FAR = replace(FAR, scene=replace(FAR.scene, camera=replace(FAR.scene.camera, width=128, height=128)))


class _WorldCaster(Backend):
    """Renders the reference's image of a far sphere with one background pixel within item 8b's band covered."""

    name = "test-world-caster"

    def availability(self):
        return Availability(True)

    def render(self, case, expectation):
        narrow = mesh_expectation(case.scene)
        wide = ray_caster_expectation(case.scene, narrow, world_coordinates=True, watertight=True)
        outside = np.flatnonzero((wide.mask.reshape(-1) == MASK_CODES["silhouette"]) & ~narrow.coverage.reshape(-1)
                                 & (narrow.mask.reshape(-1) == 0))  # fmt: skip
        image = narrow.image.copy().reshape(-1, 3)
        image[outside[0]] = narrow.image.reshape(-1, 3)[np.flatnonzero(narrow.coverage.reshape(-1))[0]]
        return Render(image.reshape(narrow.image.shape))


class _CameraRelative(_WorldCaster):
    name = "test-camera-relative"


def test_the_harness_widens_the_outline_band_only_for_backends_in_world_coordinates(tmp_path):
    caster = _WorldCaster()
    caster.world_coordinates = True
    results = run_cases([FAR], [caster, _CameraRelative()], tmp_path, quiet=True)
    status = {r["backend"]: r["status"] for r in results["records"] if r["expectation"] == "mesh"}
    assert status == {"test-world-caster": "passed", "test-camera-relative": "failed"}


def test_cracks_do_not_count_against_the_masked_share_cap():
    cracked = with_cracks(mesh_expectation(CASE.scene), CASE.scene.background)
    n_crack = int(np.count_nonzero(cracked.mask == MASK_CODES["crack"]))
    strict = judge(cracked.image.copy(), replace(cracked, mask=np.where(cracked.mask == MASK_CODES["crack"], 2, cracked.mask)))
    verdict = judge(cracked.image.copy(), cracked)
    footprint = np.count_nonzero(cracked.coverage | (cracked.mask != 0))  # the object, masked pixels included
    assert n_crack > 0
    assert verdict.metrics["masked_share"] == pytest.approx(strict.metrics["masked_share"] - n_crack / footprint, rel=1e-12)
    assert "cracks not counted" in verdict.summary() and "cracks not counted" not in strict.summary()


def test_a_case_without_an_analytic_expectation_after_all_is_skipped_with_the_reason(tmp_path):
    """A near plane that cuts the sphere: every backend's analytic record is skipped, the mesh ones are judged."""
    from conformance.backends.reference import ReferenceBackend

    clipped = replace(CASE, scene=replace(CASE.scene, camera=replace(CASE.scene.camera, near=2.5)))
    records = run_cases([clipped], [ReferenceBackend()], tmp_path, quiet=True)["records"]
    by_kind = {r["expectation"]: r for r in records}
    assert by_kind["mesh"]["status"] == "passed"
    assert by_kind["analytic"]["status"] == "skipped" and "near plane cuts the visible sphere" in by_kind["analytic"]["reason"]


def test_a_case_that_cannot_tell_renders_apart_is_skipped_with_the_reason(tmp_path):
    """Nothing in view (the sphere beyond the far plane): no backend is judged on the mesh expectation (the analytic one is not available: the far plane cuts the sphere)."""
    from conformance.backends.reference import ReferenceBackend

    far = replace(CASE, name="far", scene=replace(CASE.scene, camera=replace(CASE.scene.camera, far=1.0)))
    records = {r["expectation"]: r for r in run_cases([far], [ReferenceBackend()], tmp_path, quiet=True)["records"]}
    assert records["mesh"]["status"] == records["analytic"]["status"] == "skipped"
    assert records["mesh"]["reason"] == ("the case tests nothing: no pixel of the object is judged (no pixel centre "
                                         "lies on it: it is out of view, beyond the near or far plane, smaller than "
                                         "a pixel, or between the pixel centres of an image one pixel high or wide). "
                                         "Fix the case: bring the object into view, between the near and far planes, "
                                         "large enough to cover pixels")  # fmt: skip


class _Port(Backend):
    """A port whose render returns what ``make(exact image)`` gives, or raises what it raises."""

    name = "test-port"
    expectations = ("mesh",)

    def __init__(self, make):
        self.make = make

    def availability(self):
        return Availability(True)

    def render(self, case, expectation):
        return Render(self.make(mesh_expectation(case.scene).image.astype(np.float32)))


def _broken(kind):
    def make(image):
        if kind == "raises":
            raise ZeroDivisionError("division by zero")
        if kind == "exits":  # a port reviewer's wrapped C library: the run ended silently with the port's status
            raise SystemExit(3)
        if kind == "masked":  # NumPy left the masked pixels out: passed, then a NaN in results.json ended the run
            return np.ma.masked_array(np.zeros_like(image), mask=np.ones(image.shape, bool))
        return {"list": image.tolist(), "uint8": (image * 255).astype(np.uint8)}[kind]
    return make


@pytest.mark.parametrize("kind, reason", [
    ("raises", "the test-port backend raised ZeroDivisionError: division by zero (in render, at test_harness.py:"),
    ("exits", "the test-port backend called sys.exit(3) (in render, at test_harness.py:"),
    ("masked", "the image is a numpy.ma.MaskedArray, whose masked pixels NumPy leaves out of the comparison"),
    ("list", "the image is list; a backend returns a float array (H, W, 3)"),
    ("uint8", ("the image is an array of uint8; a backend returns a float array (H, W, 3) of linear values in [0, 1], "
              "rendered in float (integers, 8-bit or 16-bit, cannot hold the precision judged, about 1e-6)")),
])  # fmt: skip
def test_a_port_that_breaks_makes_an_error_record_and_the_run_goes_on(tmp_path, kind, reason):
    """A reviewer's port: any exception, or an image of the wrong type, crashed the whole run (no report)."""
    results = run_cases([CASE, CASE], [_Port(_broken(kind))], tmp_path, quiet=True)
    assert [r["status"] for r in results["records"]] == ["error", "error"]
    assert results["records"][0]["reason"].startswith(reason)


class _Mutates(_Port):
    """A port reviewer's slip, ``ambient = case.scene.light.La; ambient *= Ka``: in place, on the scene every
    backend of the run is judged on (the lab's shaders then failed three cases they pass alone)."""

    def render(self, case, expectation):
        ambient = case.scene.light.La
        ambient *= case.scene.material.Ka
        return super().render(case, expectation)


def test_a_port_cannot_change_the_case_the_other_backends_are_judged_on(tmp_path):
    from conformance.backends.reference import ReferenceBackend
    from reference_impl.expectation import drawn_mesh

    records = run_cases([CASE], [_Mutates(lambda image: image), ReferenceBackend()], tmp_path, quiet=True)["records"]
    ported, reference = records[0], next(r for r in records if r["backend"] == "reference" and not r["informational"])
    assert ported["status"] == "error" and ported["reason"].endswith("read-only: copy one before changing it")
    assert reference["status"] == "passed"
    with pytest.raises(ValueError, match="read-only"):  # a port baking the world matrix into the cached mesh
        drawn_mesh(CASE.scene).positions[:] *= 2


class _ExitsOnClose(_Port):
    def close(self):  # a diff reviewer's: the run ended with exit 0, no summary, no report
        raise SystemExit(0)


def test_a_port_that_exits_when_closed_leaves_the_results_written(tmp_path):
    results = run_cases([CASE], [_ExitsOnClose(lambda image: image)], tmp_path, quiet=True)
    assert results["records"][0]["status"] == "passed" and (tmp_path / "results.json").is_file()
    assert results["environment"]["test-port"]["close"].startswith("the test-port backend called sys.exit(0) (in close")


class _Returns(_Port):
    """A port whose render returns ``make(exact image)`` itself, not necessarily a Render."""

    def render(self, case, expectation):
        return self.make(mesh_expectation(case.scene).image.astype(np.float32))


@pytest.mark.parametrize("make, reason", [
    (lambda image: image, ("the test-port backend's render returned numpy.ndarray, not a Render. Fix: return "
                           "conformance.backends.base.Render(image, seconds={'render': ...}, info={...})")),
    (lambda image: (image, {}), "the test-port backend's render returned tuple, not a Render"),
    (lambda image: Render(image, seconds=0.1), "Render.seconds is a float; it is a dict"),
    (lambda image: Render(image, seconds={"render": "fast"}), "Render.seconds maps each phase's name to its seconds"),
    (lambda image: Render(image, seconds={"render": np.float32("nan")}), "Render.seconds['render'] is nan; results"),
    (lambda image: Render(image, info={"fps": [float("inf")]}), "Render.info['fps'][0] is inf; results.json holds"),
    (lambda image: Render(image, info={"device": object()}), ("Render.info['device'] is a builtins.object; "
                                                              "results.json holds only JSON values")),
])  # fmt: skip
def test_a_render_that_is_not_a_render_is_an_error_and_the_run_goes_on(tmp_path, make, reason):
    """A port engineer's render returned the array itself: the whole run ended in a traceback, nothing written."""
    results = run_cases([CASE, CASE], [_Returns(make)], tmp_path, quiet=True)
    assert [r["status"] for r in results["records"]] == ["error", "error"]
    assert results["records"][0]["reason"].startswith(reason)
    assert (tmp_path / "results.json").exists()


def test_numpy_values_a_render_reports_are_written_as_json(tmp_path):
    """A GPU timer's float32 in seconds, an array in info: results.json could not be written."""
    make = lambda image: Render(image, seconds={"render": np.float32(0.25)}, info={"light": np.array([1.0, 2.0])})
    (record,) = run_cases([CASE], [_Returns(make)], tmp_path, quiet=True)["records"]
    assert record["status"] == "passed" and record["seconds"]["render"] == 0.25 and record["info"]["light"] == [1.0, 2.0]
    assert (tmp_path / "results.json").exists()


def test_an_rgba_image_is_judged_on_its_rgb(tmp_path):
    rgba = lambda image: np.concatenate([image, np.zeros(image.shape[:2] + (1,), np.float32)], axis=-1)
    results = run_cases([CASE], [_Port(rgba)], tmp_path, quiet=True)
    assert results["records"][0]["status"] == "passed"


def test_results_name_the_suite_version_and_commit():
    """A batch graded across commits could not be told apart (a reviewer's first run mixed three)."""
    import tomllib

    from conformance.results import base_environment

    release = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]["version"]
    suite = base_environment()["suite"]
    assert suite == release or suite.startswith(f"{release}+"), suite


def test_cracks_take_the_world_coordinates_band_and_can_leave_a_case_unjudgeable():
    """The two pixels a stress review's Mitsuba render showed as background, 0.03-0.06 px from an edge of its far,
    finely tessellated plane, are cracks once the band is item 8b's (0.38-0.41 px there); with them 97 % of the
    object is don't-care, and the case cannot be judged on such a backend rather than pass on the rest."""
    from conformance.judge import cannot_judge

    case = load_case(Path(__file__).resolve().parent / "reference_impl" / "data" / "far_tiny_quads.toml")
    exp = ray_caster_expectation(case.scene, mesh_expectation(case.scene), world_coordinates=True, watertight=False)
    assert exp.raster.band > 40 * 2.0**-7
    for row, col in ((114, 158), (138, 76)):
        assert exp.mask[row, col] == MASK_CODES["crack"]
    assert "cannot be judged on this backend" in cannot_judge(exp, case.masked_share_cap)
    assert cannot_judge(ray_caster_expectation(case.scene, mesh_expectation(case.scene), True, watertight=True),
                        case.masked_share_cap) is None  # fmt: skip


def test_a_raster_too_wide_to_fit_in_memory_is_skipped_as_unjudgeable(tmp_path):
    """The same plane at 30 000 units: item 8b's band for world coordinates is 40 px and would make 118 M pairs.
    The harness skips the case for such a backend with the reason; a GPU's expectation of it is computed."""
    from reference_impl.raster import TooManyFragments

    case = load_case(Path(__file__).resolve().parent / "reference_impl" / "data" / "far_tiny_quads_30000.toml")
    with pytest.raises(TooManyFragments, match=r"edge band of [0-9.]+ px .* Fix the case"):
        mesh_expectation(case.scene, world_coordinates=True)
    caster = _RayCaster()
    caster.world_coordinates = True
    results = run_cases([case], [caster], tmp_path, quiet=True)
    (record,) = results["records"]
    assert record["status"] == "skipped" and "(triangle, pixel) pairs" in record["reason"]


def test_a_diagnosis_that_breaks_leaves_the_verdict_and_the_run_goes_on(tmp_path):
    """A bug of the suite's own diagnosis (the ray-caster check read metrics an error verdict lacks) crashed the
    whole run; now the record keeps its verdict and says what broke, and the next case is judged."""
    from conformance.harness import Run

    def diagnose(*_):
        raise KeyError("failing_pixels")

    run = Run([_Port(lambda image: image + 0.2)], tmp_path, on_failure=diagnose)
    records = run.case(CASE) + run.case(CASE)
    assert [r["status"] for r in records] == ["failed", "failed"]
    assert records[0]["diagnosis"]["sentence"].startswith("diagnosis impossible: it raised KeyError: 'failing_pixels' "
                                                          "(at test_harness.py:")  # fmt: skip


def test_a_check_of_a_passed_render_that_breaks_is_a_warning_not_a_diagnosis(tmp_path):
    """A passed record has no diagnosis: the suite's own bug in its check of a pass (grading's runaway-loop check)
    is said among the record's warnings, and the verdict stands."""
    from conformance.harness import Run

    def check(*_):
        raise ValueError("no render seconds")

    run = Run([_Port(lambda image: image)], tmp_path, on_pass=check)
    (record,) = run.case(CASE)
    assert record["status"] == "passed" and "diagnosis" not in record
    (warning,) = record["info"]["warnings"]
    assert warning.startswith("the suite's check of this passed render failed: it raised ValueError: no render seconds "
                              "(at test_harness.py:")  # fmt: skip


def test_a_mesh_far_from_its_coordinates_origin_is_told_as_the_cause(tmp_path):
    """A case author's cube at x = 10000 in its OBJ, moved back by translate, was told to move coincident surfaces
    apart (there were none); the skip now names the coordinates, and a recentred cube is judged."""
    from conformance.backends.reference import ReferenceBackend

    corners = [(x, y, z) for z in (-0.5, 0.5) for y in (-0.5, 0.5) for x in (-0.5, 0.5)]
    faces = ["1 3 4 2", "5 6 8 7", "1 2 6 5", "3 7 8 4", "1 5 7 3", "2 4 8 6"]  # outward, counter-clockwise

    def cube(name, offset):
        (tmp_path / f"{name}.obj").write_text("".join(f"v {x + offset} {y} {z}\n" for x, y, z in corners)
                                              + "".join(f"f {f}\n" for f in faces))  # fmt: skip
        case = (tmp_path / f"{name}.toml")
        case.write_text(f'''description = "A cube at x = {offset} in its file."
tags = ["mesh", "ambient", "diffuse", "point", "flat"]
shading = "flat"
[camera]
eye = [1.8, 1.5, 2.6]
target = [0.0, 0.0, 0.0]
fov_y = 45.0
width = 96
height = 96
[object]
kind = "mesh"
file = "{name}.obj"
translate = [{-offset:.1f}, 0.0, 0.0]
[material]
Ka = [0.15, 0.1, 0.1]
Kd = [0.7, 0.35, 0.25]
Ks = [0.0, 0.0, 0.0]
specular_power = 25.0
[light]
kind = "point"
position = [2.0, 2.5, 1.5]
La = [0.6, 0.6, 0.6]
Ld = [0.9, 0.9, 0.9]
Ls = [0.9, 0.9, 0.9]
''')
        return load_case(case)

    records = run_cases([cube("far", 10000.0), cube("near", 0.0)], [ReferenceBackend()], tmp_path / "out",
                        quiet=True)["records"]  # fmt: skip
    far, near = (next(r for r in records if r["case"] == n and r["expectation"] == "mesh") for n in ("far", "near"))
    assert far["status"] == "skipped" and re.search(
        r"The mesh lies 100\d\d times its size from its coordinates' origin or from the eye: float32 rounds it by "
        r"that much more, which widens its edges and depth ties \(error model item 8b\)\. Fix the case: recentre "
        r"the mesh's vertices in the file and place it with the case's transform, near the origin, with the camera$",
        far["reason"])  # fmt: skip
    assert near["status"] == "passed"


def test_an_expectation_that_breaks_is_an_error_record_and_the_run_goes_on(tmp_path):
    """A case reviewer's near = 1e-30 made the reference's projection singular: the traceback ended the whole run and
    no results.json was written. A reference that raises now breaks that case's records, named, and no other."""
    from conformance.backends.reference import ReferenceBackend
    from conformance.harness import Run

    def expectation(case, kind):
        if case.name == "broken":
            raise np.linalg.LinAlgError("Singular matrix")
        return mesh_expectation(case.scene)

    run = Run([ReferenceBackend()], tmp_path, expectation=expectation)
    broken, judged = run.case(replace(CASE, name="broken")), run.case(CASE)
    assert {r["status"] for r in broken} == {"error"} and {r["status"] for r in judged} == {"passed"}
    assert broken[0]["reason"].startswith("the reference could not compute the")
    assert "LinAlgError: Singular matrix (at test_harness.py:" in broken[0]["reason"]


def test_a_run_into_the_same_folder_leaves_no_image_of_the_run_before(tmp_path):
    """A second run into OUT with other cases had left the first run's images (97 MB) beside a results.json that
    no longer names them, and an edited case's expected image would have stayed its old one."""
    from conformance.backends.reference import ReferenceBackend

    other = replace(CASE, name="05_sphere_phong_again")
    (tmp_path / "images" / "mine").mkdir(parents=True)
    (tmp_path / "images" / "mine" / "notes.txt").write_text("not the harness's")
    first = run_cases([CASE], [ReferenceBackend()], tmp_path, quiet=True)
    assert (tmp_path / first["records"][0]["images"]["expected"]).is_file()
    second = run_cases([other], [ReferenceBackend()], tmp_path, quiet=True)
    named = {Path(p) for r in second["records"] for p in r["images"].values()}
    written = {p.relative_to(tmp_path) for p in (tmp_path / "images").rglob("*") if p.suffix in (".png", ".npz")}
    assert named and written == named
    assert (tmp_path / "images" / "mine" / "notes.txt").is_file()  # a file of another kind is left
