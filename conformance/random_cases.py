"""Random valid case files, for stress runs of the error model and of a backend.

``conformance random-cases OUT --count N --seed S`` writes ``OUT/r<S>_<k>.toml`` (and the
torus mesh they may use) with cameras, transforms (non-uniform scale included),
materials (zero terms included), exponents from 1 to 1000, point and directional
lights from any side, checker textures with either filter and wrap, and every shading
mode, at 64-160 pixels, each with at least 100 covered pixels and few masked ones.
``conformance run --cases OUT`` then judges any backend on them. They are not
canonical cases: each stresses the model where the canonical ones do not look
(grazing views, thin triangles at outlines, lights behind, odd exponents). The same
seed writes the same files.

``--mesh FILE`` (repeatable) stresses one's own OBJ meshes instead: every case then
shows one of them, with the camera and the light placed around the mesh's centre and
lengths (clip planes included) scaled to its size.

``--extreme`` reaches where float32 runs out: each scene is scaled as a whole by 0.01 to
1000 and moved up to 30 000 from the origin along a random direction, exponents go from
0.05 to 1e5, and checkers to a few hundred texels. A stress review found two gaps of the
error model there that the default ranges never reach (an analytic sphere's outline
under a scale of 0.01; a texture looked up 44 texels off its place at x = 3000).
"""

from __future__ import annotations

import random
import shutil
import tomllib
from pathlib import Path

import numpy as np

from conformance.cases import DEFAULT_MASKED_SHARE_CAP, TAGS, derived_tags, load_case, read_scene
from reference_impl.expectation import mesh_expectation
from reference_impl.geometry import load_obj, model_matrix

MESH = Path(__file__).resolve().parent.parent / "cases" / "meshes" / "torus.obj"
EXPONENTS = (1.0, 2.0, 3.0, 4.0, 5.5, 10.0, 25.0, 31.0, 64.0, 128.0, 200.0, 1000.0)
EXTREME_EXPONENTS = (0.05, 0.5, *EXPONENTS, 5000.0, 1e5)
EXTREME_SCALES = (0.01, 0.1, 1.0, 10.0, 1000.0)  # of the whole scene
EXTREME_OFFSETS = (0.0, 300.0, 3000.0, 30000.0)  # of the whole scene from the origin


def _vec(v, digits: int = 6) -> str:
    return "[" + ", ".join(f"{x:.{digits}g}" for x in v) + "]"


def _unit(r: random.Random) -> list[float]:
    v = [r.gauss(0, 1) for _ in range(3)]
    n = sum(x * x for x in v) ** 0.5
    return [x / n for x in v]


def _rgb(r: random.Random, p_zero: float) -> list[float]:
    return [0.0, 0.0, 0.0] if r.random() < p_zero else [r.uniform(0, 1) for _ in range(3)]


def case_body(r: random.Random, mesh: tuple[str, np.ndarray, float, bool] | None = None, extreme: bool = False) -> str:
    """Everything of a case file but its description and tags.

    ``mesh``: (file name in ``meshes/``, centre of its bounding box, largest distance of a
    vertex from that centre, whether it has texture coordinates); the case then shows that mesh, with the camera and the
    light placed around its centre and lengths scaled to its size. Otherwise a plane, a
    sphere or the shipped torus (centred on the origin, within 1 of it).
    ``extreme``: the ranges of ``--extreme`` (module docstring); the scene is drawn as
    without it, then every position becomes ``k p + T`` and every length ``k`` times longer.
    """
    k, offset = 1.0, np.zeros(3)
    if extreme:  # drawn first, and only then: without --extreme a seed writes the files it always wrote
        k = r.choice(EXTREME_SCALES)
        offset = r.choice(EXTREME_OFFSETS) * np.array(_unit(r))
    kind = r.choice(["plane", "sphere", "sphere", "mesh"]) if mesh is None else "mesh"
    file, centre, size, has_uvs = mesh or (MESH.name, np.zeros(3), 1.0, True)
    width = r.choice([64, 96, 128, 160])
    height = r.choice([width, width, 64, 96, 128])
    eye = _unit(r)
    eye[1] = abs(eye[1]) + (0.3 if kind == "plane" else 0.0)  # a plane is seen from its lit side
    n = sum(x * x for x in eye) ** 0.5
    # outside the largest object: 1.3 x 1.8 + 0.3 sqrt(3) < 3 (times the mesh's size)
    eye = [size * r.uniform(3.0, 6.0) * x / n for x in eye]
    obj = [f'kind = "{kind}"']
    if kind == "plane":
        obj += [f"size = {_vec([r.uniform(1, 5), r.uniform(1, 5)])}", f"subdivisions = {r.randint(1, 8)}"]
    elif kind == "sphere":
        obj += [f"radius = {r.uniform(0.5, 1.3):.4g}", f"slices = {r.choice([8, 16, 32, 64])}",
                f"stacks = {r.choice([4, 8, 16, 32])}"]  # fmt: skip
    else:
        obj += [f'file = "meshes/{file}"']
    translate, axis, degrees = [size * r.uniform(-0.3, 0.3) for _ in range(3)], _unit(r), f"{r.uniform(-180, 180):.4g}"
    scale = [r.uniform(0.5, 1.8) for _ in range(3)] if r.random() < 0.35 else None
    def placed(p) -> str:  # a position of the scene moved as a whole, to enough digits to keep it at 30 000
        return _vec(k * np.asarray(p, dtype=np.float64) + offset, 12 if extreme else 6)

    obj += [f"translate = {placed(translate)}", f"rotate_axis = {_vec(axis)}", f"rotate_deg = {degrees}"]
    if scale or k != 1.0:
        obj.append(f"scale = {_vec(k * np.asarray(scale or (1.0, 1.0, 1.0)))}")
    # the object's centre in the world: what the camera looks at and the light is placed around
    around = np.zeros(3) if mesh is None else (  # the shipped objects: exactly as before --mesh existed
        model_matrix(translate, axis, float(degrees), scale or (1, 1, 1)) @ np.append(centre, 1.0))[:3]
    material = [f"Ka = {_vec(_rgb(r, 0.1))}", f"Kd = {_vec(_rgb(r, 0.1))}", f"Ks = {_vec(_rgb(r, 0.2))}",
                f"specular_power = {r.choice(EXTREME_EXPONENTS if extreme else EXPONENTS)}"]  # fmt: skip
    if r.random() < 0.5:
        light = ['kind = "point"',
                 f"position = {placed(around + [size * x * r.uniform(1.2, 5) for x in _unit(r)])}"]  # fmt: skip
    else:
        light = ['kind = "directional"', f"direction = {_vec(_unit(r))}"]
    light += [f"La = {_vec(_rgb(r, 0.1))}", f"Ld = {_vec(_rgb(r, 0.1))}", f"Ls = {_vec(_rgb(r, 0.1))}"]
    camera = [f"eye = {placed(around + eye)}",
              f"target = {placed(around + [size * r.uniform(-0.2, 0.2) for _ in range(3)])}",
              f"fov_y = {r.uniform(30, 70):.4g}", f"width = {width}", f"height = {height}"]  # fmt: skip
    if mesh is not None or k != 1.0:  # the default clip planes (0.1, 100) are for objects of size 1
        camera += [f"near = {0.1 * size * k:.6g}", f"far = {100 * size * k:.6g}"]
    sections = [
        f'shading = "{r.choice(["phong", "gouraud", "flat"])}"',
        "[camera]\n" + "\n".join(camera),
        "[object]\n" + "\n".join(obj),
        "[material]\n" + "\n".join(material),
        "[light]\n" + "\n".join(light),
    ]  # fmt: skip
    if r.random() < 0.35 and (kind != "mesh" or has_uvs):  # the draw first: the same seed, the same files
        colors = [_vec([r.uniform(0, 1) for _ in range(3)]) for _ in range(2)]
        cells = 200 if extreme else 12
        sections.append("[texture]\n" + "\n".join([
            'kind = "checker"', f"cells = [{r.randint(1, cells)}, {r.randint(1, cells)}]", f"colors = [{colors[0]}, {colors[1]}]",
            f"texels_per_cell = {r.choice([1, 1, 2, 4])}", f'filter = "{r.choice(["nearest", "linear"])}"',
            f'wrap = "{r.choice(["repeat", "clamp"])}"',
        ]))  # fmt: skip
    if r.random() < 0.3:  # drawn last, so every earlier draw of a seed is as before; a port engineer's ignored it
        sections[0] += f"\nbackground = {_vec([r.uniform(0, 1) for _ in range(3)])}"
    return "\n\n".join(sections) + "\n"


def write_random_cases(out: Path, count: int, seed: int, meshes: list[Path] = (), extreme: bool = False) -> list[Path]:
    """Write ``count`` valid random cases to ``out``; the same seed writes the same files.

    ``meshes``: OBJ files to show instead of the shipped objects (copied to ``out/meshes``).
    ``extreme``: the wider ranges of ``--extreme`` (module docstring).
    A file that cannot be read raises ``ValueError`` with the line and what is wrong.
    """
    out = Path(out)
    (out / "meshes").mkdir(parents=True, exist_ok=True)
    own = []
    for k, src in enumerate(map(Path, meshes)):
        obj = load_obj(src)
        positions = obj.positions
        centre = (positions.min(axis=0) + positions.max(axis=0)) / 2
        size = float(np.sqrt(((positions - centre) ** 2).sum(axis=1).max()))
        if not size > 0:
            raise ValueError(f"{src}: every vertex is at the same point")
        name = f"m{k}_{src.name}"  # two files of the same name from different folders stay apart
        shutil.copyfile(src, out / "meshes" / name)
        own.append((name, centre, size, obj.has_uvs))
    if not own:
        shutil.copyfile(MESH, out / "meshes" / MESH.name)
    r = random.Random(seed)
    paths = []
    for k in range(count):
        path = out / f"r{seed}_{k:03d}.toml"
        description = f'description = """Random case {k} of seed {seed} (conformance random-cases): a stress."""'
        for _ in range(100):  # a draw that shows too little of the object is drawn again
            body = case_body(r, r.choice(own) if own else None, extreme)
            scene, _ = read_scene(path, tomllib.loads(f"{description}\ntags = []\n{body}"))
            if judges_enough(scene):
                break
        else:
            raise RuntimeError(f"100 random draws in a row judged too few pixels (seed {seed}, case {k})")
        tags = ", ".join(f'"{t}"' for t in TAGS if t in derived_tags(scene))
        path.write_text(f"{description}\ntags = [{tags}]\n{body}", encoding="utf-8")
        load_case(path)  # validates the file as written
        paths.append(path)
    return paths


def judges_enough(scene) -> bool:
    """At least 100 covered pixels, at most half the masked share a case may have: a verdict on the shading."""
    exp = mesh_expectation(scene)
    covered = int(np.count_nonzero(exp.coverage))
    return covered >= 100 and np.count_nonzero(exp.mask[exp.coverage]) <= covered * DEFAULT_MASKED_SHARE_CAP / 2
