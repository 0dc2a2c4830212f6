"""Cases exported for a port outside Python, and the float images it renders back (SPEC §1, ``images``).

``conformance export --out DIR`` writes, per case, everything a renderer needs in plain
formats, and ``conformance run --backend images --images DIR`` judges the images the
port wrote to ``DIR/renders/``::

    DIR/manifest.json            schema, and each case's content hash and folder
    DIR/CASE/case.json           camera, matrices, material, light, texture, shading, background
    DIR/CASE/mesh.obj            the very triangles to draw (object space; v/vt/vn per corner)
    DIR/CASE/texture.pfm         the texels (float RGB), when the case has a texture
    DIR/renders/CASE.pfm         what the port writes: (H, W) float RGB, linear (or CASE.npy)

PFM (``PF``, little-endian float32) stores the bottom row first, as ``glReadPixels``
returns it and as GL's texture coordinate ``v = 0`` lies: a GL port writes its
read-back as is. A ``.npy`` render has row 0 at the top. 8-bit images cannot hold the
precision that is judged (tolerances of about 1e-5), so only float images are read.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from conformance.cases import Case
from reference_impl.camera import projection_matrix, view_matrix
from reference_impl.expectation import drawn_mesh, mvp_matrix
from reference_impl.geometry import normal_matrix, save_obj

SCHEMA = "conformance-export/1"
RENDERS = "renders"


def write_pfm(path: Path, image: np.ndarray) -> None:
    """``image`` (H, W, 3), row 0 at the top, as a colour PFM (bottom row first, little-endian float32)."""
    image = np.asarray(image, dtype="<f4")
    h, w = image.shape[:2]
    path.write_bytes(f"PF\n{w} {h}\n-1.0\n".encode() + np.ascontiguousarray(image[::-1]).tobytes())


def read_pfm(path: Path) -> np.ndarray:
    """A colour PFM as (H, W, 3) float32, row 0 at the top; ``ValueError`` says what is wrong (not naming the file)."""
    data = path.read_bytes()
    tokens, i = [], 0  # PF|Pf, width, height, scale; one white-space character ends the header
    while len(tokens) < 4:
        while data[i : i + 1].isspace():
            i += 1
        j = i
        while j < len(data) and not data[j : j + 1].isspace():
            j += 1
        if j == i:
            raise ValueError("not a PFM file (its header ends early)")
        if data[i : i + 1] == b"#" and tokens:  # some writers' habit from PPM
            raise ValueError("its header holds a comment (a line starting with #), which PFM has not: write PF, "
                             "then the width and height, then the scale, each on a line")  # fmt: skip
        tokens.append(data[i:j])
        i = j
    kind, width, height, scale = tokens
    offset = i + 2 if data[i : i + 2] == b"\r\n" else i + 1  # a header written in text mode on Windows
    if kind == b"Pf":
        raise ValueError("a grey PFM (Pf); write colour, PF")
    if kind != b"PF":
        raise ValueError(f"not a PFM file (it starts with {kind[:8]!r}, not PF)")
    try:
        w, h, s = int(width), int(height), float(scale)
    except ValueError:
        raise ValueError("a PFM header of width, height and scale cannot be read") from None
    if not (w > 0 and h > 0 and s != 0 and np.isfinite(s)):
        raise ValueError(f"a PFM header says {w} x {h} with scale {s}: a size and a non-zero scale are needed")
    if len(data) - offset != 4 * w * h * 3:
        raise ValueError(f"holds {len(data) - offset} bytes of pixels, its header says {w} x {h} x 3 float32 "
                         f"({4 * w * h * 3} bytes)")  # fmt: skip
    values = np.frombuffer(data, dtype="<f4" if s < 0 else ">f4", offset=offset)
    swapped = values.view(values.dtype.newbyteorder())  # the same bytes read the other way
    if _looks_like_colours(swapped) and not _looks_like_colours(values):  # a port engineer's mismatched scale sign
        order, sign = ("big", "1.0") if s < 0 else ("little", "-1.0")
        raise ValueError(f"its values read as {order}-endian, but its scale {scale.decode()} says otherwise: write "
                         f"the scale as {sign} for {order}-endian float32 (negative: little-endian, positive: big)")  # fmt: skip
    return values.reshape(h, w, 3)[::-1].astype(np.float32)


def _looks_like_colours(values: np.ndarray) -> bool:
    """Whether float32 values look like a linear image: almost all finite, none beyond +-1e4, not all tiny (a
    float read with the wrong byte order is NaN, huge or denormal-small for most bit patterns; a render's few
    NaN pixels are the judge's to tell)."""
    with np.errstate(invalid="ignore", over="ignore"):
        v = values.astype(np.float64)
    finite = np.isfinite(v)
    v = v[finite]
    return bool(finite.mean() > 0.99 and np.abs(v).max(initial=0.0) <= 1e4 and
                ((np.abs(v) >= 1e-30) | (v == 0)).mean() > 0.99)  # fmt: skip


def export_cases(cases: list[Case], out: Path) -> Path:
    """Write every case for a port (see the module notes); returns the manifest's path.

    Exporting into a folder again keeps each unchanged case's export time, and gives a
    changed case a new one: a render older than its case's export is of another version.
    """
    out.mkdir(parents=True, exist_ok=True)
    (out / RENDERS).mkdir(exist_ok=True)
    try:
        before = json.loads((out / "manifest.json").read_text()).get("cases", {})
    except (OSError, ValueError):
        before = {}
    manifest = {"schema": SCHEMA, "renders": f"{RENDERS}/CASE.pfm (or CASE.npy)", "cases": {}}
    for case in cases:
        folder = out / case.name
        folder.mkdir(exist_ok=True)
        scene = case.scene
        save_obj(drawn_mesh(scene), folder / "mesh.obj", f"case {case.name} (hash {case.hash}): the triangles to draw",
                 digits=17)  # fmt: skip
        texture = None
        if not scene.texture.is_white:
            write_pfm(folder / "texture.pfm", scene.texture.texels[::-1])  # texel row 0 first in the file: v = 0
            texture = {"file": "texture.pfm", "filter": scene.texture.filter, "wrap": scene.texture.wrap}
        cam, light, m = scene.camera, scene.light, scene.material
        described = {
            "schema": SCHEMA, "case": case.name, "hash": case.hash, "description": case.description,
            "shading": scene.shading, "width": cam.width, "height": cam.height,
            "background": [float(c) for c in scene.background],
            "camera": {"eye": list(map(float, cam.eye)), "target": list(map(float, cam.target)),
                       "up": list(map(float, cam.up)), "fov_y_degrees": float(cam.fov_y), "near": float(cam.near),
                       "far": float(cam.far)},
            # 4x4, row-major, for column vectors (p' = M p), as GLSL's M * v
            "matrices": {"world": scene.world.tolist(), "worldIT": normal_matrix(scene.world).tolist(),
                         "view": view_matrix(cam).tolist(), "proj": projection_matrix(cam).tolist(),
                         "MVP": mvp_matrix(scene).tolist()},
            "light": {"kind": light.kind, **({"position": list(map(float, light.position))} if light.kind == "point"
                      else {"direction_travelled": list(map(float, light.direction))}),
                      "La": list(map(float, light.La)), "Ld": list(map(float, light.Ld)), "Ls": list(map(float, light.Ls))},
            "material": {"Ka": list(map(float, m.Ka)), "Kd": list(map(float, m.Kd)), "Ks": list(map(float, m.Ks)),
                         "specular_power": float(m.specular_power)},
            "mesh": "mesh.obj", "texture": texture, "render_to": f"../{RENDERS}/{case.name}.pfm",
        }  # fmt: skip
        (folder / "case.json").write_text(json.dumps(described, indent=1) + "\n")
        old = before.get(case.name) if isinstance(before, dict) else None
        same = isinstance(old, dict) and old.get("hash") == case.hash and isinstance(old.get("exported"), (int, float))
        manifest["cases"][case.name] = {"hash": case.hash, "folder": case.name, "case_file": str(case.path.resolve()),
                                        "exported": old["exported"] if same else time.time()}  # fmt: skip
    path = out / "manifest.json"
    path.write_text(json.dumps(manifest, indent=1) + "\n")
    return path
