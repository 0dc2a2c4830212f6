"""The two expectations of every shipped case (reference_impl.expectation): the error model's live check,
results pinned against the implementation before its performance work, and plan and block invariance."""

import json
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from refimpl_digest import DIGESTS, KINDS, digest
from refimpl_scenes import resized, shipped_cases

from reference_impl import blocks
from reference_impl import expectation as E
from reference_impl.lighting import FULL_PLAN
from reference_impl.tolerance import MASK_CODES, sample_position_tolerance

CASES = shipped_cases()
ids = [c.name for c in CASES]


@cache
def exp64(name: str, kind: str):
    case = next(c for c in CASES if c.name == name)
    return E.expectation(case.scene, kind)


@pytest.mark.parametrize("case", CASES, ids=ids)
def test_float32_evaluation_stays_within_the_tolerance(case):
    """The error model's live check: the reference's own float32 arithmetic is a legal GPU."""
    ref = exp64(case.name, "mesh")
    f32 = E.mesh_expectation(case.scene, dtype=np.float32)
    assert f32.image.dtype == np.float32
    judged = ref.mask == 0
    err = np.abs(np.clip(f32.image.astype(np.float64), 0, 1) - np.clip(ref.image, 0, 1))
    excess = (err - ref.tolerance)[judged]
    assert excess.max() <= 0, f"{np.sum(excess > 0)} values over the tolerance, worst by {excess.max():.3g}"
    assert np.mean(ref.mask[ref.coverage] != 0) <= case.masked_share_cap  # masking is not how it passes


@pytest.mark.parametrize("case", CASES, ids=ids)
def test_results_are_those_of_the_implementation_before_the_performance_work(case):
    """Digests in data/expectation_digests.json were made with the code before it was made faster; regenerate
    them (python tests/reference_impl/refimpl_digest.py) only for a change meant to alter results."""
    saved = json.loads(DIGESTS.read_text()).get(case.name)
    if saved is None or saved["hash"] != case.hash:
        pytest.skip(f"{case.name} is new or changed since the digests were made")
    for kind in KINDS:
        if kind not in saved:
            continue
        now = digest(exp64(case.name, kind))
        for key in ("mask", "coverage", "triangle"):
            assert now.get(key) == saved[kind].get(key), f"{kind} {key} changed"
        np.testing.assert_allclose(now["image"], saved[kind]["image"], rtol=1e-10, err_msg=f"{kind} image")
        np.testing.assert_allclose(now["tolerance"], saved[kind]["tolerance"], rtol=1e-8, err_msg=f"{kind} tolerance")


@pytest.mark.parametrize("case", CASES, ids=ids)
def test_skipping_unneeded_terms_changes_nothing(case):
    scene = resized(case.scene, 48)
    for kind in E.EXPECTATION_KINDS if E.has_analytic(scene) else ("mesh",):
        a, b = E.expectation(scene, kind), E.expectation(scene, kind, plan=FULL_PLAN)
        np.testing.assert_array_equal(a.image, b.image)
        np.testing.assert_array_equal(a.tolerance, b.tolerance)
        np.testing.assert_array_equal(a.mask, b.mask)


@pytest.mark.parametrize("case", CASES, ids=ids)
def test_sample_position_term_on_the_covered_box_equals_the_whole_image(case):
    scene = resized(case.scene, 40, 32)
    exp = E.mesh_expectation(scene)
    image = np.where(exp.coverage[..., None], exp.image, np.asarray(scene.background))
    base = np.random.default_rng(0).random(image.shape)
    np.testing.assert_array_equal(E._with_sample_position(base.copy(), image, exp.coverage),
                                  base + sample_position_tolerance(image))  # fmt: skip


@pytest.mark.parametrize("name", ["13_texture_modulation", "18_gouraud_texture_highlight"])
def test_blocks_change_nothing(name):
    """Cast, raster chunks, shading (of the owners and of the alternatives) and the sample-position term in
    blocks of 7 items (one row of the cast and of the term) against one block each (the 40 x 40 image is
    under either block size)."""
    case = next(c for c in CASES if c.name == name)
    scene = resized(case.scene, 40)
    whole = [E.mesh_expectation(scene), E.analytic_expectation(scene)]
    assert len(whole[0].raster.alt_pix) > 7  # the alternatives span blocks too
    saved = blocks.block_items()
    blocks.set_block_items(7)
    try:
        in_blocks = [E.mesh_expectation(scene), E.analytic_expectation(scene)]
    finally:
        blocks.set_block_items(saved)
    for a, b in zip(whole, in_blocks):
        np.testing.assert_array_equal(a.image, b.image)
        np.testing.assert_array_equal(a.tolerance, b.tolerance)
        np.testing.assert_array_equal(a.mask, b.mask)


@pytest.mark.parametrize("bad, error", [(0, ValueError), (2**31 + 1, ValueError), (1.9, TypeError), ("4096", TypeError),
                                        (True, TypeError)])  # fmt: skip
def test_a_block_size_is_a_whole_number_of_items(bad, error):
    saved = blocks.block_items()
    with pytest.raises(error, match="block|integer|index"):
        blocks.set_block_items(bad)
    assert blocks.block_items() == saved


def test_mask_reasons_are_known_codes():
    for case in CASES[:4]:
        exp = exp64(case.name, "mesh")
        assert set(np.unique(exp.mask)) <= set(MASK_CODES.values()) | {0}


@pytest.mark.parametrize("shading", ["gouraud", "flat", "phong"])
def test_a_point_light_at_a_vertex_makes_only_what_it_lights_dont_care(shading):
    """``normalize(q - p)`` at ``p = q`` is undefined in GLSL: the fragments the vertex colours (Gouraud: every
    triangle around it; flat: those it provokes) are don't-care, the rest is judged, and nothing is NaN
    (a reviewer's cone with the light at its apex made the tolerance NaN and every backend error)."""
    from conformance.cases import load_case
    from reference_impl.tolerance import MASK_CODES

    case = load_case(Path(__file__).resolve().parents[1] / "backends" / "data" / "light_at_vertex.toml")
    scene = replace(case.scene, shading=shading)
    exp = E.mesh_expectation(scene)
    assert np.all(np.isfinite(exp.image)) and np.all(np.isfinite(exp.tolerance))
    undefined = exp.mask == MASK_CODES["light-at-surface"]
    mesh = E.drawn_mesh(scene)
    at_light = np.flatnonzero(np.all(mesh.positions == 0.0, axis=1))  # the light is at the origin
    lit_by_it = np.isin(mesh.triangles[:, 2] if shading == "flat" else mesh.triangles, at_light)
    lit_by_it = lit_by_it if lit_by_it.ndim == 1 else lit_by_it.any(axis=1)
    around = np.isin(exp.triangle, np.flatnonzero(lit_by_it))
    if shading == "phong":  # only a pixel centre exactly at the light would be: none is
        assert not undefined.any()
    else:
        assert undefined.any() and not (undefined & ~around).any()
        assert not (around & (exp.mask == 0)).any()  # every fragment the vertex weighs in


def test_item_8b_leaves_the_shipped_cases_alone_and_grows_far_from_the_origin():
    """Item 8b widens the outline band only for a scene far from the origin (tests/backends/data/far_outline.toml:
    a sphere at x = 10 000 seen from 3.2 in 256 px): the silhouette there covers every pixel OpenGL's band
    masks and more, and so do cracks (the ray-triangle test's v - o is off by u R, item 8b's: each edge moves on
    its own); the image is the same and the tolerance only wider (the barycentrics' error)."""
    from conformance.cases import load_case
    from reference_impl.tolerance import EDGE_BAND, MASK_CODES

    def band(scene, world_coordinates):
        return E.mesh_expectation(scene, world_coordinates=world_coordinates).raster.band

    for case in CASES:
        assert band(case.scene, False) == band(case.scene, True) == EDGE_BAND, case.name
    scene = load_case(Path(__file__).resolve().parents[1] / "backends" / "data" / "far_outline.toml").scene
    scene = resized(scene, 128)
    assert band(scene, False) == EDGE_BAND  # a GPU: the sphere's own coordinates are near its centre
    assert 0.05 < band(scene, True) < 0.2
    narrow = E.mesh_expectation(scene)
    wide = E.ray_caster_expectation(scene, narrow, world_coordinates=True, watertight=True)
    silhouette = MASK_CODES["silhouette"]
    assert np.all(wide.mask[narrow.mask == silhouette] == silhouette)
    assert np.count_nonzero(wide.mask == silhouette) > 4 * np.count_nonzero(narrow.mask == silhouette)
    np.testing.assert_array_equal(wide.image, narrow.image)
    judged = narrow.coverage & (narrow.mask == 0) & (wide.mask == 0)
    assert np.all(wide.tolerance[judged] >= narrow.tolerance[judged])
    cracked = E.ray_caster_expectation(scene, narrow, world_coordinates=True, watertight=False)
    crack = np.flatnonzero(cracked.mask.reshape(-1) == MASK_CODES["crack"])
    assert len(crack) and set(crack) <= set(cracked.raster.alt_pix.tolist())  # edges of the wider band
    narrow_cracks = E.with_cracks(narrow, scene.background).mask == MASK_CODES["crack"]
    assert len(crack) > np.count_nonzero(narrow_cracks)
    # The analytic expectation widens its silhouette alike
    analytic = E.analytic_expectation(scene)
    assert np.count_nonzero(analytic.mask == silhouette) > 4 * np.count_nonzero(narrow.mask == silhouette)


@pytest.mark.parametrize("gap, masked", [(1e-5, True), (1e-2, False)])
def test_a_surface_within_rounding_of_the_far_plane_is_dont_care(gap, masked):
    """A reviewer's wall 1e-5 in front of the far plane: llvmpipe stores its depth as the cleared 1.0 and discards
    it, so every pixel is don't-care (clip-plane) and the case is unjudgeable, never failed; 1e-2 in front it is
    judged as before. The same holds in a ray tracer's world coordinates."""
    from conformance.cases import load_case
    from conformance.judge import cannot_judge
    from reference_impl.tolerance import MASK_CODES

    case = load_case(Path(__file__).parent / "data" / "wall_at_far_plane.toml")
    scene = replace(case.scene, camera=replace(case.scene.camera, far=10.0 + gap))
    for world_coordinates in (False, True):
        exp = E.mesh_expectation(scene, world_coordinates=world_coordinates)
        at_plane = exp.mask == MASK_CODES["clip-plane"]
        assert exp.coverage.sum() > 10_000
        if masked:
            assert np.all(at_plane == exp.coverage)
            assert "don't-care (clip-plane" in cannot_judge(exp) and "far / near small" in cannot_judge(exp)
        else:
            assert not at_plane.any() and cannot_judge(exp) is None
