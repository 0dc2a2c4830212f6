"""Render every case on every backend, judge it, and write the results as they come.

Data flows one way: case -> expectation -> render -> judge -> record -> results.json.
Each expectation is computed once per case, and only when some backend will be
judged against it.
"""

from __future__ import annotations

import math
import sys
import time
import traceback
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from conformance.backends.base import Availability, Backend, BackendError, BackendSkip, Render
from conformance.cases import Case
from conformance.judge import SSIM_SETTINGS, cannot_judge, judge, outside_tolerance
from conformance.results import SCHEMA, base_environment, display_png, write_results
from reference_impl.camera import view_matrix
from reference_impl.expectation import AnalyticUnavailable, drawn_mesh, ray_caster_expectation
from reference_impl.expectation import expectation as compute_expectation
from reference_impl.raster import TooManyFragments
from reference_impl.tolerance import MASK_REASONS


def _record(case: Case, backend: Backend, kind: str) -> dict:
    return {
        "case": case.name,
        "case_hash": case.hash,
        "case_file": str(case.path),
        "description": case.description,
        "tags": list(case.tags),
        "tolerance_override": case.tolerance_override(),
        "shading": case.scene.shading,
        "backend": backend.name,
        "expectation": kind,
        "informational": kind in backend.informational,
        "status": "skipped",
        "reason": "",
        "metrics": None,
        "seconds": {},
        "images": {},
        "info": {},
    }


def _clear_images(images: Path) -> None:
    """Remove the images and data files an earlier run wrote into ``OUT/images/CASE/``: a run into the same ``OUT``
    with other cases left 97 MB that its results.json no longer named, and an expected image written once per run
    would have stayed that of the case before it was edited. Files of other kinds are left."""
    if not images.is_dir():
        return
    for folder in (p for p in images.iterdir() if p.is_dir()):
        for file in [*folder.glob("*.png"), *folder.glob("*.npz")]:
            file.unlink()
        if not any(folder.iterdir()):
            folder.rmdir()


def _write_images(out_dir: Path, rec: dict, rendered, exp, extra_tolerance: float = 0.0) -> None:
    folder = Path("images") / rec["case"]
    stem = f"{rec['backend']}-{rec['expectation']}"
    expected_png = folder / f"expected-{rec['expectation']}.png"
    if not (out_dir / expected_png).exists():
        display_png(exp.image, out_dir / expected_png)
    rec["images"]["expected"] = str(expected_png)
    if rendered is None:
        return
    display_png(rendered, out_dir / folder / f"{stem}-rendered.png")
    rec["images"]["rendered"] = str(folder / f"{stem}-rendered.png")
    data = folder / f"{stem}.npz"
    np.savez_compressed(
        out_dir / data,
        rendered=rendered.astype(np.float32),
        expected=exp.image.astype(np.float32),
        tolerance=(exp.tolerance + extra_tolerance).astype(np.float32),  # as judged
        mask=exp.mask,
        # the verdict's own pixels: float32 copies of a pixel at 0.997 of its tolerance may put it over
        failing=outside_tolerance(np.nan_to_num(rendered), exp, exp.tolerance + extra_tolerance),
    )
    rec["images"]["data"] = str(data)


def availability_of(backend: Backend) -> Availability:
    """``backend.availability()``; a backend that raises there is unavailable, with the reason."""
    try:
        return backend.availability()
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a backend's own bug: it cannot run, and says why
        return Availability(False, _backend_bug(backend, "availability", exc))


def _raised_at(exc: BaseException) -> str:
    """``file.py:LINE`` where ``exc`` was raised."""
    where = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{Path(where.filename).name}:{where.lineno}"


def _hook_bug(exc: Exception) -> str:
    return f"it raised {type(exc).__name__}: {exc} (at {_raised_at(exc)}), a bug of the suite's; the verdict stands"


class ReferenceFailure(str):
    """Why the reference raised on a case (a record with it is an ``error``, not a skip; grading skips it)."""

    PREFIX = "the reference could not compute the"


def _backend_bug(backend: Backend, call: str, exc: BaseException) -> str:
    # a wrapped C library's or argparse's exit breaks the record, not the run
    did = f"called sys.exit({exc.code!r})" if isinstance(exc, SystemExit) else f"raised {type(exc).__name__}: {exc}"
    said = (f"the {backend.name} backend {did} (in {call}, at {_raised_at(exc)}); a backend reports a render that "
            "cannot be made with BackendError")  # fmt: skip
    if isinstance(exc, ValueError) and "read-only" in str(exc):
        said += ("; the case's arrays (its scene, drawn_mesh's) are shared by every backend of a run, so they are "
                 "read-only: copy one before changing it")  # fmt: skip
    return said


def _json_value(value, where: str):
    """``value`` as JSON holds it: NumPy scalars and arrays (a GPU timer's float32) become numbers and lists."""
    if isinstance(value, np.generic | np.ndarray):
        return _json_value(value.tolist(), where)  # numbers and lists, each checked as the rest are
    if isinstance(value, dict):
        return {str(k): _json_value(v, f"{where}[{k!r}]") for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_value(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):  # JSON has no NaN (a GPU timer's first frame)
        raise BackendError(f"{where} is {value}; results.json holds only finite numbers: give a number or None")
    if value is None or isinstance(value, str | int | float | bool):
        return value
    raise BackendError(f"{where} is a {type(value).__module__}.{type(value).__qualname__}; results.json holds "
                       "only JSON values: give str, int, float, bool, None, or lists and dicts of them")  # fmt: skip


def _render_parts(backend: Backend, render) -> tuple[dict, dict]:
    """The seconds and info of what ``backend.render`` returned, checked against the contract (a reviewer's port
    returned the array itself, and the whole run ended in a traceback with nothing written)."""
    if not isinstance(render, Render):
        kind = f"{type(render).__module__}.{type(render).__qualname__}".removeprefix("builtins.")
        raise BackendError(f"the {backend.name} backend's render returned {kind}, not a Render. Fix: return "
                           "conformance.backends.base.Render(image, seconds={'render': ...}, info={...})")  # fmt: skip
    if not isinstance(render.seconds, dict) or not isinstance(render.info, dict):
        wrong = "seconds" if not isinstance(render.seconds, dict) else "info"
        raise BackendError(f"Render.{wrong} is a {type(getattr(render, wrong)).__name__}; it is a dict (seconds: "
                           "phase name -> seconds, e.g. {'render': 0.1}; info: name -> JSON value)")  # fmt: skip
    seconds = _json_value(render.seconds, "Render.seconds")
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in seconds.values()):
        raise BackendError("Render.seconds maps each phase's name to its seconds, a number: "
                           f"got {seconds!r}")  # fmt: skip
    return seconds, _json_value(render.info, "Render.info")


def _cannot_judge(exp, case: Case) -> str | None:
    """:func:`~conformance.judge.cannot_judge`, and where the case's mesh lies far from its coordinates' origin,
    that cause (a case author's OBJ at x = 10000, moved back by its transform, was told to move coincident
    surfaces apart, and with the near plane moved, to show the object larger)."""
    reason = cannot_judge(exp, case.masked_share_cap, case.extra_tolerance)
    if reason is None or case.scene.surface.kind != "mesh" or not reason.startswith("the case cannot be judged"):
        return reason  # (not "tests nothing": a mesh out of view or smaller than a pixel is not rounding's doing)
    # error model item 8b's R: the vertices as handed over (sigma |p|) and the model origin seen from the eye (|t|)
    positions = drawn_mesh(case.scene).positions
    world = np.asarray(case.scene.world, dtype=np.float64)
    placed = positions @ world[:3, :3].T + world[:3, 3]
    size = float(np.ptp(placed, axis=0).max())
    sigma = float(np.linalg.svd(world[:3, :3], compute_uv=False).max())
    origin = (view_matrix(case.scene.camera) @ world)[:3, 3]
    far = max(sigma * float(np.abs(positions).max()), float(np.linalg.norm(origin))) / size if size > 0 else 0.0
    if far < 64:  # float32's rounding is then within 2^-18 of the mesh's size: no more than any case's
        return reason
    return (f"{reason}. The mesh lies {far:.0f} times its size from its coordinates' origin or from the eye: "
            "float32 rounds it by that much more, which widens its edges and depth ties (error model item 8b). Fix "
            "the case: recentre the mesh's vertices in the file and place it with the case's transform, near the "
            "origin, with the camera")


class Run:
    """One run: backends, the results it accumulates, and where it writes them.

    ``expectation(case, kind)`` replaces the strict expectation (grading widens it
    to the admissible variants); ``on_failure(case, backend, render, expectation,
    verdict)`` may return extra fields for a failed or broken record (the diagnosis), and
    ``on_pass(case, backend, render)`` for a passed one (grading's warning of a runaway loop).
    """

    def __init__(self, backends: list[Backend], out_dir: Path, command=None, expectation=None, on_failure=None,
                 on_pass=None):  # fmt: skip
        self.backends, self.out_dir = backends, Path(out_dir)
        _clear_images(self.out_dir / "images")
        self.expectation = expectation or (lambda case, kind: compute_expectation(case.scene, kind))
        self.on_failure, self.on_pass = on_failure, on_pass
        self.availability = {b.name: availability_of(b) for b in backends}
        environment = base_environment()
        for b in backends:
            ok = self.availability[b.name].ok
            try:
                environment[b.name] = b.environment() if ok else {"unavailable": self.availability[b.name].reason}
            except (Exception, SystemExit) as exc:  # noqa: BLE001 - a backend's own bug: its environment is unknown, the run goes on
                environment[b.name] = {"error": _backend_bug(b, "environment", exc)}
        self.results = {
            "schema": SCHEMA,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "command": command or [],
            "working_dir": str(Path.cwd()),  # where the command's relative paths start
            "environment": environment,
            "ssim_settings": SSIM_SETTINGS,
            "mask_reasons": {name: text for name, text in MASK_REASONS.values()},
            "records": [],
        }

    def case(self, case: Case, on_render=None) -> list[dict]:
        """Render and judge one case on every backend; returns its records (also kept and written)."""
        cache: dict[str, tuple] = {}
        records = []
        for backend in self.backends:
            for kind in backend.expectations:
                rec = _record(case, backend, kind)
                records.append(rec)
                if on_render:
                    on_render(case, backend, kind)
                self._judge(case, backend, kind, rec, cache)
        self.results["records"].extend(records)
        write_results(self.results, self.out_dir)  # after every case: a killed run keeps what finished
        return records

    def _judge(self, case, backend, kind, rec, cache) -> None:
        availability = self.availability[backend.name]
        if not availability.ok:
            rec["reason"] = f"backend unavailable: {availability.reason}"
            return
        try:
            skip = backend.supports(case, kind)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - a backend's own bug: this record breaks, the run goes on
            rec["status"], rec["reason"] = "error", _backend_bug(backend, "supports", exc)
            return
        if skip:
            rec["reason"] = skip
            return
        if kind not in cache:
            t0 = time.perf_counter()
            try:
                exp = self.expectation(case, kind)
                unjudgeable = _cannot_judge(exp, case)
                cache[kind] = (exp if unjudgeable is None else unjudgeable, time.perf_counter() - t0)
                if kind == "mesh":  # a ray caster's variant of an unjudgeable one may be judgeable
                    cache["mesh, computed"] = exp
            except (AnalyticUnavailable, TooManyFragments) as exc:  # every backend skips it, for the same reason
                cache[kind] = (str(exc), 0.0)
            except Exception as exc:  # noqa: BLE001 - the suite's own bug: this case's records break, the run goes on
                cache[kind] = (ReferenceFailure(f"{ReferenceFailure.PREFIX} {kind} expectation: "
                                                f"{type(exc).__name__}: {exc} (at {_raised_at(exc)}); a bug in the "
                                                "suite: please report it with the case file"), 0.0)  # fmt: skip
        exp, exp_seconds = cache[kind]
        if kind == "mesh" and "mesh, computed" in cache and (backend.world_coordinates or not backend.watertight):
            exp, exp_seconds = self._ray_caster_mesh(case, backend, cache["mesh, computed"], cache)
        if isinstance(exp, str):  # the case has no such expectation, or one that cannot tell renders apart
            rec["reason"] = exp
            if isinstance(exp, ReferenceFailure):
                rec["status"] = "error"
            return
        rec["seconds"]["expectation"] = exp_seconds
        try:
            render = backend.render(case, kind)
        except BackendSkip as exc:
            rec["reason"] = str(exc)
            return
        except BackendError as exc:
            rec["status"], rec["reason"] = "error", str(exc)
            _write_images(self.out_dir, rec, None, exp)
            return
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - a backend's own bug: this record breaks, the run goes on
            rec["status"], rec["reason"] = "error", _backend_bug(backend, "render", exc)
            _write_images(self.out_dir, rec, None, exp)
            return
        try:
            seconds, info = _render_parts(backend, render)
        except BackendError as exc:  # the port's slip of the contract: this record breaks, the run goes on
            rec["status"], rec["reason"] = "error", str(exc)
            _write_images(self.out_dir, rec, None, exp)
            return
        rec["seconds"].update(seconds)
        rec["info"] = info
        image = render.image
        if isinstance(image, np.ndarray) and image.ndim == 3 and image.shape[-1] == 4:
            image = image[..., :3]  # alpha is never judged (SPEC §5)
        t0 = time.perf_counter()
        verdict = judge(image, exp, case.masked_share_cap, case.extra_tolerance)
        rec["seconds"]["judge"] = time.perf_counter() - t0
        rec["status"], rec["reason"], rec["metrics"] = verdict.status, verdict.reason, verdict.metrics or None
        rec["mismatches"] = verdict.mismatches
        rec["summary"] = verdict.summary()
        usable = isinstance(image, np.ndarray) and np.issubdtype(image.dtype, np.floating)
        shown = image if usable and image.shape == exp.image.shape else None  # else the verdict says what is wrong
        _write_images(self.out_dir, rec, shown, exp, case.extra_tolerance)
        # A hook that raises is the suite's own bug: the verdict stands, the run goes on, and the record says so.
        if self.on_failure and verdict.status != "passed" and shown is not None:
            t0 = time.perf_counter()
            try:
                rec.update(self.on_failure(case, backend, replace(render, image=image), exp, verdict))
            except Exception as exc:  # noqa: BLE001
                rec["diagnosis"] = {"mistakes": [], "terms": {}, "sentence": f"diagnosis impossible: {_hook_bug(exc)}"}
            rec["seconds"]["diagnosis"] = time.perf_counter() - t0
        elif self.on_pass and verdict.status == "passed":
            try:
                rec.update(self.on_pass(case, backend, render))
            except Exception as exc:  # noqa: BLE001 - a passed record has no diagnosis: a warning says it
                rec["info"] = {**rec["info"], "warnings": [*rec["info"].get("warnings", []),
                                                          f"the suite's check of this passed render failed: {_hook_bug(exc)}"]}  # fmt: skip

    @staticmethod
    def _ray_caster_mesh(case, backend, exp, cache):
        """The ``mesh`` expectation as this backend is judged (:func:`ray_caster_expectation`), and its seconds."""
        key = f"mesh, world coordinates {backend.world_coordinates}, watertight {backend.watertight}"
        if key not in cache:
            t0 = time.perf_counter()
            try:
                exp = ray_caster_expectation(case.scene, exp, backend.world_coordinates, backend.watertight)
            except TooManyFragments as exc:  # world coordinates' band, far from the origin
                cache[key] = (str(exc), 0.0)
                return cache[key]
            unjudgeable = _cannot_judge(exp, case)
            cache[key] = (exp if unjudgeable is None else unjudgeable, cache["mesh"][1] + time.perf_counter() - t0)
        return cache[key]

    def close(self) -> dict:
        for b in self.backends:
            try:
                b.close()
            except (Exception, SystemExit) as exc:  # noqa: BLE001 - a backend's own bug: the results stand, said
                # (a diff reviewer's close() calling sys.exit(0) ended the run with exit 0 and no report)
                said = _backend_bug(b, "close", exc)
                if isinstance(env := self.results["environment"].get(b.name), dict):
                    env["close"] = said
                print(f"conformance: {said}", file=sys.stderr)
        write_results(self.results, self.out_dir)
        return self.results


def run_cases(
    cases: list[Case], backends: list[Backend], out_dir: Path, quiet: bool = False, command=None, **hooks
) -> dict:
    """Run every case on every backend with a progress bar; returns the results (also written)."""
    run = Run(backends, out_dir, command, **hooks)
    with tqdm(total=len(cases), disable=quiet, unit="case", desc="conformance") as bar:
        for case in cases:
            run.case(case, on_render=lambda c, b, k: bar.set_postfix_str(f"{c.name} {b.name}/{k}"))
            bar.update(1)
    return run.close()
