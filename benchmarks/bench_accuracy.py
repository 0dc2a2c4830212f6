"""Run time against error: what a finer tessellation or float32 buys, and what it costs, on one core.

Run ``python benchmarks/bench_accuracy.py [--size N] [--repeats N] [--out FILE] [--plot FILE]``.
It prints two tables, writes them to ``benchmarks/results/accuracy.json`` and draws
``benchmarks/results/accuracy.png``.

- **Tessellation.** The benchmark's sphere (:func:`bench_reference.scenes`) tessellated into
  ``slices x stacks`` from 8 x 4 to 256 x 128, in Phong and in Gouraud shading. For each: the median
  time of the ``mesh`` expectation, and its error against the ``analytic`` expectation (what
  ``conformance run --backend reference`` reports as information): on the pixels both cover and the
  analytic expectation judges, the largest, 99th-percentile and mean |mesh - analytic| over the three
  channels, and the share of them off by more than one 8-bit step (1/255), which a viewer of the
  image could see; and the pixels of the outline whose coverage differs. That is the tessellation
  error a renderer which draws the mesh carries when it is judged against the ideal sphere: it tells a
  port how fine a mesh its ``analytic`` records need (the analytic tolerance models rounding only, so
  any tessellation fails it), and what the ``mesh`` expectation's extra time buys.
- **Precision.** Both expectations of the 64 x 32 sphere computed in float32 (``dtype=np.float32``)
  and in float64: the median times, and the float32 image's largest error against the float64 one,
  over the float64 expectation's judged pixels, in absolute terms and over its tolerance.

Times are medians of ``--repeats`` runs after two warm-up runs, on one pinned core, the figures of
a table taking turns call by call (:func:`bench_reference.measure`), so their ratios hold even when
the machine's speed moves; freed memory is kept for reuse, as in ``conformance run``
(:func:`conformance.memory.keep_freed_memory`): with glibc's defaults the page faults of one
tessellation's temporaries depend on what the one before it left, which skews the ratios.
"""

from __future__ import annotations

# isort: off
import bench_reference  # first: it pins the BLAS/OpenMP pools to one thread before NumPy loads

# isort: on

import argparse
import json
import os
import platform
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np

from conformance.judge import judge
from conformance.memory import keep_freed_memory
from conformance.results import cpu_name
from reference_impl.expectation import analytic_expectation, mesh_expectation

RESULTS = Path(__file__).resolve().parent / "results"
TESSELLATIONS = ((8, 4), (16, 8), (32, 16), (64, 32), (128, 64), (256, 128))
SHADINGS = ("phong", "gouraud")


def tessellation_rows(size: int, repeats: int) -> list[dict]:
    """Time of the mesh expectation and its error against the analytic one, per tessellation and shading."""
    base = bench_reference.scenes(size)["sphere 64x32"]
    rows = []
    for shading in SHADINGS:
        scenes = [replace(base, shading=shading, surface=replace(base.surface, slices=s, stacks=t))
                  for s, t in TESSELLATIONS]  # fmt: skip
        analytic = analytic_expectation(scenes[0])  # the tessellation does not change it
        times = bench_reference.measure([partial(mesh_expectation, sc) for sc in scenes]
                                        + [partial(analytic_expectation, scenes[0])], repeats)  # fmt: skip
        for (slices, stacks), sc, t in zip(TESSELLATIONS, scenes, times):
            mesh = mesh_expectation(sc)
            rows.append({"shading": shading, "slices": slices, "stacks": stacks,
                         "triangles": 2 * slices * (stacks - 1), "mesh_wall_ms": t["wall_ms"],
                         "analytic_wall_ms": times[-1]["wall_ms"], **tessellation_error(mesh, analytic)})  # fmt: skip
    return rows


def tessellation_error(mesh, analytic) -> dict:
    """|mesh - analytic| where both cover and the analytic expectation judges, and the outline's coverage flips."""
    judged = analytic.mask == 0
    both = judged & mesh.coverage & analytic.coverage
    err = np.abs(mesh.image[both] - analytic.image[both]).max(axis=-1)
    return {
        "interior_pixels": int(both.sum()),
        "max_abs_error": float(err.max()),
        "p99_abs_error": float(np.percentile(err, 99)),
        "mean_abs_error": float(err.mean()),
        "visible_share": float(np.mean(err > 1 / 255)),
        "outline_pixels": int(np.count_nonzero(judged & (mesh.coverage != analytic.coverage))),
    }


def precision_rows(size: int, repeats: int) -> list[dict]:
    """float32 against float64: time, and the float32 image's error over the float64 expectation's tolerance."""
    scene = bench_reference.scenes(size)["sphere 64x32"]
    rows = []
    for kind, fn in (("analytic", analytic_expectation), ("mesh", mesh_expectation)):
        t64, t32 = bench_reference.measure([partial(fn, scene), partial(fn, scene, dtype=np.float32)], repeats)
        m = judge(fn(scene, dtype=np.float32).image, fn(scene)).metrics
        rows.append({
            "expectation": kind, "float64_wall_ms": t64["wall_ms"], "float32_wall_ms": t32["wall_ms"],
            "max_abs_error": m["max_abs_error"], "max_error_over_tolerance": m["max_error_over_tolerance"],
            "failing_pixels": m["failing_pixels"],
        })  # fmt: skip
    return rows


def print_tables(size: int, tess: list[dict], prec: list[dict]) -> None:
    print(f"\n== tessellation of the sphere at {size}x{size}: the mesh expectation against the analytic one")
    print(f"{'shading':<8} {'slices x stacks':>15} {'triangles':>9} {'mesh ms':>8} {'x analytic':>10} "
          f"{'max |err|':>10} {'p99 |err|':>10} {'mean |err|':>10} {'> 1/255':>8} {'outline px':>10}")  # fmt: skip
    for r in tess:
        print(f"{r['shading']:<8} {str(r['slices']) + ' x ' + str(r['stacks']):>15} {r['triangles']:>9} "
              f"{r['mesh_wall_ms']:>8.1f} {r['mesh_wall_ms'] / r['analytic_wall_ms']:>10.2f} "
              f"{r['max_abs_error']:>10.2e} {r['p99_abs_error']:>10.2e} {r['mean_abs_error']:>10.2e} "
              f"{100 * r['visible_share']:>7.1f}% {r['outline_pixels']:>10}")  # fmt: skip
    print(f"\n== float32 against float64, sphere 64x32 at {size}x{size}")
    print(f"{'expectation':<11} {'float64 ms':>10} {'float32 ms':>10} {'ratio':>6} {'max |err|':>10} "
          f"{'max err/tol':>11} {'failing':>8}")  # fmt: skip
    for r in prec:
        print(f"{r['expectation']:<11} {r['float64_wall_ms']:>10.1f} {r['float32_wall_ms']:>10.1f} "
              f"{r['float32_wall_ms'] / r['float64_wall_ms']:>6.2f} {r['max_abs_error']:>10.2e} "
              f"{r['max_error_over_tolerance']:>11.3f} {r['failing_pixels']:>8}")  # fmt: skip


def plot(tess: list[dict], size: int, path: Path) -> None:
    """Time against error, one curve per shading mode, each point labelled with its tessellation."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (err_ax, outline_ax) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for shading, marker in zip(SHADINGS, "os"):
        rows = [r for r in tess if r["shading"] == shading]
        ms = [r["mesh_wall_ms"] for r in rows]
        err_ax.plot(ms, [r["max_abs_error"] for r in rows], marker=marker, label=shading)
        if shading == SHADINGS[0]:  # coverage does not depend on the shading
            outline_ax.plot(ms, [r["outline_pixels"] for r in rows], marker=marker, label="either shading")
        for r, x in zip(rows, ms):
            err_ax.annotate(f"{r['slices']}x{r['stacks']}", (x, r["max_abs_error"]), textcoords="offset points",
                            xytext=(4, 4), fontsize=7)  # fmt: skip
            if shading == SHADINGS[0]:
                outline_ax.annotate(f"{r['slices']}x{r['stacks']}", (x, r["outline_pixels"]),
                                    textcoords="offset points", xytext=(4, 4), fontsize=7)  # fmt: skip
    analytic_ms = tess[0]["analytic_wall_ms"]
    for ax, label in ((err_ax, "max |mesh - analytic| inside the outline"),
                      (outline_ax, "pixels of the outline whose coverage flips")):  # fmt: skip
        ax.axvline(analytic_ms, color="grey", linestyle=":", label=f"analytic expectation ({analytic_ms:.0f} ms)")
        ax.set_xscale("log")
        ax.set_xlabel("mesh expectation, ms (median, one core)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    err_ax.axhline(1 / 255, color="black", linewidth=0.8, linestyle="--", label="one 8-bit step (1/255)")
    err_ax.legend(fontsize=8)
    err_ax.set_yscale("log")
    outline_ax.set_yscale("symlog", linthresh=1)  # the finest mesh flips none
    outline_ax.set_ylim(0, 3 * max(r["outline_pixels"] for r in tess))
    for ax in (err_ax, outline_ax):
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xticks([10, 20, 50, 100, 200])
    fig.suptitle(f"Tessellation of a UV sphere at {size}x{size}: run time against error")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=256, help="image width and height in pixels (default 256)")
    parser.add_argument("--repeats", type=int, default=9, help="timed runs per figure (default 9)")
    parser.add_argument("--out", type=Path, default=RESULTS / "accuracy.json", help="JSON file to write")
    parser.add_argument("--plot", type=Path, default=RESULTS / "accuracy.png", help="PNG file to draw")
    args = parser.parse_args(argv)
    pinning = bench_reference.pin_to_one_core()
    malloc = "keep" if keep_freed_memory() else "default"  # as conformance run: steadier figures, see bench_reference
    print(f"{cpu_name()}, one core ({pinning}), median of {args.repeats} runs, freed memory {malloc}, "
          f"load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    costs = bench_reference.element_costs()
    print("ns per element (in cache): " + ", ".join(f"{name} {ns:.2f}" for name, ns in costs.items()))
    tess = tessellation_rows(args.size, args.repeats)
    prec = precision_rows(args.size, args.repeats)
    print_tables(args.size, tess, prec)
    result = {"environment": {
        "cpu": pinning, "cpu_model": cpu_name(), "python": platform.python_version(), "numpy": np.__version__,
        "ns_per_element": costs, "repeats": args.repeats, "size": args.size, "malloc": malloc,
        "statistic": "wall ms: medians after 2 warm-up runs, the figures of a table taking turns",
    }, "tessellation": tess, "precision": prec}  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    plot(tess, args.size, args.plot)
    print(f"\nwritten to {args.out} and {args.plot}")


if __name__ == "__main__":
    main()
