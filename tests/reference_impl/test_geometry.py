"""Meshes and transforms (reference_impl.geometry): the triangles every backend draws."""

import re
from pathlib import Path

import numpy as np
import pytest

from reference_impl import geometry


@pytest.mark.parametrize("slices, stacks", [(3, 2), (8, 4), (64, 32), (17, 9)])
def test_uv_sphere_counts_normals_and_uv(slices, stacks):
    radius = 1.7
    mesh = geometry.make_uv_sphere(radius, slices, stacks)
    # each of the slices x stacks quads gives 2 triangles, except the degenerate one of each pole quad
    assert len(mesh.triangles) == 2 * slices * (stacks - 1)
    assert len(mesh.positions) == (slices + 1) * (stacks + 1)  # the seam column is duplicated
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, rtol=1e-14)
    np.testing.assert_allclose(mesh.positions, radius * mesh.normals, rtol=1e-14, atol=1e-15)
    assert mesh.uvs.min() == 0.0 and mesh.uvs.max() == 1.0
    # no triangle has zero area, and every one faces outwards (counter-clockwise seen from outside)
    p = mesh.positions[mesh.triangles]
    face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.all(np.einsum("ij,ij->i", face, p.mean(axis=1)) > 0)


def test_sphere_uv_inverts_sphere_point():
    u, v = np.meshgrid(np.linspace(0, 0.999, 13), np.linspace(0.01, 0.99, 7))
    uv = geometry.sphere_uv(geometry.sphere_point(u, v))
    np.testing.assert_allclose(uv[..., 0], u, atol=1e-12)
    np.testing.assert_allclose(uv[..., 1], v, atol=1e-12)


def test_plane_counts_normals_and_uv():
    mesh = geometry.make_plane((4.0, 2.0), 3)
    assert len(mesh.triangles) == 2 * 3 * 3 and len(mesh.positions) == 16
    np.testing.assert_array_equal(mesh.normals, np.tile([0.0, 1.0, 0.0], (16, 1)))
    np.testing.assert_allclose(mesh.positions[:, 0], (mesh.uvs[:, 0] - 0.5) * 4.0)  # u along +x
    np.testing.assert_allclose(mesh.positions[:, 2], (mesh.uvs[:, 1] - 0.5) * 2.0)  # v along +z
    p = mesh.positions[mesh.triangles]
    assert np.all(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 1] > 0)  # counter-clockwise from +y


def test_obj_round_trip(tmp_path):
    mesh = geometry.make_torus(slices=12, rings=6)
    path = tmp_path / "torus.obj"
    geometry.save_obj(mesh, path, comment="a test torus\nsecond line")
    back = geometry.load_obj(path)
    assert back.triangles.shape == mesh.triangles.shape
    # %.9g keeps 9 significant digits; compare the corners triangle by triangle (vertex order may change)
    np.testing.assert_allclose(back.positions[back.triangles], mesh.positions[mesh.triangles], atol=1e-8)
    np.testing.assert_allclose(back.normals[back.triangles], mesh.normals[mesh.triangles], atol=1e-8)
    np.testing.assert_allclose(back.uvs[back.triangles], mesh.uvs[mesh.triangles], atol=1e-8)


def test_obj_polygons_become_fans_with_the_last_vertex_provoking(tmp_path):
    path = tmp_path / "quad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1 4/1/1\n")
    mesh = geometry.load_obj(path)
    np.testing.assert_array_equal(mesh.triangles, [[0, 1, 2], [0, 2, 3]])


_QUAD_AND_PENTAGON = ("# two faces\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 2 0.25\nvt 0 0\nvt 1 1\nvn 0 0 1\n"
                      "vn 0 0.5 3\no name\ns 1\nf 1/1/1 2/2/1 3/1/1 4/2/1\nf 3/1/2 5/2/2 4/1/2 2/1/2 1/2/1\n")


@pytest.mark.parametrize("text, line, message", [
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1/ 2/ 3/\n", 5, "needs the form v, v/vt, v//vn or v/vt/vn"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1/1/1 2 3\n", 4, "needs the form v, v/vt, v//vn or v/vt/vn"),
    ("v 0 0 0\nvt 0 0\nvn 0 0 1\n# a comment\nf 1/1/1 2/1/1 3/1/1\n", 5, re.escape("v index 2 refers to no v record (1 before this line)")),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/2 3/3\n", 4, re.escape("vt index 1 refers to no vt record (0 before this line)")),
    ("v 0 0 zero\n", 1, "cannot read"),
    ("v 0 0\n", 1, "v needs 3 numbers"),
    ("v 0 0 0\nvn 0 0\n", 2, "vn needs 3 numbers"),
    ("v 0 0 0\nvt\n", 2, "vt needs 2 numbers"),
    ("v 0 nan 0\n", 1, "not finite"),
    ("v 0 0 0\nvn 0 0 inf\n", 2, "not finite"),
    # a case reviewer's: every backend saw nothing and said "out of view"; float32 cannot square it
    ("v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n", 2, re.escape("v has a value beyond 1e+18, which float32 cannot square")),
    ("v 1,5 0 0\n", 1, re.escape("'1,5' is not a number; a decimal comma?")),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1.0 2 3\n", 4, re.escape("face corner '1.0': indices are whole numbers")),
    # a zero normal is an error where a face uses it (a reviewer's unused one had rejected the file)
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 0\nvn 0 0 1\nf 1//2 2//2 3//1\n", 6, "vn 1, which it uses, has length zero"),
    # a record that is not OBJ is an error, not skipped: a typo drops records and draws another mesh
    ("v 0 0 0\nvnn 0 0 1\n", 2, re.escape("'vnn' is not an OBJ record (did you mean 'vn'?)")),
    ("V 0 0 0\n", 1, re.escape("'V' is not an OBJ record (did you mean 'v'?)")),
    ("v 0 0 0\nxyz 1\n", 2, "'xyz' is not an OBJ record; this reader takes v, vt, vn and f"),
    # a fuzzing reviewer's: a lone CR inside a face; the bulk reader had seen a quad, the record reader a triangle
    (_QUAD_AND_PENTAGON.replace("3/1/1 4/2/1", "3/1/1\r4/2/1"), 14, "'4/2/1' is not an OBJ record"),
    (_QUAD_AND_PENTAGON.replace("s 1", "usemt red"), 12, re.escape("'usemt' is not an OBJ record (did you mean 'usemtl'?)")),
])  # fmt: skip
def test_load_obj_errors_name_the_file_and_the_line(tmp_path, text, line, message):
    path = tmp_path / "bad.obj"
    path.write_text(text)
    with pytest.raises(ValueError, match=re.escape(f"{path}:{line}:") + ".*" + message):
        geometry.load_obj(path)


def test_obj_texture_coordinate_with_u_only_has_v_zero(tmp_path):
    """``vt u`` is legal OBJ (v defaults to 0); a ``w`` on ``v`` and ``vt`` is ignored."""
    path = tmp_path / "u.obj"
    path.write_text("v 0 0 0 1\nv 1 0 0 1\nv 0 1 0 1\nvt 0.25\nvt 0.5 0.75 0\nvn 0 0 2\nf 1/1/1 2/2/1 3/2/1\n")
    mesh = geometry.load_obj(path)
    np.testing.assert_array_equal(mesh.uvs, [[0.25, 0.0], [0.5, 0.75], [0.5, 0.75]])
    np.testing.assert_array_equal(mesh.normals, [[0, 0, 1]] * 3)  # normalised on reading


@pytest.mark.parametrize("text, plain", [
    (_QUAD_AND_PENTAGON, True),
    (_QUAD_AND_PENTAGON.replace("v 1 1 0", "v  1   1 0"), True),  # more spaces between numbers
    (_QUAD_AND_PENTAGON.replace("\n", "\r\n"), True),
    (_QUAD_AND_PENTAGON.replace("f 3/1/2 5/2/2", "f -3/-2/-1 5/2/2"), False),  # relative indices
    (_QUAD_AND_PENTAGON.replace("v 0 0 0", "v 0 0 0 1"), False),  # a w
    (_QUAD_AND_PENTAGON.replace("vt 0 0", "vt 0"), False),  # u only
    (_QUAD_AND_PENTAGON.replace("v 1 0 0", "v\t1 0 0"), False),  # a tab after the tag
    (_QUAD_AND_PENTAGON.replace("v 1 0 0", "  v 1 0 0"), False),  # white space first
    (_QUAD_AND_PENTAGON.replace("vn 0 0 1", "vn 0 0 1 # up"), False),  # a comment after a record
    (_QUAD_AND_PENTAGON + "vp 0.5\nl 1 2\n", False),  # records the model has no use for
    # a fuzzing reviewer's: the bulk reader saw a quad, the record reader a triangle and a line of its own
    (_QUAD_AND_PENTAGON.replace("\nf 3/1/2", "\rf 3/1/2"), False),  # a lone CR (an old Mac line end)
    (_QUAD_AND_PENTAGON.replace("f 3/1/2", "\u00a0f 3/1/2"), False),  # a no-break space first: the face was lost
    # legal forms a diff reviewer found rejected once unknown records became errors:
    ("\ufeff" + _QUAD_AND_PENTAGON, True),  # a UTF-8 byte-order mark
    (_QUAD_AND_PENTAGON + "\x1a", True),  # an old DOS editor's end-of-file byte
    (_QUAD_AND_PENTAGON.replace("o name", "call other.obj\ncsh echo\ng a \\\n  b"), False),  # and a continued line
    (_QUAD_AND_PENTAGON.replace("f 3/1/2 5/2/2", "f 3/1/2 \\\n 5/2/2"), False),  # a continued face
])  # fmt: skip
def test_obj_read_in_bulk_equals_the_record_by_record_reader(tmp_path, text, plain):
    """The bulk reader takes the plain form (and gives up on anything else): the same arrays either way."""
    path = tmp_path / "m.obj"
    path.write_bytes(text.encode())
    text = path.read_bytes().decode("utf-8-sig").rstrip("\x1a")  # as load_obj reads it: no newline translation
    strict = geometry._read_obj_strict(path, text)
    assert (geometry._read_obj_plain(text) is not None) == plain
    mesh = geometry.load_obj(path)
    for name in ("positions", "normals", "uvs", "triangles"):
        np.testing.assert_array_equal(getattr(mesh, name), getattr(strict, name), err_msg=name)


def test_a_continued_line_and_a_byte_order_mark_read_as_the_plain_file(tmp_path):
    plain, odd = tmp_path / "plain.obj", tmp_path / "odd.obj"
    plain.write_text(_QUAD_AND_PENTAGON)
    odd.write_bytes(("\ufeff" + _QUAD_AND_PENTAGON.replace("f 3/1/2 5/2/2", "f 3/1/2 \\\n 5/2/2")).encode() + b"\x1a")
    a, b = geometry.load_obj(plain), geometry.load_obj(odd)
    for name in ("positions", "normals", "uvs", "triangles"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_the_shipped_torus_is_read_in_bulk_as_record_by_record():
    path = Path(__file__).resolve().parents[2] / "cases" / "meshes" / "torus.obj"
    bulk, strict = geometry._read_obj_plain(path.read_text()), geometry._read_obj_strict(path, path.read_text())
    for name in ("positions", "normals", "uvs", "triangles"):
        np.testing.assert_array_equal(getattr(bulk, name), getattr(strict, name), err_msg=name)


def test_load_obj_without_faces_is_an_error(tmp_path):
    path = tmp_path / "empty.obj"
    path.write_text("v 0 0 0\n")
    with pytest.raises(ValueError, match=re.escape(str(path)) + ": no faces"):
        geometry.load_obj(path)


def test_unweld_flat_gives_face_normals_at_every_corner():
    mesh = geometry.make_uv_sphere(1.0, 12, 6)
    flat = geometry.unweld_flat(mesh)
    assert len(flat.positions) == 3 * len(mesh.triangles)
    p, n = flat.positions[flat.triangles], flat.normals[flat.triangles]
    np.testing.assert_array_equal(n[:, 0], n[:, 2])  # one normal per triangle
    np.testing.assert_array_equal(n[:, 1], n[:, 2])
    np.testing.assert_allclose(np.linalg.norm(n[:, 2], axis=1), 1.0, rtol=1e-14)
    for a, b in ((0, 1), (1, 2), (2, 0)):  # perpendicular to every edge
        np.testing.assert_allclose(np.einsum("ij,ij->i", n[:, 2], p[:, b] - p[:, a]), 0.0, atol=1e-14)
    smooth = mesh.normals[mesh.triangles].sum(axis=1)
    assert np.all(np.einsum("ij,ij->i", n[:, 2], smooth) > 0)  # oriented like the smooth normals
    np.testing.assert_array_equal(flat.uvs[flat.triangles], mesh.uvs[mesh.triangles])


def test_normal_matrix_keeps_normals_perpendicular_under_nonuniform_scale():
    world = geometry.model_matrix((0.5, -1.0, 2.0), (1.0, 2.0, 0.5), 40.0, (1.6, 0.6, 1.0))
    mesh = geometry.make_uv_sphere(1.0, 16, 8)
    tri = mesh.triangles
    tangent = mesh.positions[tri[:, 1]] - mesh.positions[tri[:, 0]]  # an edge: a tangent direction
    normal = geometry.face_normals(mesh)
    t_world = tangent @ world[:3, :3].T  # directions go through world with w = 0
    n_world = normal @ geometry.normal_matrix(world)[:3, :3].T
    cos = np.einsum("ij,ij->i", t_world, n_world) / np.linalg.norm(t_world, axis=1) / np.linalg.norm(n_world, axis=1)
    np.testing.assert_allclose(cos, 0.0, atol=1e-12)
    # the mistake this guards against: normals through world itself are no longer perpendicular
    n_wrong = normal @ world[:3, :3].T
    wrong = np.einsum("ij,ij->i", t_world, n_wrong) / np.linalg.norm(t_world, axis=1) / np.linalg.norm(n_wrong, axis=1)
    assert np.abs(wrong).max() > 0.1


def test_model_matrix_order_is_translate_rotate_scale():
    world = geometry.model_matrix((1.0, 2.0, 3.0), (0.0, 0.0, 1.0), 90.0, (2.0, 1.0, 1.0))
    # (1, 0, 0) scaled to (2, 0, 0), rotated 90 degrees about z to (0, 2, 0), moved to (1, 4, 3)
    np.testing.assert_allclose(world @ [1.0, 0.0, 0.0, 1.0], [1.0, 4.0, 3.0, 1.0], atol=1e-15)


def test_mesh_rejects_bad_indices():
    with pytest.raises(ValueError, match="out of range"):
        geometry.Mesh(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 2)), np.array([[0, 1, 3]]))


def test_a_triangle_of_zero_area_gets_a_finite_face_normal():
    """It draws nothing, but a NaN normal would reach every backend's vertex buffer (and warn)."""
    mesh = geometry.Mesh(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]]), np.tile([0.0, 0.0, 1.0], (4, 1)),
                         np.zeros((4, 2)), np.array([[0, 1, 2], [0, 1, 3]]))  # fmt: skip
    with np.errstate(all="raise"):
        n = geometry.face_normals(mesh)
    np.testing.assert_allclose(n, [[0, 0, 1], [0, 0, 1]])


def test_obj_corners_without_normals_or_uvs_get_smooth_normals_and_no_texture(tmp_path):
    """A reviewer's exports: `v` only, `v/vt`, `v//vn`. A missing normal is the area-weighted mean of the face
    normals around the position (a tent of two faces here); missing uvs make the mesh untexturable."""
    path = tmp_path / "tent.obj"
    path.write_text("v -1 0 0\nv 0 1 0\nv 1 0 0\nv 0 1 -1\nv -1 0 -1\nv 1 0 -1\n"
                    "f 1 3 2\nf 1 2 4 5\nf 3 6 4 2\n")  # fmt: skip
    mesh = geometry.load_obj(path)
    assert not mesh.has_uvs and np.all(mesh.uvs == 0)
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)
    ridge = np.flatnonzero(np.all(mesh.positions == [0, 1, 0], axis=1))
    # the ridge vertex lies on the front triangle and on one fan triangle of each slope's quad; their cross
    # products (twice the area times the unit normal), by hand: (0, 0, 2), (-1, 1, 0) and (1, 1, 0)
    expected = np.array([0, 0, 2.0]) + np.array([-1.0, 1, 0]) + np.array([1.0, 1, 0])
    np.testing.assert_allclose(mesh.normals[ridge], np.tile(expected / np.linalg.norm(expected), (len(ridge), 1)))
    given = tmp_path / "given.obj"
    given.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\n"
                     "f 1/1 2/2 3/3\nf 2//1 4//1 3//1\n")  # fmt: skip
    mixed = geometry.load_obj(given)
    assert mixed.has_uvs is False and len(mixed.positions) == 6  # a vertex per distinct v/vt/vn triple
    np.testing.assert_allclose(mixed.normals, np.tile([0.0, 0.0, 1.0], (6, 1)))


def test_an_unused_normal_of_length_zero_is_no_error(tmp_path):
    path = tmp_path / "m.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 0\nvn 0 0 1\nf 1//2 2//2 3//2\n")
    np.testing.assert_array_equal(geometry.load_obj(path).normals, [[0, 0, 1]] * 3)


def test_a_vertex_on_faces_of_zero_area_alone_needs_no_normal(tmp_path):
    """A case reviewer's sheet had an extra vertex used by one collinear face only, and was refused for its missing
    normal; that face draws nothing, so any unit normal will do, and the other vertices keep their own."""
    path = tmp_path / "sheet.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 0 -1\nv 0.5 0 0\nf 1 2 3\nf 1 4 2\n")
    mesh = geometry.load_obj(path)
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)
    lit = np.flatnonzero(np.any(mesh.positions != [0.5, 0, 0], axis=1))
    np.testing.assert_allclose(mesh.normals[lit], np.tile([0.0, 1.0, 0.0], (len(lit), 1)))
    # a face and its reverse draw pixels, and their normals cancel: that is no vertex to give any normal to
    both_ways = tmp_path / "both_ways.obj"
    both_ways.write_text("v 0 0 0\nv 1 0 0\nv 0 0 -1\nf 1 2 3\nf 1 3 2\n")
    with pytest.raises(ValueError, match=r"both_ways.obj: the vertex at \[0.0, 0.0, 0.0\] has no normal \(vn\), and the faces"):
        geometry.load_obj(both_ways)  # the file named (a port reviewer's message named none)


def test_a_binary_file_is_not_read_as_obj(tmp_path):
    """A case reviewer's binary mesh was told of 60 raw bytes as its first record."""
    path = tmp_path / "mesh.obj"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ValueError, match=re.escape(f"{path}: not text (") + ".*a Wavefront OBJ is a text file"):
        geometry.load_obj(path)
