"""Digests of expectations, to show that a change to the reference leaves its results as they were.

A digest keeps, per float array, a few sums with fixed pseudo-random weights (a change of
1e-9 anywhere moves them) and, per integer array, a SHA-256. Run this file to rewrite
``data/expectation_digests.json`` after a change *meant* to alter results (a new error
model term, a new case); say why in the commit.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

DIGESTS = Path(__file__).resolve().parent / "data" / "expectation_digests.json"
KINDS = ("mesh", "analytic")


def _weights(n: int, k: int) -> np.ndarray:
    return 1.0 + 0.5 * np.sin(np.arange(n) * (0.37 + 0.11 * k) + k)


def float_digest(a: np.ndarray) -> list[float]:
    a = np.asarray(a, dtype=np.float64).ravel()
    return [float(a.sum()), float(np.abs(a).max()) if a.size else 0.0] + [float(a @ _weights(a.size, k)) for k in range(3)]


def int_digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.int64).tobytes()).hexdigest()


def digest(exp) -> dict:
    d = {"image": float_digest(exp.image), "tolerance": float_digest(exp.tolerance), "mask": int_digest(exp.mask),
         "coverage": int_digest(exp.coverage)}  # fmt: skip
    if exp.triangle is not None:
        d["triangle"] = int_digest(exp.triangle)
    return d


def case_digests(cases, expectation_module) -> dict:
    """``{case name: {"hash": ..., "mesh": digest, "analytic": digest}}`` at each case's own size."""
    out = {}
    for case in cases:
        entry = {"hash": case.hash, "mesh": digest(expectation_module.mesh_expectation(case.scene))}
        if expectation_module.has_analytic(case.scene):
            entry["analytic"] = digest(expectation_module.analytic_expectation(case.scene))
        out[case.name] = entry
    return out


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from refimpl_scenes import shipped_cases

    from reference_impl import expectation

    DIGESTS.write_text(json.dumps(case_digests(shipped_cases(), expectation), indent=1) + "\n")
    print(f"wrote {DIGESTS}")
