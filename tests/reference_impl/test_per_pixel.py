"""The per-pixel model (reference_impl.per_pixel) held equal to the vectorised code.

Equal means to the last bit or two: NumPy's SIMD ``power`` and ``math.pow`` may round the
last bit differently, so values are compared to 1e-14 (colours are at most a few units).
"""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from refimpl_scenes import make_scene, resized, shading_points, shipped_cases

from reference_impl import per_pixel
from reference_impl import texture as tex
from reference_impl.analytic import intersect
from reference_impl.expectation import analytic_expectation, drawn_mesh, has_analytic, mesh_expectation, mesh_raster
from reference_impl.lighting import FULL_PLAN, evaluate_lighting
from reference_impl.scene import Texture
from reference_impl.shading import fragment_shader, vertex_shader

ATOL = 1e-14


@settings(max_examples=40, deadline=None)
@given(shading_points(n=8), st.floats(0.5, 2.0))
def test_lighting_equals_the_vectorised_model_on_random_points(case, normal_length):
    p, n, eye, light, material = case
    n = n * normal_length  # the per-pixel code normalises the interpolated normal itself
    terms = evaluate_lighting(p, n / np.linalg.norm(n, axis=1, keepdims=True), eye, light, material, FULL_PLAN)
    for i in range(len(p)):
        np.testing.assert_allclose(per_pixel.lighting(p[i], n[i], eye, light, material), terms.total[i], rtol=0, atol=ATOL)


@settings(max_examples=25, deadline=None)
@given(
    uv=st.lists(st.tuples(st.floats(-1.5, 2.5), st.floats(-1.5, 2.5)), min_size=5, max_size=5),
    filt=st.sampled_from(["nearest", "linear"]),
    wrap=st.sampled_from(["repeat", "clamp"]),
)
def test_texture_sampling_equals_the_vectorised_sampler(uv, filt, wrap):
    texture = Texture(tex.checker((5, 3), texels_per_cell=2) * np.linspace(0.5, 1.0, 10)[None, :, None], filt, wrap)
    uv = np.array(uv)
    expected = tex.sample(texture, uv)
    for i in range(len(uv)):
        np.testing.assert_allclose(per_pixel.sample(texture, *uv[i]), expected[i], rtol=0, atol=ATOL)


def test_phong_fragment_equals_the_fragment_shader():
    scene = make_scene("sphere", texture=Texture(tex.checker((8, 4)), "linear", "repeat"), pixels=24)
    hits = intersect(scene)
    shaded = fragment_shader(scene, hits.position, hits.normal, hits.uv, FULL_PLAN)
    for i in range(0, len(hits.pix), 7):
        colour = per_pixel.phong_fragment(scene, hits.position[i], hits.normal[i], hits.uv[i])
        np.testing.assert_allclose(colour, shaded.colour[i], rtol=0, atol=ATOL)


# a flat or Gouraud mesh from a file has neither an ideal surface nor interpolated Phong fragments to compare
@pytest.mark.parametrize("case", [c for c in shipped_cases() if has_analytic(c.scene) or c.scene.shading == "phong"],
                         ids=lambda c: c.name)  # fmt: skip
def test_a_small_image_pixel_by_pixel(case):
    scene = resized(case.scene, 24)
    if has_analytic(scene):  # the ideal surface, shaded per pixel whatever the case's mode
        image = analytic_expectation(scene).image.reshape(-1, 3)
        hits = intersect(scene)
        uv = hits.uv
        for i, pix in enumerate(hits.pix):
            colour = per_pixel.phong_fragment(scene, hits.position[i], hits.normal[i], uv[i])
            np.testing.assert_allclose(colour, image[pix], rtol=0, atol=ATOL)
    if scene.shading == "phong":  # the triangles, interpolated then shaded
        image = mesh_expectation(scene).image.reshape(-1, 3)
        vo, r = vertex_shader(drawn_mesh(scene), scene.world), mesh_raster(scene)
        assert len(r.pix) > 0
        for tri, bary, pix in zip(r.tri, r.bary, r.pix):
            np.testing.assert_allclose(per_pixel.phong_pixel(scene, vo, tri, bary), image[pix], rtol=0, atol=ATOL)


def test_the_comparison_can_fail():
    # the same pixels with a specular power off by 1 %: far outside ATOL, so the tests above can fail
    case = next(c for c in shipped_cases() if c.name.startswith("05_"))
    scene = resized(case.scene, 24)
    hits = intersect(scene)
    image = analytic_expectation(scene).image.reshape(-1, 3)
    off = replace(scene, material=replace(scene.material, specular_power=scene.material.specular_power * 1.01))
    worst = max(np.abs(np.subtract(per_pixel.phong_fragment(off, hits.position[i], hits.normal[i], hits.uv[i]), image[pix])).max()
                for i, pix in enumerate(hits.pix))  # fmt: skip
    assert worst > 1e-4
