"""The NumPy reference as a backend.

- against ``mesh``: the same rasterisation shaded in **float32** arithmetic, judged
  against the float64 expectation: a live check that the error model covers float32
  evaluation of the very same formula;
- against ``analytic``: the float64 ``mesh`` image, i.e. the case's tessellation error.
  It is information (a coarse sphere is meant to differ from the ideal one), so it
  never counts towards the exit status.
"""

from __future__ import annotations

import time

import numpy as np

from conformance.backends.base import Availability, Backend, BackendSkip, Render, register
from conformance.cases import Case
from reference_impl.expectation import mesh_expectation
from reference_impl.raster import TooManyFragments


@register
class ReferenceBackend(Backend):
    name = "reference"
    expectations = ("mesh", "analytic")
    informational = ("analytic",)

    def availability(self) -> Availability:
        return Availability(True)

    def environment(self) -> dict:
        return {"numpy": np.__version__}

    def render(self, case: Case, expectation: str) -> Render:
        t0 = time.perf_counter()
        try:
            if expectation == "mesh":
                image = mesh_expectation(case.scene, dtype=np.float32).image
                info = {"what": "mesh expectation evaluated in float32"}
            else:
                image = mesh_expectation(case.scene).image
                info = {"what": "float64 mesh expectation: the tessellation error of the case"}
        except TooManyFragments as exc:
            raise BackendSkip(str(exc)) from None
        return Render(image, {"render": time.perf_counter() - t0}, info)
