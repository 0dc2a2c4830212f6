"""Closed-form ray casting (reference_impl.analytic, reference_impl.camera): rays, hits, invariances."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from refimpl_scenes import directional, make_scene, point, rotation_matrix, v

from conformance.cases import load_cases
from reference_impl import geometry
from reference_impl.analytic import intersect, sphere_window
from reference_impl.camera import pixel_centre_rays, projection_matrix, ray_matrix, view_matrix
from reference_impl.expectation import AnalyticUnavailable, analytic_expectation, mesh_expectation
from reference_impl.scene import Camera

ROOT = Path(__file__).resolve().parents[2]


def test_rays_go_through_pixel_centres():
    camera = Camera(v(1.0, 2.0, 3.0), v(0.0, 0.5, 0.0), v(0.0, 1.0, 0.0), 50.0, 12, 8, 0.1, 20.0)
    eye, dirs = pixel_centre_rays(camera)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=-1), 1.0, rtol=1e-15)
    # project a point along each ray: it lands on the pixel centre, NDC ((col + 0.5) / 6 - 1, 1 - (row + 0.5) / 4)
    p = eye + 5.0 * dirs
    clip = np.c_[p.reshape(-1, 3), np.ones(96)] @ (projection_matrix(camera) @ view_matrix(camera)).T
    ndc = (clip[:, :2] / clip[:, 3:]).reshape(8, 12, 2)
    row, col = np.mgrid[0:8, 0:12]
    np.testing.assert_allclose(ndc[..., 0], (col + 0.5) / 6 - 1, atol=1e-14)
    np.testing.assert_allclose(ndc[..., 1], 1 - (row + 0.5) / 4, atol=1e-14)
    # the centre ray of an odd image looks at the target
    centre = Camera(camera.eye, camera.target, camera.up, 50.0, 3, 3, 0.1, 20.0)
    M = ray_matrix(centre)
    np.testing.assert_allclose(M[:, 2] / np.linalg.norm(M[:, 2]), (centre.target - centre.eye) / np.linalg.norm(centre.target - centre.eye), atol=1e-14)


def test_sphere_hits_lie_on_the_ellipsoid_with_outward_normals():
    world = geometry.model_matrix((0.2, -0.1, 0.0), (1.0, 1.0, 0.0), 35.0, (1.4, 0.7, 1.0))
    scene = make_scene("sphere", world=world, pixels=40)
    hits = intersect(scene)
    p_obj = (hits.position - world[:3, 3]) @ np.linalg.inv(world[:3, :3]).T
    np.testing.assert_allclose(np.linalg.norm(p_obj, axis=1), 1.0, atol=1e-12)
    to_eye = scene.camera.eye - hits.position
    assert np.all(np.einsum("ij,ij->i", hits.normal, to_eye) > 0)  # the near side: facing the camera
    np.testing.assert_allclose(hits.uv, geometry.sphere_uv(p_obj), atol=1e-12)
    assert intersect(scene, uv=False).uv is None  # no texture: no uv work


def test_plane_hits_lie_on_the_plane_inside_the_rectangle():
    world = geometry.model_matrix((0.0, -0.3, 0.2), (0.0, 0.0, 1.0), 15.0)
    scene = make_scene("plane", world=world, pixels=40, eye=(0.5, 2.0, 2.5), size=(3.0, 2.0))
    hits = intersect(scene)
    p_obj = (hits.position - world[:3, 3]) @ world[:3, :3]  # rotation: inverse = transpose
    np.testing.assert_allclose(p_obj[:, 1], 0.0, atol=1e-13)
    assert np.all(np.abs(p_obj[:, 0]) <= 1.5) and np.all(np.abs(p_obj[:, 2]) <= 1.0)
    np.testing.assert_allclose(hits.uv, np.c_[p_obj[:, 0] / 3 + 0.5, p_obj[:, 2] / 2 + 0.5], atol=1e-13)


def test_the_window_holds_the_whole_silhouette():
    for eye in [(0.3, 0.8, 3.2), (2.5, 0.4, 0.9), (0.0, 0.0, 40.0)]:
        scene = make_scene("sphere", pixels=64, eye=eye, world=geometry.scaling((1.5, 0.5, 1.0)))
        hits = intersect(scene, edge_limit=1.0)
        cam = scene.camera
        inv = np.linalg.inv(scene.world)
        rows, cols = sphere_window(inv[:3, :3] @ cam.eye + inv[:3, 3], inv[:3, :3] @ ray_matrix(cam), 1.0, 64, 64)
        inside = np.zeros((64, 64), dtype=bool)
        inside[rows, cols] = True
        assert inside.ravel()[hits.pix].all()
        assert inside[np.isfinite(hits.edge_distance)].all()
        # and it is tight: 2 pixels of margin around the outline, which is within a pixel of the covered centres
        r, c = np.divmod(hits.pix, 64)
        assert rows.start >= r.min() - 4 and rows.stop <= r.max() + 5 and cols.start >= c.min() - 4 and cols.stop <= c.max() + 5


def test_a_sphere_behind_the_camera_is_not_seen():
    scene = make_scene("sphere", pixels=32, eye=(0.0, 0.0, 3.0))
    behind = replace(scene, camera=replace(scene.camera, target=v(0.0, 0.0, 6.0)))  # looking away from it
    for exp in (analytic_expectation(behind), mesh_expectation(behind)):
        assert not exp.coverage.any() and not exp.mask.any()


@pytest.mark.parametrize("plane, near, far", [("near", 2.5, 100.0), ("far", 0.1, 2.5)])
def test_a_clip_plane_that_cuts_the_visible_surface_leaves_no_analytic_expectation(plane, near, far):
    """The eye is 3.2 from a unit sphere, whose visible half lies 2.2 to 2.9 deep: a near or a far plane at
    2.5 cuts it (a GPU draws the clipped sphere, the cast draws it whole)."""
    scene = make_scene("sphere", pixels=32, eye=(0.0, 0.0, 3.2))
    clipped = replace(scene, camera=replace(scene.camera, near=near, far=far))
    with pytest.raises(AnalyticUnavailable, match=f"the {plane} plane cuts the visible sphere"):
        analytic_expectation(clipped)
    assert analytic_expectation(replace(scene, camera=replace(scene.camera, near=2.1, far=4.3))).coverage.any()


def test_a_plane_reaching_behind_the_camera_has_an_analytic_expectation():
    """Case 08's plane reaches behind the eye, but no visible part of it is nearer than the near plane."""
    case = next(c for c in load_cases(ROOT / "cases") if c.name == "08_grazing_light")
    assert analytic_expectation(case.scene).coverage.any()


def rotate_scene(scene, R):
    """The scene with world, camera and light turned by the rotation R (3x3) about the origin."""
    R4 = np.eye(4)
    R4[:3, :3] = R
    cam = scene.camera
    camera = replace(cam, eye=R @ cam.eye, target=R @ cam.target, up=R @ cam.up)
    light = scene.light
    light = replace(light, position=R @ light.position) if light.kind == "point" else replace(light, direction=R @ light.direction)
    return replace(scene, camera=camera, light=light, world=R4 @ scene.world)


@settings(max_examples=15, deadline=None)
@given(
    axis=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(lambda a: np.linalg.norm(a) > 0.1),
    degrees=st.floats(-180, 180),
    scale=st.tuples(st.floats(0.6, 1.4), st.floats(0.6, 1.4), st.floats(0.6, 1.4)),
    light_is_point=st.booleans(),
)
def test_rotating_scene_camera_and_light_together_changes_nothing(axis, degrees, scale, light_is_point):
    light = point((2.0, 2.5, 3.0)) if light_is_point else directional((-0.5, -0.8, -0.6))
    world = geometry.model_matrix((0.1, -0.2, 0.0), (0.3, 1.0, 0.2), 25.0, scale)
    scene = make_scene("sphere", light=light, world=world, pixels=32)  # white texture: uv would turn too
    a, b = analytic_expectation(scene), analytic_expectation(rotate_scene(scene, rotation_matrix(axis, degrees)))
    judged = (a.mask == 0) & (b.mask == 0)
    np.testing.assert_array_equal(a.coverage[judged], b.coverage[judged])
    np.testing.assert_allclose(a.image[judged], b.image[judged], atol=1e-9)
    np.testing.assert_allclose(a.tolerance[judged], b.tolerance[judged], rtol=1e-6, atol=1e-12)


def test_rotating_only_the_object_changes_the_image():
    # the counterpart of the invariance above: the comparison can fail
    scene = make_scene("sphere", light=point((2.0, 2.5, 3.0)), world=geometry.scaling((1.4, 0.7, 1.0)), pixels=32)
    turned = replace(scene, world=geometry.rotation((0, 0, 1), 40.0) @ scene.world)
    assert np.abs(analytic_expectation(scene).image - analytic_expectation(turned).image).max() > 0.05
