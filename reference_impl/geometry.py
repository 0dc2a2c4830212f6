"""Triangle meshes: the tessellated plane and UV sphere, OBJ files, transforms.

The meshes built here are *the very triangles the GPU draws*: backends upload them
unchanged and the `mesh` expectation rasterises them.
"""

from __future__ import annotations

import difflib
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .camera import normalize
from .scene import Surface


@dataclass(frozen=True)
class Mesh:
    """An indexed triangle mesh in object space.

    ``triangles[t] = (i0, i1, i2)``; ``i2`` is the provoking vertex (OpenGL's default
    last-vertex convention), which flat shading uses.
    """

    positions: np.ndarray  # (V, 3) float64
    normals: np.ndarray  # (V, 3) float64, unit
    uvs: np.ndarray  # (V, 2) float64
    triangles: np.ndarray  # (T, 3) int64
    has_uvs: bool = True  # False: an OBJ file gave no texture coordinates (the uvs are 0), so no texture applies

    def __post_init__(self):
        V = len(self.positions)
        if self.normals.shape != (V, 3) or self.uvs.shape != (V, 2):
            raise ValueError("mesh attributes must have one row per vertex")
        if self.triangles.ndim != 2 or self.triangles.shape[1] != 3:
            raise ValueError("triangles must be an (T, 3) index array")
        if len(self.triangles) and (self.triangles.min() < 0 or self.triangles.max() >= V):
            raise ValueError("a triangle index is out of range")


def make_plane(size=(2.0, 2.0), subdivisions: int = 1) -> Mesh:
    """The plane ``y = 0``, ``|x| <= size[0]/2``, ``|z| <= size[1]/2``, normal +y.

    ``uv = (x / size[0] + 1/2, z / size[1] + 1/2)``: u runs along +x, v along +z.
    Each of the ``subdivisions**2`` quads is split along its (0,0)-(1,1) diagonal.
    """
    n = int(subdivisions)
    s = np.linspace(0.0, 1.0, n + 1)
    u, v = np.meshgrid(s, s, indexing="xy")  # v varies along rows (z), u along columns (x)
    uvs = np.stack([u.ravel(), v.ravel()], axis=1)
    positions = np.stack(
        [(uvs[:, 0] - 0.5) * size[0], np.zeros(len(uvs)), (uvs[:, 1] - 0.5) * size[1]], axis=1
    )
    normals = np.tile([0.0, 1.0, 0.0], (len(uvs), 1))
    j, i = np.meshgrid(np.arange(n), np.arange(n), indexing="xy")
    a = (i * (n + 1) + j).ravel()  # (u_j, v_i)
    b, c, d = a + 1, a + n + 2, a + n + 1  # (u_j+1, v_i), (u_j+1, v_i+1), (u_j, v_i+1)
    # counter-clockwise seen from +y
    triangles = np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])
    return Mesh(positions, normals, uvs, triangles.astype(np.int64))


def sphere_point(u, v, radius: float = 1.0) -> np.ndarray:
    """The lab's sphere parametrisation: ``theta = pi v`` from the +y pole, ``phi = 2 pi u``.

    ``p = r (cos(phi) sin(theta), cos(theta), sin(phi) sin(theta))``; the uv seam is on +x.
    """
    theta, phi = np.pi * np.asarray(v), 2.0 * np.pi * np.asarray(u)
    return radius * np.stack(
        [np.cos(phi) * np.sin(theta), np.cos(theta), np.sin(phi) * np.sin(theta)], axis=-1
    )


def sphere_uv(unit_point: np.ndarray) -> np.ndarray:
    """Inverse of :func:`sphere_point` on the unit sphere: ``u in [0, 1)``, ``v in [0, 1]``."""
    x, y, z = unit_point[..., 0], unit_point[..., 1], unit_point[..., 2]
    u = np.mod(np.arctan2(z, x) / (2.0 * np.pi), 1.0)
    v = np.arccos(np.clip(y, -1.0, 1.0)) / np.pi
    return np.stack([u, v], axis=-1)


def make_uv_sphere(radius: float = 1.0, slices: int = 64, stacks: int = 32) -> Mesh:
    """A UV sphere of ``slices x stacks`` quads with analytic normals and uv.

    The seam column is duplicated (u = 0 and u = 1) so uv is continuous on every
    triangle; the two triangles of each pole quad that have zero area are left out,
    so there are ``2 slices (stacks - 1)`` triangles (3968 for 64 x 32).
    """
    u, v = np.meshgrid(np.arange(slices + 1) / slices, np.arange(stacks + 1) / stacks)
    uvs = np.stack([u.ravel(), v.ravel()], axis=1)
    positions = sphere_point(uvs[:, 0], uvs[:, 1], radius)
    normals = sphere_point(uvs[:, 0], uvs[:, 1], 1.0)
    j, i = np.meshgrid(np.arange(slices), np.arange(stacks))
    a = i * (slices + 1) + j  # (theta_i, phi_j)
    b, c, d = a + slices + 1, a + slices + 2, a + 1
    upper = np.stack([a, d, c], -1)[1:].reshape(-1, 3)  # degenerate at the north pole row
    lower = np.stack([a, c, b], -1)[:-1].reshape(-1, 3)  # degenerate at the south pole row
    return Mesh(positions, normals, uvs, np.concatenate([upper, lower]).astype(np.int64))


def load_obj(path: str | Path) -> Mesh:
    """Read a Wavefront OBJ file with ``v``, ``vt``, ``vn`` and ``f`` records.

    Polygons are split into fans (the provoking vertex of each triangle is its last);
    each distinct ``v/vt/vn`` triple becomes one vertex. A face corner may leave out its
    texture coordinate or its normal (``v``, ``v/vt``, ``v//vn``): a missing normal is the
    position's smooth normal, the area-weighted mean of the normals of the triangles
    around it (after the split into fans; counter-clockwise faces face outward); missing texture coordinates are 0, and
    the mesh says so (``has_uvs``) so that no texture is applied to it.
    """
    path = Path(path)
    # Only comments and names may hold other than ASCII: undecodable bytes there do not matter,
    # and in a number they make the record unreadable, which names the line.
    text = path.read_bytes().decode("utf-8-sig", errors="replace")  # -sig: a byte-order mark is not a record
    if (controls := control_characters(text)) > max(16, len(text) // 50):  # a binary file (a case reviewer's was
        # told of 60 bytes of it as its first record)
        raise ValueError(f"{path}: not text ({controls} of its {len(text)} characters are control characters); a "
                         "Wavefront OBJ is a text file: export the mesh as OBJ")  # fmt: skip
    text = text.rstrip("\x1a")  # an old DOS editor's end-of-file byte
    try:
        mesh = _read_obj_plain(text)
        return mesh if mesh is not None else _read_obj_strict(path, text)
    except _MeshError as exc:  # found once the records are read: the file, not a line (a port reviewer's had neither)
        raise ValueError(f"{path}: {exc}") from None


class _MeshError(ValueError):
    """What is wrong with a mesh whose records each read well."""


def control_characters(text: str) -> int:
    """How many characters of ``text`` are control characters (not tab, line breaks, form feed or DOS's end of
    file): more than a few in a file of text say it is not text."""
    return sum(1 for c in text if (c < " " and c not in "\t\n\r\f\v\x1a") or c == "\x7f")


# Line breaks other than \n that str.splitlines honours: a lone \r (an old Mac file) ends a line there too.
_OTHER_LINE_BREAKS = ("\r", "\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029")


def _read_obj_plain(text: str) -> Mesh | None:
    """:func:`load_obj` of a file in the plain form, in bulk: ``v x y z``, ``vt u v``, ``vn x y z`` and
    ``f a/b/c ...`` with positive indices, one space after the tag, comments on lines of their own;
    None for anything else.

    Such a file (what exporters write) gives the same arrays as :func:`_read_obj_strict`, which
    reads every other form and names the line of an error; this path is there for speed (a
    40 000-triangle mesh: several times faster).
    """
    text = text.replace("\r\n", "\n")
    if any(brk in text for brk in _OTHER_LINE_BREAKS):  # where str.splitlines (the strict reader) breaks a line too
        return None
    if "\\" in text:  # a line continued with a backslash, perhaps: for the strict reader
        return None
    rows = {"v ": [], "vt": [], "vn": [], "f ": []}
    other_tags = set()
    for line in text.split("\n"):
        records = rows.get(line[:2])
        if records is not None:
            records.append(line)
        elif line[:1] in ("v", "f") or line[:1].isspace():  # white space first (a no-break space too), a tag alone, ...
            return None
        elif line[:1] != "#":
            other_tags.add(line.split("#", 1)[0].split(" ", 1)[0])
    if not other_tags <= {"", *_OBJ_IGNORED}:  # "x 1 2", "o\tname", ...: the strict reader names the line
        return None
    if any(r[2:3] != " " for tag in ("vt", "vn") for r in rows[tag]):  # "vt\t", "vtx", ...: for the strict reader
        return None
    rows = {tag.strip(): [r[len(tag.strip()) + 1 :] for r in records] for tag, records in rows.items()}
    if not rows["f"] or ("#" in text and any("#" in r for records in rows.values() for r in records)):
        return None
    pos, tex, nrm = (_plain_numbers(rows[tag], n) for tag, n in _OBJ_RECORDS.items())
    if pos is None or tex is None or nrm is None or not np.all(np.any(nrm != 0, axis=1)):
        return None
    if max(np.abs(pos).max(initial=0.0), np.abs(nrm).max(initial=0.0)) > FLOAT32_SQUARABLE:  # the strict reader says
        return None
    faces = [f.split() for f in rows["f"]]
    corners = " ".join(" ".join(f) for f in faces)
    # every corner a/b/c with three fields (none empty): two slashes, none doubled, none at either end
    if "//" in corners or " /" in corners or "/ " in corners or corners[:1] == "/" or corners[-1:] == "/":
        return None
    if not all(c.count("/") == 2 for f in faces for c in f):
        return None
    n = np.array([len(f) for f in faces])
    triples = _parse(corners.replace("/", " "), np.int64, 3 * int(n.sum()))
    if triples is None:
        return None
    triples = triples.reshape(-1, 3) - 1
    if not np.all((triples >= 0) & (triples < [len(pos), len(tex), len(nrm)])) or not np.any(n >= 3):
        return None
    return _mesh_from_records(pos, tex, nrm, triples, n)


def _fans(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each polygon of ``n[f]`` corners as a fan ``(0, k, k + 1)``, ``k = 1 .. n - 2``: the index of every fan
    triangle's first corner among all corners, and its ``k``."""
    fans = np.maximum(n - 2, 0)
    start = np.repeat(np.cumsum(n) - n, fans)
    return start, np.arange(fans.sum()) - np.repeat(np.cumsum(fans) - fans, fans) + 1


def _mesh_from_records(pos, tex, nrm, triples: np.ndarray, n: np.ndarray) -> Mesh:
    """The mesh of OBJ records: ``triples`` (C, 3) the 0-based ``v/vt/vn`` of every face corner, in file
    order (-1 where a corner leaves ``vt`` or ``vn`` out), ``n`` the number of corners of each face.

    Each distinct triple becomes a vertex, numbered in order of first appearance; each polygon
    becomes a fan, corners ``(0, k, k + 1)`` for ``k = 1 .. n - 2``.
    """
    pos, tex, nrm = (np.asarray(a, dtype=np.float64).reshape(-1, k) for a, k in ((pos, 3), (tex, 2), (nrm, 3)))
    start, k = _fans(n)
    has_uvs = bool(np.all(triples[:, 1] >= 0))
    if not has_uvs:  # one more record, (0, 0), for the corners without one
        triples = triples.copy()
        triples[triples[:, 1] < 0, 1] = len(tex)
        tex = np.vstack([tex, np.zeros((1, 2))])
    if np.any(triples[:, 2] < 0):  # the smooth normal of each position, as records after the file's own
        p = pos[triples[:, 0]]
        face = np.cross(p[start + k] - p[start], p[start + k + 1] - p[start])  # twice the area, outward
        smooth, area = np.zeros_like(pos), np.zeros(len(pos))
        for corner in (start, start + k, start + k + 1):
            np.add.at(smooth, triples[corner, 0], face)
            np.add.at(area, triples[corner, 0], np.linalg.norm(face, axis=1))
        missing = np.unique(triples[triples[:, 2] < 0, 0])
        # a vertex on faces of zero area alone is on no face that draws a pixel: any normal will do
        smooth[missing[area[missing] == 0]] = (0.0, 0.0, 1.0)
        cancel = missing[np.all(smooth[missing] == 0, axis=1)]
        if len(cancel):  # faces that draw, whose normals cancel: a face and its reverse
            raise _MeshError(f"the vertex at {pos[cancel[0]].tolist()} has no normal (vn), and the faces around it "
                             "face opposite ways (a face and its reverse, or a polygon that crosses itself, split "
                             "into a fan), so none can be derived: give it a normal, or fix the faces")  # fmt: skip
        triples = triples.copy()
        triples[triples[:, 2] < 0, 2] = len(nrm) + triples[triples[:, 2] < 0, 0]
        nrm = np.vstack([nrm, smooth])
    counts = np.array([len(pos), len(tex), len(nrm)])
    key = (triples[:, 0] * counts[1] + triples[:, 1]) * counts[2] + triples[:, 2] if counts.prod() < 2**62 else triples
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))
    ids, keys = rank[inverse.ravel()], triples[np.sort(first)]
    triangles = np.stack([ids[start], ids[start + k], ids[start + k + 1]], axis=1)
    return Mesh(pos[keys[:, 0]], normalize(nrm[keys[:, 2]]), tex[keys[:, 1]], triangles, has_uvs)


def _plain_numbers(rows: list[str], n: int) -> np.ndarray | None:
    """The records' numbers as an (R, n) array when every record has exactly n, all finite; else None."""
    if not all(len(r.split()) == n for r in rows):
        return None
    values = _parse(" ".join(rows), np.float64, n * len(rows))
    return None if values is None or not np.all(np.isfinite(values)) else values.reshape(len(rows), n)


def _parse(numbers: str, dtype, count: int) -> np.ndarray | None:
    """``count`` numbers separated by white space, parsed in C; None unless the string is exactly that."""
    if not count:
        return np.zeros(0, dtype)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # NumPy warns (and stops) at a token it cannot read
        try:
            values = np.fromstring(numbers, dtype=dtype, sep=" ")
        except (ValueError, DeprecationWarning):
            return None
    return values if len(values) == count else None


def _logical_lines(text: str):
    """``(number, line)`` of each line, a line that ends in a backslash joined with the next (the format's
    continuation; not after a comment): the number is that of its first line."""
    pending, first = "", 0
    for line_no, raw in enumerate(text.splitlines(), 1):
        if not pending:
            first = line_no
        if raw.rstrip().endswith("\\") and "#" not in raw:
            pending += raw.rstrip()[:-1] + " "
            continue
        yield first, pending + raw
        pending = ""
    if pending:
        yield first, pending


def _read_obj_strict(path: Path, text: str) -> Mesh:
    """:func:`load_obj` record by record: any form the format allows, and an error that names the line."""
    pos, tex, nrm, triples, corners_per_face = [], [], [], [], []
    records = {"v": pos, "vt": tex, "vn": nrm}
    for line_no, raw in _logical_lines(text):
        parts = raw.split("#", 1)[0].split()
        if not parts:
            continue
        tag, args = parts[0], parts[1:]
        try:
            if tag in records:
                _read_record(tag, args, records[tag])
            elif tag == "f":
                face = []
                for corner in args:
                    fields = corner.split("/")
                    if len(fields) > 3 or not fields[0] or (len(fields) == 2 and not fields[1]):
                        raise ValueError(f"face corner {corner!r} needs the form v, v/vt, v//vn or v/vt/vn")
                    fields += [""] * (3 - len(fields))
                    face.append([_obj_index(_obj_whole(f, corner), n, tag) if f else -1
                                 for f, n, tag in zip(fields, (len(pos), len(tex), len(nrm)), ("v", "vt", "vn"))])  # fmt: skip
                    if face[-1][2] >= 0 and not any(nrm[face[-1][2]]):
                        raise ValueError(f"vn {face[-1][2] + 1}, which it uses, has length zero: no direction")
                triples += face
                corners_per_face.append(len(face))
            elif tag not in _OBJ_IGNORED:
                raise ValueError(_unknown_record(tag))
        except (ValueError, IndexError) as exc:
            raise ValueError(f"{path}:{line_no}: cannot read {raw.strip()!r}: {exc}") from None
    if not any(n >= 3 for n in corners_per_face):
        short = f" ({len(corners_per_face)} f records, each with fewer than 3 corners)" if corners_per_face else ""
        raise ValueError(f"{path}: no faces found{short}")
    return _mesh_from_records(pos, tex, nrm, np.array(triples, dtype=np.int64), np.array(corners_per_face))


FLOAT32_SQUARABLE = 1e18  # |v|^2 of a longer vector overflows float32 (3.4e38); of a shorter direction, it underflows
_OBJ_RECORDS = {"v": 3, "vt": 2, "vn": 3}  # numbers each record holds (more are ignored: w, a 3rd uv)
# The other keywords of the OBJ format (Wavefront, "Object Files (.obj)", appendix B1 of the Advanced
# Visualizer manual): legal, and ignored here. Any other first word is an error, not silently
# skipped: a typo such as "vnn" or "ff" would drop records and draw another mesh.
_OBJ_IGNORED = ("vp", "cstype", "deg", "bmat", "step", "p", "l", "curv", "curv2", "surf", "parm", "trim", "hole",
                "scrv", "sp", "end", "con", "g", "s", "mg", "o", "bevel", "c_interp", "d_interp", "lod", "usemtl",
                "mtllib", "shadow_obj", "trace_obj", "ctech", "stech", "maplib", "usemap", "call", "csh",
                "res", "bsp", "bzp", "cdc", "cdp")  # fmt: skip  (the last five: the format's older free-form statements)


def _unknown_record(tag: str) -> str:
    near = difflib.get_close_matches(tag.lower(), [*_OBJ_RECORDS, "f", *_OBJ_IGNORED], n=1)  # keywords are lower case
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    return (f"{tag!r} is not an OBJ record{hint}; this reader takes v, vt, vn and f, and skips the format's "
            "other records (o, g, s, usemtl, mtllib, l, p, ...)")  # fmt: skip


def _read_record(tag: str, args: list[str], into: list) -> None:
    n = _OBJ_RECORDS[tag]
    if len(args) < n and not (tag == "vt" and args):  # "vt u" means v = 0 (the OBJ format's default)
        raise ValueError(f"{tag} needs {n} numbers")
    values = [_obj_number(a) for a in (args + ["0"])[:n]]
    if not all(map(math.isfinite, values)):
        raise ValueError(f"{tag} has a value that is not finite")
    if tag in ("v", "vn") and max(map(abs, values)) > FLOAT32_SQUARABLE:  # "v": drawn as "out of view" everywhere
        raise ValueError(f"{tag} has a value beyond {FLOAT32_SQUARABLE:g}, which float32 cannot square (a "
                         f"renderer's lengths overflow); {'scale the mesh down' if tag == 'v' else 'write unit normals'}")  # fmt: skip
    into.append(values)  # a normal of length zero is an error only where a face uses it (_read_obj_strict)


def _obj_number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        comma = "; a decimal comma? write it with a point" if "," in text else ""
        raise ValueError(f"{text!r} is not a number{comma}") from None


def _obj_whole(text: str, corner: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"face corner {corner!r}: indices are whole numbers (1 is the first record)") from None


def _obj_index(i: int, count: int, tag: str = "v") -> int:
    index = i - 1 if i > 0 else count + i
    if not 0 <= index < count:
        raise ValueError(f"{tag} index {i} refers to no {tag} record ({count} before this line)")
    return index


def save_obj(mesh: Mesh, path: str | Path, comment: str = "", digits: int = 9) -> None:
    """Write ``mesh`` as OBJ with one ``v/vt/vn`` index per corner, numbers to ``digits`` significant digits
    (9: every float32 exactly; 17: every float64)."""
    f = f".{digits}g"
    lines = [f"# {c}" for c in comment.splitlines()]
    lines += [f"v {x:{f}} {y:{f}} {z:{f}}" for x, y, z in mesh.positions]
    lines += [f"vt {u:{f}} {v:{f}}" for u, v in mesh.uvs]
    lines += [f"vn {x:{f}} {y:{f}} {z:{f}}" for x, y, z in mesh.normals]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}/{i + 1}" for i in tri) for tri in mesh.triangles]
    Path(path).write_text("\n".join(lines) + "\n")


def make_torus(major: float = 0.7, minor: float = 0.3, slices: int = 48, rings: int = 24) -> Mesh:
    """A torus around the y axis: ``slices`` segments around y, ``rings`` around the tube."""
    u, v = np.meshgrid(np.arange(slices + 1) / slices, np.arange(rings + 1) / rings)
    phi, theta = 2 * np.pi * u.ravel(), 2 * np.pi * v.ravel()
    centre = np.stack([np.cos(phi), np.zeros_like(phi), np.sin(phi)], 1)
    normals = np.cos(theta)[:, None] * centre + np.sin(theta)[:, None] * np.array([0.0, 1.0, 0.0])
    positions = major * centre + minor * normals
    j, i = np.meshgrid(np.arange(slices), np.arange(rings))
    a = i * (slices + 1) + j
    b, c, d = a + slices + 1, a + slices + 2, a + 1
    triangles = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    tri = triangles
    face = np.cross(positions[tri[:, 1]] - positions[tri[:, 0]], positions[tri[:, 2]] - positions[tri[:, 0]])
    flip = np.einsum("ij,ij->i", face, normals[tri].sum(1)) < 0
    triangles[flip] = triangles[flip][:, [0, 2, 1]]
    return Mesh(positions, normals, np.stack([u.ravel(), v.ravel()], 1), triangles.astype(np.int64))


def tessellate(surface: Surface) -> Mesh:
    """The triangle mesh of a case's surface (welded, smooth normals)."""
    if surface.kind == "plane":
        return make_plane(surface.size, surface.subdivisions)
    if surface.kind == "sphere":
        return make_uv_sphere(surface.radius, surface.slices, surface.stacks)
    return load_obj(Path(surface.mesh_path))


def face_normals(mesh: Mesh) -> np.ndarray:
    """Unit face normals in object space, oriented like the mesh's vertex normals.

    A triangle of zero area (which draws nothing) takes the direction of its vertex normals' sum instead.
    """
    p = mesh.positions[mesh.triangles]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    flat = ~np.any(n, axis=1)
    n[flat] = mesh.normals[mesh.triangles[flat]].sum(axis=1)
    n[~np.any(n, axis=1)] = (0.0, 0.0, 1.0)  # vertex normals that cancel too: any direction will do
    n = normalize(n)
    flip = np.einsum("ij,ij->i", n, mesh.normals[mesh.triangles].sum(axis=1)) < 0
    n[flip] *= -1.0
    return n


def unweld_flat(mesh: Mesh) -> Mesh:
    """The mesh flat cases draw: three vertices per triangle, each with the face normal.

    A flat shader is then a Gouraud shader whose lighting varying is declared ``flat``
    (SPEC §2): the provoking (last) vertex carries the triangle's face normal.
    """
    corners = mesh.triangles.ravel()
    n = np.repeat(face_normals(mesh), 3, axis=0)
    tris = np.arange(len(corners), dtype=np.int64).reshape(-1, 3)
    return Mesh(mesh.positions[corners], n, mesh.uvs[corners], tris, mesh.has_uvs)


def translation(t) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = t
    return m


def rotation(axis, degrees: float) -> np.ndarray:
    """Rotation by ``degrees`` about ``axis`` (right-hand rule), as ``glm::rotate``."""
    axis = normalize(np.asarray(axis, dtype=np.float64))
    a = np.radians(degrees)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    m = np.eye(4)
    m[:3, :3] = np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * (k @ k)
    return m


def scaling(s) -> np.ndarray:
    return np.diag([*np.asarray(s, dtype=np.float64), 1.0])


def model_matrix(translate=(0, 0, 0), rotate_axis=(0, 1, 0), rotate_deg=0.0, scale=(1, 1, 1)) -> np.ndarray:
    """``world = T * R * S``: scale first, then rotate, then translate."""
    return translation(translate) @ rotation(rotate_axis, rotate_deg) @ scaling(scale)


def normal_matrix(world: np.ndarray) -> np.ndarray:
    """``worldIT = inverse(transpose(world))``: normals go through it with w = 0."""
    return np.linalg.inv(world.T)
