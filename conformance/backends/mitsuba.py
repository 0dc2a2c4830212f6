"""Mitsuba 3 as a backend: a ray tracer running the lab's model as a Dr.Jit integrator.

- against ``mesh``: the very triangles the GL backend draws
  (:func:`reference_impl.expectation.drawn_mesh`, in world space), as an ``mi.Mesh``;
  Phong, Gouraud and flat shading as the case says (see :mod:`.mitsuba_integrator`);
- against ``analytic``: Mitsuba's own analytic shapes, a ``rectangle`` for the plane
  and a ``sphere`` for the sphere (inside an ``instance``, because the sphere plugin
  itself keeps only a centre and a radius and so cannot be an ellipsoid), shaded per
  pixel whatever the case's mode, as the analytic expectation is.

Variant: ``llvm_ad_rgb`` when a libLLVM >= 17 is usable, else ``scalar_rgb`` on one
thread. Dr.Jit aborts the whole process on Debian's LLVM 15/16, so the LLVM variant is
first tried in a short subprocess and the answer cached. ``CONFORMANCE_MITSUBA_VARIANT``
(or the option ``variant=...``) forces a variant. Mitsuba is imported only when the
backend is first asked for, never by importing this module.
"""

from __future__ import annotations

import glob
import importlib.metadata
import importlib.util
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from conformance.backends.base import Availability, Backend, BackendError, Render, register
from conformance.cases import Case

VARIANT_ENV = "CONFORMANCE_MITSUBA_VARIANT"
CACHE_ENV = "CONFORMANCE_DRJIT_CACHE_DIR"
LLVM_VARIANT, SCALAR_VARIANT = "llvm_ad_rgb", "scalar_rgb"
VARIANTS = (LLVM_VARIANT, SCALAR_VARIANT)
MIN_LLVM = 17
PROBE_TIMEOUT = 180.0
_LLVM_DIRS = (
    "/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib", "/usr/local/lib",
    "/usr/lib/llvm-*/lib", "/opt/homebrew/opt/llvm/lib", "/usr/local/opt/llvm/lib",
)  # fmt: skip

# Maps a local shape frame onto the lab's object frame. Both are reflections (det < 0),
# chosen so that Mitsuba's own uv *is* the lab's uv; normals go through the inverse
# transpose in Mitsuba as in the lab, so they stay outward (checked in the tests).
#   sphere: Mitsuba's pole is local +z, its seam +x, u = atan2(y, x) / 2pi, v = acos(z) / pi;
#           lab (x, y, z) = local (x, z, y) gives u = atan2(z, x) / 2pi, v = acos(y) / pi.
_SPHERE_FRAME = np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])


def _rectangle_frame(size) -> np.ndarray:
    """Mitsuba's rectangle ([-1, 1]^2 in xy, normal +z, uv = (x + 1, y + 1) / 2) onto the lab's plane.

    lab (x, y, z) = (sx/2 * lx, lz, sz/2 * ly): uv = (x/sx + 1/2, z/sz + 1/2), normal +y.
    """
    sx, sz = size
    return np.array([[sx / 2, 0, 0, 0], [0, 0, 1.0, 0], [0, sz / 2, 0, 0], [0, 0, 0, 1.0]])


# --------------------------------------------------------------------------------------
# Where things live: the kernel cache and the LLVM library
# --------------------------------------------------------------------------------------
def kernel_cache_dir() -> Path:
    """``CONFORMANCE_DRJIT_CACHE_DIR``, else ``DRJIT_CACHE_DIR`` if the user set one, else ours."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    if os.environ.get("DRJIT_CACHE_DIR"):
        return Path(os.environ["DRJIT_CACHE_DIR"]).expanduser()
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "shading-conformance" / "drjit"


def _llvm_major(path: str) -> int | None:
    """19 for libLLVM-19.so, libLLVM.so.19.1 or /usr/lib/llvm-19/lib/libLLVM.so.1 (whose .1 is an ABI number)."""
    name = os.path.basename(path)
    m = (re.match(r"libLLVM-(\d+)", name) or re.match(r"libLLVM\.so\.(\d+)\.\d+", name)
         or re.search(r"llvm-(\d+)", path))  # fmt: skip
    return int(m.group(1)) if m else None


def llvm_candidates() -> list[tuple[str, int | None]]:
    """libLLVM shared objects on this machine, newest first: (path, major version or None)."""
    seen, found = set(), []
    for d in _LLVM_DIRS:
        for pattern in ("libLLVM*.so*", "libLLVM*.dylib"):
            for path in sorted(glob.glob(os.path.join(d, pattern))):
                real = os.path.realpath(path)
                if real in seen or not os.path.isfile(real):
                    continue
                seen.add(real)
                found.append((path, _llvm_major(path) or _llvm_major(real)))
    found.sort(key=lambda pv: -(pv[1] or 0))
    return found


_PROBE = r"""
import json, sys
import drjit as dr
import mitsuba as mi
mi.set_variant("llvm_ad_rgb")
out = {"llvm": list(dr.detail.llvm_version())}
if out["llvm"][0] >= __MIN_LLVM__:
    Float = dr.llvm.ad.Float
    x = Float([0.25, 0.5, 2.0])
    y = dr.clip(dr.power(x, dr.opaque(Float, 3.0)), 0.0, 1.0) + dr.minimum(x, 1.0) + dr.maximum(x, 0.5)
    out["check"] = [float(c) for c in y]  # compiles and runs a kernel: min/max abort on LLVM 15/16
print("LAB-PROBE " + json.dumps(out))
""".replace("__MIN_LLVM__", str(MIN_LLVM))
_PROBE_ANSWER = [0.25**3 + 0.25 + 0.5, 0.5**3 + 0.5 + 0.5, 1.0 + 1.0 + 2.0]


def _versions() -> dict:
    out = {}
    for pkg in ("mitsuba", "drjit"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def probe_llvm(path: str, cache: Path | None = None) -> dict:
    """Try ``llvm_ad_rgb`` with the libLLVM at ``path`` in a subprocess; cached per library and version.

    Returns ``{"ok": bool, "llvm": [major, minor, patch] or None, "reason": str}``.
    """
    try:
        st = os.stat(path)
    except OSError as exc:
        return {"ok": False, "llvm": None, "reason": f"{path}: {exc.strerror}"}
    key = json.dumps([os.path.realpath(path), st.st_size, st.st_mtime_ns, _versions(), sys.version.split()[0]])
    cache_file = (cache or kernel_cache_dir()) / "llvm-probe.json"
    try:
        known = json.loads(cache_file.read_text())
    except (OSError, ValueError):
        known = {}
    if key in known:
        return known[key]
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=path, DRJIT_CACHE_DIR=str(cache or kernel_cache_dir()))
    try:
        proc = subprocess.run([sys.executable, "-P", "-c", _PROBE], env=env, capture_output=True, text=True,
                              timeout=PROBE_TIMEOUT, check=False)  # fmt: skip
    except subprocess.TimeoutExpired:
        return {
            "ok": False,
            "llvm": None,
            "reason": f"the LLVM probe with {path} did not finish in {PROBE_TIMEOUT:.0f} s",
        }
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("LAB-PROBE ")), None)
    if proc.returncode != 0 or line is None:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1][:300]
        result = {"ok": False, "llvm": None,
                  "reason": f"llvm_ad_rgb with {path} failed in a test process (exit {proc.returncode}): {tail}"}  # fmt: skip
    else:
        data = json.loads(line[len("LAB-PROBE ") :])
        version = data["llvm"]
        ok = version[0] >= MIN_LLVM
        reason = "" if ok else f"{path} is LLVM {'.'.join(map(str, version))}, Dr.Jit needs >= {MIN_LLVM}"
        if ok and not np.allclose(data.get("check", []), _PROBE_ANSWER, rtol=1e-6, atol=0):
            ok, reason = False, f"llvm_ad_rgb with {path} computed {data.get('check')} instead of {_PROBE_ANSWER}"
        result = {"ok": ok, "llvm": version, "reason": reason}
    known[key] = result
    try:
        cache_file.parent.mkdir(parents=True, exist_ok=True)
        cache_file.write_text(json.dumps(known, indent=1))
    except OSError:
        pass
    return result


def choose_llvm() -> tuple[str | None, dict]:
    """The libLLVM to use (or None) and the probe's answer (its ``reason`` says why not)."""
    user = os.environ.get("DRJIT_LIBLLVM_PATH")
    if user:
        return user, probe_llvm(user)
    candidates = llvm_candidates()
    usable = [(p, v) for p, v in candidates if v is None or v >= MIN_LLVM]
    if not usable:
        have = ", ".join(f"{os.path.basename(p)}" for p, _ in candidates) or "none"
        return None, {"ok": False, "llvm": None, "reason": f"no libLLVM >= {MIN_LLVM} found (found: {have}); "
                      "install one (Debian: apt install libllvm19) or set DRJIT_LIBLLVM_PATH"}  # fmt: skip
    failures = []
    for path, _ in usable:
        result = probe_llvm(path)
        if result["ok"]:
            return path, result
        failures.append(result["reason"])
    return None, {"ok": False, "llvm": None, "reason": "; ".join(failures)}


# --------------------------------------------------------------------------------------
# Mitsuba, loaded once per process
# --------------------------------------------------------------------------------------
_RUNTIME: dict = {}


def _load_mitsuba():
    """Import Dr.Jit and Mitsuba with the kernel cache in our folder (first call only)."""
    if "mi" not in _RUNTIME:
        if importlib.util.find_spec("mitsuba") is None or importlib.util.find_spec("drjit") is None:
            raise ImportError("mitsuba and drjit are not installed (pip install mitsuba drjit)")
        cache = kernel_cache_dir()
        if "drjit" not in sys.modules:  # Dr.Jit reads these when it starts
            cache.mkdir(parents=True, exist_ok=True)
            os.environ["DRJIT_CACHE_DIR"] = str(cache)
        import drjit as dr
        import mitsuba as mi

        _RUNTIME.update(mi=mi, dr=dr, cache=os.environ.get("DRJIT_CACHE_DIR", str(Path.home() / ".drjit")),
                        default_threads=None)  # fmt: skip
    return _RUNTIME["mi"], _RUNTIME["dr"]


def _init_variant(requested: str | None, source: str) -> dict:
    """Select the variant; returns what environment() reports. Never aborts the process."""
    key = ("variant", requested)
    if key in _RUNTIME:
        return _RUNTIME[key]
    info = {"variant": None, "llvm": None, "llvm_library": None, "llvm_reason": ""}
    if requested == SCALAR_VARIANT:
        info["llvm_reason"] = f"{source} asks for {SCALAR_VARIANT}"
        path = None
    else:
        path, probe = (_RUNTIME["llvm_path"], _RUNTIME["llvm_probe"]) if "llvm_probe" in _RUNTIME else choose_llvm()
        _RUNTIME["llvm_path"], _RUNTIME["llvm_probe"] = path, probe
        if path and probe["ok"]:
            os.environ["DRJIT_LIBLLVM_PATH"] = path  # read when Dr.Jit's LLVM backend starts
        else:
            info["llvm_reason"] = probe["reason"]
    mi, dr = _load_mitsuba()
    if _RUNTIME["default_threads"] is None:
        _RUNTIME["default_threads"] = dr.thread_count()
    if path and _RUNTIME["llvm_probe"]["ok"] and requested != SCALAR_VARIANT:
        try:
            mi.set_variant(LLVM_VARIANT)
            version = tuple(dr.detail.llvm_version())
        except Exception as exc:  # noqa: BLE001 - any failure means: use the fallback
            version, info["llvm_reason"] = None, f"{LLVM_VARIANT} could not start: {exc}"
        if version and version[0] >= MIN_LLVM:
            info.update(variant=LLVM_VARIANT, llvm=".".join(map(str, version)), llvm_library=path)
        elif version:
            info["llvm_reason"] = f"Dr.Jit loaded LLVM {'.'.join(map(str, version))}; it needs >= {MIN_LLVM}"
    if info["variant"] is None:
        if requested == LLVM_VARIANT:
            info["llvm_reason"] += f" ({source} asked for {LLVM_VARIANT}: falling back to {SCALAR_VARIANT})"
        mi.set_variant(SCALAR_VARIANT)
        info["variant"] = SCALAR_VARIANT
    from conformance.backends import mitsuba_integrator

    mitsuba_integrator.register()
    _RUNTIME[key] = info
    return info


# --------------------------------------------------------------------------------------
# The backend
# --------------------------------------------------------------------------------------
@register
class MitsubaBackend(Backend):
    name = "mitsuba"
    expectations = ("mesh", "analytic")
    watertight = False  # measured: a ray can slip between two triangles within ~1e-3 px of their edge
    world_coordinates = True  # the mesh's vertices, the eye and the instance's to_world, in float32

    def __init__(self, variant: str | None = None):
        if variant:
            self._requested, self._source = variant, f"the option variant={variant!r}"
        elif os.environ.get(VARIANT_ENV):
            self._requested = os.environ[VARIANT_ENV]
            self._source = f"{VARIANT_ENV}={self._requested}"
        else:
            self._requested, self._source = None, "auto"
        self._info: dict | None = None
        self._error: str | None = None
        self._fatal = False  # a variant name that does not exist: the user must fix it

    # -- contract ------------------------------------------------------------------------
    def _ensure(self) -> dict:
        if self._info is None and self._error is None:
            if self._requested not in (None, *VARIANTS):
                self._error = (f"unknown Mitsuba variant {self._requested!r} from {self._source}; "
                               f"use {' or '.join(VARIANTS)}")  # fmt: skip
                self._fatal = True
            else:
                try:
                    self._info = _init_variant(self._requested, self._source)
                except ImportError as exc:
                    self._error = str(exc)
                except Exception as exc:  # noqa: BLE001 - reported as unavailable, with the reason
                    self._error = f"Mitsuba could not start: {type(exc).__name__}: {exc}"
        if self._error:
            raise BackendError(self._error)
        return self._info

    def availability(self) -> Availability:
        try:
            self._ensure()
        except BackendError as exc:
            return Availability(False, str(exc), fatal=self._fatal)
        return Availability(True)

    @property
    def variant(self) -> str:
        return self._ensure()["variant"]

    def _activate(self):
        """Make this backend's variant current (another backend in the process may have switched)."""
        info = self._ensure()
        mi, dr = _load_mitsuba()
        if mi.variant() != info["variant"]:
            mi.set_variant(info["variant"])
        # A Python integrator on scalar_rgb holds the GIL per ray: more threads only fight over it.
        threads = 1 if info["variant"] == SCALAR_VARIANT else _RUNTIME["default_threads"]
        if dr.thread_count() != threads:
            dr.set_thread_count(threads)
        return mi, dr

    def environment(self) -> dict:
        info = self._ensure()
        mi, dr = self._activate()
        env = {
            "mitsuba": mi.__version__,
            "drjit": dr.__version__,
            "variant": info["variant"],
            "variant_source": self._source,
            "llvm": info["llvm"] or f"not used: {info['llvm_reason']}",
            "threads": dr.thread_count(),
            "kernel_cache": _RUNTIME["cache"],
            "integrator": "lab_phong (conformance/backends/mitsuba_integrator.py)",
        }
        if info["llvm_library"]:
            env["llvm_library"] = info["llvm_library"]
        return env

    def render(self, case: Case, expectation: str) -> Render:
        mi, _ = self._activate()
        try:
            t0 = time.perf_counter()
            scene = _load_quietly(mi, scene_dict(case, expectation))
            scene.integrator().prepare(scene, force=True)
            t1 = time.perf_counter()
            first = np.array(mi.render(scene, spp=1), dtype=np.float32)
            t2 = time.perf_counter()
            image = np.array(mi.render(scene, spp=1), dtype=np.float32)
            t3 = time.perf_counter()
        except Exception as exc:  # Mitsuba raises RuntimeError, TypeError, ...
            raise BackendError(f"Mitsuba ({self.variant}) failed on {case.name}/{expectation}: "
                               f"{type(exc).__name__}: {exc}") from exc  # fmt: skip
        shading = case.scene.shading if expectation == "mesh" else "phong"
        info = {
            "variant": self.variant,
            "geometry": "mi.Mesh of the drawn triangles" if expectation == "mesh" else _analytic_name(case),
            "shading": shading,
            "repeat_identical": bool(np.array_equal(first, image)),
        }
        seconds = {"scene_build": t1 - t0, "first_render": t2 - t1, "render": t3 - t2}
        return Render(np.ascontiguousarray(image[..., :3]), seconds, info)


def _load_quietly(mi, d: dict):
    """``mi.load_dict``; on scalar variants without the warning that Python integrators are slow there."""
    if not mi.variant().startswith("scalar"):
        return mi.load_dict(d)
    level = mi.log_level()
    mi.set_log_level(mi.LogLevel.Error)
    try:
        return mi.load_dict(d)
    finally:
        mi.set_log_level(level)


def _analytic_name(case: Case) -> str:
    if case.scene.surface.kind == "plane":
        return "Mitsuba rectangle"
    return "Mitsuba sphere in an instance (to_world = world)"


# --------------------------------------------------------------------------------------
# Scene description
# --------------------------------------------------------------------------------------
def _list(v) -> list[float]:
    return [float(c) for c in np.asarray(v, dtype=np.float64)]


def integrator_dict(scene, shading: str) -> dict:
    """The ``lab_phong`` integrator for a case's light, material, camera and texture."""
    m, light = scene.material, scene.light
    d = {
        "type": "lab_phong",
        "shading": shading,
        "eye": _list(scene.camera.eye),
        "La": _list(light.La), "Ld": _list(light.Ld), "Ls": _list(light.Ls),
        "Ka": _list(m.Ka), "Kd": _list(m.Kd), "Ks": _list(m.Ks),
        "specular_power": float(m.specular_power),
        "background": _list(scene.background),
    }  # fmt: skip
    if light.kind == "point":
        d["light_position"] = _list(light.position)
    else:
        d["light_direction"] = _list(light.direction)
    if not scene.texture.is_white:
        d["texture"] = texture_dict(scene.texture)
    return d


def texture_dict(texture) -> dict:
    """A raw float32 bitmap: no sRGB decoding, the case's filter and wrap mode, no mipmaps."""
    import mitsuba as mi

    texels = np.ascontiguousarray(texture.texels[..., :3], dtype=np.float32)
    return {
        "type": "bitmap",
        # a Bitmap, not a TensorXf: a tensor of 3 rows makes nanobind try (and print that it failed)
        # to read it as a colour first
        "bitmap": mi.Bitmap(texels),
        "raw": True,
        "filter_type": "bilinear" if texture.filter == "linear" else "nearest",
        "wrap_mode": texture.wrap,  # "repeat" | "clamp": the same words in Mitsuba
    }


def sensor_dict(camera) -> dict:
    """A pinhole camera with GL's vertical fov and look-at, sampled exactly at pixel centres."""
    import mitsuba as mi

    return {
        "type": "perspective",
        "fov": float(camera.fov_y),
        "fov_axis": "y",
        "near_clip": float(camera.near),
        "far_clip": float(camera.far),
        "to_world": mi.ScalarTransform4f().look_at(
            origin=_list(camera.eye), target=_list(camera.target), up=_list(camera.up)
        ),
        "sampler": {"type": "stratified", "sample_count": 1, "jitter": False},
        "film": {
            "type": "hdrfilm",
            "width": int(camera.width),
            "height": int(camera.height),
            "pixel_format": "rgba",
            "component_format": "float32",
            "rfilter": {"type": "box"},
        },
    }


def mesh_shape(scene):
    """``drawn_mesh(scene)`` in world space as an ``mi.Mesh`` (normals through inverse(transpose(world)))."""
    import mitsuba as mi

    from reference_impl.expectation import drawn_mesh
    from reference_impl.geometry import normal_matrix

    mesh = drawn_mesh(scene)
    world = np.asarray(scene.world, dtype=np.float64)
    positions = mesh.positions @ world[:3, :3].T + world[:3, 3]
    normals = mesh.normals @ normal_matrix(world)[:3, :3].T  # not re-normalised, as the lab's vertex shader
    shape = mi.Mesh("lab_mesh", len(positions), len(mesh.triangles), has_vertex_normals=True,
                    has_vertex_texcoords=True)  # fmt: skip
    params = mi.traverse(shape)
    floats, ints = type(params["vertex_positions"]), type(params["faces"])  # ArrayXf/ArrayXu on scalar variants
    params["vertex_positions"] = floats(positions.astype(np.float32).ravel())
    params["vertex_normals"] = floats(normals.astype(np.float32).ravel())
    params["vertex_texcoords"] = floats(mesh.uvs.astype(np.float32).ravel())
    params["faces"] = ints(mesh.triangles.astype(np.uint32).ravel())
    params.update()  # all four at once: positions alone would make Mitsuba recompute the normals
    return shape


def analytic_shapes(scene) -> dict:
    """Mitsuba's analytic rectangle or sphere placed by ``world`` (see the frames above)."""
    import mitsuba as mi

    world = np.asarray(scene.world, dtype=np.float64)
    surface = scene.surface
    if surface.kind == "plane":
        m = world @ _rectangle_frame(surface.size)
        return {"lab_plane": {"type": "rectangle", "to_world": mi.ScalarTransform4f(m.tolist())}}
    if surface.kind == "sphere":
        # The sphere plugin keeps only centre and radius (a non-uniform to_world gives a
        # round sphere and a warning): an instance applies any affine map, normals included.
        # The radius stays the sphere's own: folded into the instance as a scale, it would
        # give the rays a length 1/r in the sphere's frame, and Mitsuba's quadratic cancels
        # as under any scale (error model item 7d), so that a sphere of radius 1e-3 was noise.
        m = world @ _SPHERE_FRAME
        return {
            "lab_sphere_group": {"type": "shapegroup", "sphere": {"type": "sphere", "radius": float(surface.radius)}},
            "lab_sphere": {"type": "instance", "to_world": mi.ScalarTransform4f(m.tolist()),
                           "shapegroup": {"type": "ref", "id": "lab_sphere_group"}},
        }  # fmt: skip
    raise ValueError(f"{surface.kind!r} has no analytic Mitsuba shape")


def scene_dict(case: Case, expectation: str) -> dict:
    """The whole Mitsuba scene for one case and expectation (the integrator must be registered)."""
    scene = case.scene
    shading = scene.shading if expectation == "mesh" else "phong"  # the analytic expectation is per pixel
    d = {"type": "scene", "integrator": integrator_dict(scene, shading), "sensor": sensor_dict(scene.camera)}
    if expectation == "mesh":
        d["lab_mesh"] = mesh_shape(scene)
    elif expectation == "analytic":
        d.update(analytic_shapes(scene))
    else:
        raise ValueError(f"unknown expectation {expectation!r}")
    return d
