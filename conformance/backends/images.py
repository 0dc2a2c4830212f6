"""Images a port outside Python rendered from exported cases (SPEC §1; :mod:`conformance.export`).

``conformance export --out DIR`` writes the cases; the port writes ``DIR/renders/CASE.pfm``
(or ``.npy``); ``conformance run --backend images --images DIR`` judges them against the
``mesh`` expectation (``--images-expectation analytic`` for a port that ray casts the
ideal surfaces; ``--images-world-coordinates`` and ``--images-cracks`` for a ray tracer
handed the scene in world coordinates, or whose triangle test is not watertight). A
case that was not exported is skipped; one without an image, or exported from another
version of the case, is an error (the render would be judged against what it did not
show).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from conformance.backends.base import Availability, Backend, BackendError, BackendSkip, Render, register
from conformance.cases import Case
from conformance.export import RENDERS, SCHEMA, read_pfm
from conformance.judge import image_problem, non_finite_error
from reference_impl.expectation import EXPECTATION_KINDS

# Seconds a render may seem older than its case's export and still count as newer: file systems
# that keep times to 2 s (FAT), a port's machine whose clock is a little behind.
STALE_SLACK = 2.0


@register
class ImagesBackend(Backend):
    name = "images"

    def __init__(self, images=None, images_expectation: str = "mesh", images_world_coordinates: bool = False,
                 images_cracks: bool = False):  # fmt: skip
        self.folder = Path(images) if images else None
        self.expectations = (images_expectation,)
        # what the port is, as a Backend class would say it (Backend.world_coordinates, Backend.watertight)
        self.world_coordinates, self.watertight = images_world_coordinates, not images_cracks
        self._manifest = None

    def availability(self) -> Availability:
        if self.folder is None:  # not asked for: a run of every available backend leaves it out
            return Availability(False, "no --images folder given (the folder `conformance export` wrote)")
        if self.expectations[0] not in EXPECTATION_KINDS:
            return Availability(False, f"--images-expectation must be one of {', '.join(EXPECTATION_KINDS)}", fatal=True)
        manifest = self.folder / "manifest.json"
        try:
            self._manifest = json.loads(manifest.read_text())
        except (OSError, ValueError) as exc:
            return Availability(False, f"{manifest}: cannot be read ({exc}); give the folder `conformance export` "
                                       "wrote", fatal=True)  # fmt: skip
        if self._manifest.get("schema") != SCHEMA:
            return Availability(False, f"{manifest}: schema {self._manifest.get('schema')!r}, expected {SCHEMA}", fatal=True)
        return Availability(True)

    def environment(self) -> dict:
        return {"images": str(self.folder), "expectation": self.expectations[0],
                "world coordinates": self.world_coordinates, "watertight": self.watertight}  # fmt: skip

    def render(self, case: Case, expectation: str) -> Render:
        t0 = time.perf_counter()
        cases = (self._manifest or {}).get("cases", {})
        exported = cases.get(case.name)
        if exported is None:
            # an export of other cases' folder (a case reviewer ran without --cases and every case was skipped)
            folders = sorted({str(Path(e["case_file"]).parent) for e in cases.values()
                              if isinstance(e, dict) and isinstance(e.get("case_file"), str)})  # fmt: skip
            elsewhere = folders and str(case.path.resolve().parent) not in folders
            raise BackendSkip(f"{case.name} is not in the export in {self.folder}" + (
                f": it holds the cases of {', '.join(folders)}; run with --cases {folders[0]}" if elsewhere else
                " (an export with --case leaves the others out): export it, or run with the export's --case"))  # fmt: skip
        if exported.get("hash") != case.hash:
            raise BackendError(f"{case.name} was exported as version {exported.get('hash')}, the case is now "
                               f"{case.hash}: export again and render the new version")  # fmt: skip
        renders = self.folder / RENDERS
        found = [p for p in (renders / f"{case.name}.pfm", renders / f"{case.name}.npy") if p.is_file()]
        if not found:  # an error, not a skip: a port that renders nothing must not pass (--case limits a run)
            others = sorted(p.name for p in renders.glob(f"{case.name}.*"))
            eight_bit = [n for n in others if Path(n).suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp", ".tga")]
            cased = [n for n in others if Path(n).suffix.lower() in (".pfm", ".npy")]  # CASE.PFM
            if cased:
                hint = f" ({', '.join(cased)} is there: name it in lower case, {case.name}{Path(cased[0]).suffix.lower()})"
            elif eight_bit:
                hint = f" ({', '.join(eight_bit)} is there, but 8-bit images cannot hold the precision judged: write float PFM)"
            elif others:
                hint = f" ({', '.join(others)} is there, but only .pfm and .npy are read: write float PFM or a float32 .npy)"
            else:
                hint = ": the port rendered nothing for it"
            raise BackendError(f"no image {renders / case.name}.pfm (or .npy){hint}")
        if len(found) > 1:
            raise BackendError(f"both {found[0].name} and {found[1].name} in {renders}: keep the one to judge")
        path = found[0]
        exported = float(exported.get("exported", 0.0))
        if path.stat().st_mtime + STALE_SLACK < exported:
            raise BackendError(f"{path} was written before this version of {case.name} was exported, so it may "
                               "be of an earlier version of the case: render it again (a render copied with its "
                               "old file time looks the same)")  # fmt: skip
        try:
            image = read_pfm(path) if path.suffix == ".pfm" else np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise BackendError(f"{path}: {exc}") from None  # read_pfm's message does not name the file
        problem = image_problem(image, (case.scene.camera.height, case.scene.camera.width, 3))
        broken = None if problem else non_finite_error(image[..., :3])
        if problem or broken:  # the judge would say the same, without the file
            raise BackendError(f"{path}: {problem or broken.reason}")
        return Render(image, {"read": time.perf_counter() - t0}, {"file": str(path)})
