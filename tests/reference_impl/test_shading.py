"""Shading modes (reference_impl.shading): what is interpolated and where the model is evaluated."""

from dataclasses import replace

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from refimpl_scenes import directional, make_scene, point, v

from reference_impl import geometry
from reference_impl import texture as tex
from reference_impl.expectation import drawn_mesh, mesh_expectation, mesh_raster, scene_plan
from reference_impl.lighting import FULL_PLAN
from reference_impl.scene import Material, Texture
from reference_impl.shading import interpolate, shade_fragments, vertex_lighting, vertex_shader


def test_interpolate_is_the_barycentric_sum():
    rng = np.random.default_rng(3)
    attr, corners = rng.normal(size=(10, 3)), rng.integers(0, 10, (3, 50))
    bary = rng.dirichlet([1, 1, 1], 50)
    expected = np.einsum("nj,njk->nk", bary, attr[corners.T])
    np.testing.assert_array_equal(interpolate(attr, corners, bary), expected)


def test_vertex_shader_uses_the_inverse_transpose_for_normals():
    world = geometry.model_matrix((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), 30.0, (2.0, 0.5, 1.0))
    mesh = geometry.make_uv_sphere(1.0, 8, 4)
    vo = vertex_shader(mesh, world)
    np.testing.assert_allclose(vo.vs_out_pos, mesh.positions @ world[:3, :3].T + world[:3, 3])
    # the ellipsoid (x/2)^2 + (y/0.5)^2 + z^2 = 1 (before rotation) has the gradient diag(1/4, 4, 1) p as normal
    R = geometry.rotation((0.0, 1.0, 0.0), 30.0)[:3, :3]
    p_local = mesh.positions * [2.0, 0.5, 1.0]
    grad = (p_local / [4.0, 0.25, 1.0]) @ R.T
    cos = np.einsum("ij,ij->i", grad, vo.vs_out_norm) / np.linalg.norm(grad, axis=1) / np.linalg.norm(vo.vs_out_norm, axis=1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-12)


@settings(max_examples=12, deadline=None)
@given(
    direction=st.tuples(st.floats(-1, 1), st.floats(-1, -0.05), st.floats(-1, 1)),
    tilt=st.floats(-40, 40),
    subdivisions=st.integers(1, 4),
    textured=st.sampled_from([None, "nearest", "linear"]),
)
def test_gouraud_equals_phong_on_a_plane_under_a_directional_light_without_specular(direction, tilt, subdivisions, textured):
    material = Material(v(0.2, 0.1, 0.3), v(0.7, 0.5, 0.4), v(0.0, 0.0, 0.0), 20.0)
    texture = Texture(None) if textured is None else Texture(tex.checker((4, 4)), textured, "repeat")
    scene = make_scene("plane", light=directional(direction), material=material, texture=texture, pixels=40,
                       world=geometry.rotation((1.0, 0.0, 0.3), tilt), eye=(0.4, 1.8, 2.2), size=(3.0, 3.0),
                       subdivisions=subdivisions)  # fmt: skip
    phong = mesh_expectation(scene)
    gouraud = mesh_expectation(replace(scene, shading="gouraud"))
    np.testing.assert_array_equal(phong.coverage, gouraud.coverage)
    assume(phong.coverage.sum() > 100)  # a plane tilted 40 degrees away can show less: too little to compare
    np.testing.assert_allclose(gouraud.image, phong.image, atol=1e-14)


def test_gouraud_differs_from_phong_with_a_highlight():
    # the counterpart: with a point light and a specular term the two modes do differ
    material = Material(v(0.1, 0.1, 0.1), v(0.5, 0.5, 0.5), v(1.0, 1.0, 1.0), 60.0)
    scene = make_scene("plane", light=point((-0.2, 0.8, 0.3)), material=material, pixels=40, eye=(0.4, 1.8, 2.2),
                       size=(3.0, 3.0), subdivisions=1)  # fmt: skip
    diff = np.abs(mesh_expectation(scene).image - mesh_expectation(replace(scene, shading="gouraud")).image)
    assert diff.max() > 0.5  # the highlight inside a triangle: Gouraud interpolates it away


def test_flat_shading_takes_the_provoking_vertex():
    scene = make_scene("sphere", shading="flat", pixels=40)
    mesh = drawn_mesh(scene)
    vo = vertex_shader(mesh, scene.world)
    plan = scene_plan(scene)
    vl = vertex_lighting(scene, vo, plan)
    r = mesh_raster(scene)
    sh = shade_fragments(scene, vo, r.tri, r.bary, plan, vl=vl)
    np.testing.assert_array_equal(sh.colour, vl.total[mesh.triangles[r.tri, 2]])  # white texture: the light itself
    # one colour per triangle
    for t in np.unique(r.tri)[:20]:
        assert len(np.unique(sh.colour[r.tri == t], axis=0)) == 1


def test_full_plan_changes_no_colour_of_any_mode():
    texture = Texture(tex.checker((4, 2)), "linear", "clamp")
    for shading in ("phong", "gouraud", "flat"):
        scene = make_scene("sphere", shading=shading, pixels=32, texture=texture)
        a, b = mesh_expectation(scene), mesh_expectation(scene, plan=FULL_PLAN)
        np.testing.assert_array_equal(a.image, b.image)
        np.testing.assert_array_equal(a.mask, b.mask)
