"""Benchmark of the NumPy reference on one core: the two expectations, and what the term plan saves.

Run ``python benchmarks/bench_reference.py [--repeats N] [--malloc default|keep|both] [--out FILE]``.
It prints two tables and writes them to ``benchmarks/results/reference.json``.

What is timed (median of ``--repeats`` runs after two warm-up runs, one CPU core):

- the ``analytic`` and the ``mesh`` expectation
  (:func:`reference_impl.expectation.analytic_expectation`, :func:`~reference_impl.expectation.mesh_expectation`)
  of a plane and of a 64 x 32 UV sphere (3968 triangles), at 256 x 256 and 512 x 512, Phong shading,
  point light, ambient + diffuse + specular;
- the saving of the term plan: the same expectations of a case that needs no specular term and no
  texture (``Ks = 0``, white texture, directional light), computed with
  :data:`reference_impl.lighting.FULL_PLAN` (every term, a white texture sampled) and with the case's own
  plan, in the same run;
- what two speed measures buy, on the sphere at 512 x 512, each against its own absence in the same run:
  the specular ``pow`` by repeated squaring (:func:`reference_impl.lighting.clamped_power`) against the
  C library's ``pow``, and the block size the allocator setting chose (:mod:`reference_impl.blocks`)
  against the other one.

Each figure is given as wall time (what the issue's aims are about), CPU time of the process (the
better figure on a machine that other jobs load) and minor page faults per call. Fresh memory costs
one page fault per 4 KiB, 1-5 us each on a virtual machine: glibc hands large freed blocks
back to the system, so a NumPy pipeline pays for its temporaries again on every call. ``--malloc keep``
(and the second half of ``both``, the default) keeps freed memory for reuse
(:func:`conformance.memory.keep_freed_memory`), as ``conformance`` itself runs: ``default`` is the
reference called from a process that leaves glibc's defaults, ``keep`` is a ``conformance run``.

It also prints and records the CPU model and what a few NumPy operations cost per element on this
machine in the same run (:func:`element_costs`): figures from two machines compare only through those.

The tessellation is cached across calls (as in a real run, where each case is tessellated once),
so the mesh figures are vertex shader + rasteriser + shading + masks.
"""

from __future__ import annotations

import os

# One core: pin the BLAS/OpenMP pools before NumPy is imported, and the process to one CPU.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import json
import platform
import resource
import statistics
import time
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np

from conformance.memory import keep_freed_memory
from conformance.results import cpu_name
from reference_impl import blocks, geometry, lighting
from reference_impl.expectation import analytic_expectation, mesh_expectation, scene_plan
from reference_impl.lighting import FULL_PLAN
from reference_impl.scene import Camera, Light, Material, Scene, Surface, Texture

RESULTS = Path(__file__).resolve().parent / "results" / "reference.json"
SIZES = (256, 512)
EXPECTATIONS = {"analytic": analytic_expectation, "mesh": mesh_expectation}


def pin_to_one_core() -> str:
    """Restrict this process to one CPU where the OS allows it; say what was done."""
    if hasattr(os, "sched_setaffinity"):
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    return "not pinned (no sched_setaffinity); BLAS/OpenMP limited to 1 thread"


def element_costs(n: int = 16384, repeats: int = 51) -> dict[str, float]:
    """Nanoseconds per element of a few NumPy operations on arrays that stay in cache (medians).

    The expectations are sums of such passes, so these explain most of the difference
    between two machines: ``pow`` in particular costs 2.5 ns where NumPy has AVX-512 code
    for it and about 17 ns where it falls back to the C library's.
    """
    rng = np.random.default_rng(0)
    x, y, out = rng.random(n), rng.random(n), np.empty(n)
    ops = {"multiply": lambda: np.multiply(x, y, out=out), "sqrt": lambda: np.sqrt(x, out=out),
           "pow (s = 25)": lambda: np.power(x, 25.0, out=out), "log2": lambda: np.log2(x, out=out)}  # fmt: skip
    costs = {}
    for name, op in ops.items():
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            op()
            times.append(time.perf_counter() - t0)
        costs[name] = 1e9 * statistics.median(times) / n
    return costs


def _v(*xs) -> np.ndarray:
    return np.array(xs, dtype=np.float64)


def scenes(size: int) -> dict[str, Scene]:
    """The benchmark scenes at ``size x size`` pixels."""
    camera = Camera(_v(0.5, 2.5, 3.5), _v(0, 0, 0), _v(0, 1, 0), 45.0, size, size, 0.1, 100.0)
    sphere_camera = replace(camera, eye=_v(0.0, 0.6, 3.2))
    lit = Material(_v(0.15, 0.1, 0.1), _v(0.7, 0.35, 0.25), _v(0.6, 0.8, 0.6), 25.0)
    diffuse_only = replace(lit, Ks=_v(0, 0, 0))
    point = Light("point", _v(0.6, 0.6, 0.6), _v(0.9, 0.9, 0.9), _v(0.9, 0.9, 0.9), position=_v(2.0, 2.5, 3.0))
    directional = Light("directional", point.La, point.Ld, point.Ls, direction=_v(-0.8, -2.0, -0.6))
    white = Texture(None)
    plane = Surface("plane", size=(4.0, 4.0), subdivisions=2)
    sphere = Surface("sphere", radius=1.0, slices=64, stacks=32)
    world = geometry.model_matrix(rotate_axis=(0, 1, 0), rotate_deg=12.0)
    return {
        # full model: ambient + diffuse + specular from a point light
        "plane": Scene(camera, plane, world, lit, point, white, "phong"),
        "sphere 64x32": Scene(sphere_camera, sphere, world, lit, point, white, "phong"),
        # the plan's case: Ks = 0, white texture, directional light
        "plane, Ks=0 dir white": Scene(camera, plane, world, diffuse_only, directional, white, "phong"),
        "sphere 64x32, Ks=0 dir white": Scene(sphere_camera, sphere, world, diffuse_only, directional, white, "phong"),
    }


def _minor_faults() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def measure(fns: list, repeats: int) -> list[dict]:
    """Medians over ``repeats`` calls of each function (after two warm-up calls): wall and CPU ms, page faults.

    The functions take turns, call by call, so that a change in the machine's load (other
    jobs on the other cores) affects all of them alike and their ratios stay meaningful.
    """
    for fn in fns:
        fn(), fn()
    samples = [([], [], []) for _ in fns]
    for _ in range(repeats):
        for fn, (wall, cpu, faults) in zip(fns, samples):
            f0, c0, t0 = _minor_faults(), time.process_time(), time.perf_counter()
            fn()
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            faults.append(_minor_faults() - f0)
    return [{"wall_ms": 1e3 * statistics.median(w), "cpu_ms": 1e3 * statistics.median(c),
             "page_faults": statistics.median(f)} for w, c, f in samples]  # fmt: skip


AIMS_MS = {("sphere 64x32", "512x512", "mesh"): 100.0, ("sphere 64x32", "512x512", "analytic"): 15.0}


def run(repeats: int) -> dict:
    rows, savings = [], []
    for size in SIZES:
        sc = scenes(size)
        figures = [(name, kind, partial(fn, sc[name])) for name in ("plane", "sphere 64x32") for kind, fn in EXPECTATIONS.items()]
        for (name, kind, _), m in zip(figures, measure([f for *_, f in figures], repeats)):
            rows.append({"scene": name, "size": f"{size}x{size}", "expectation": kind, **m})
        for name in ("plane, Ks=0 dir white", "sphere 64x32, Ks=0 dir white"):
            scene = sc[name]
            for kind, fn in EXPECTATIONS.items():
                full, own = measure([partial(fn, scene, plan=FULL_PLAN), partial(fn, scene)], repeats)
                savings.append({
                    "scene": name, "size": f"{size}x{size}", "expectation": kind, "plan": str(scene_plan(scene)),
                    "full_plan": full, "case_plan": own, "saved_wall_ms": full["wall_ms"] - own["wall_ms"],
                    "ratio_wall": full["wall_ms"] / own["wall_ms"], "ratio_cpu": full["cpu_ms"] / own["cpu_ms"],
                })  # fmt: skip
    return {"expectations": rows, "plan_savings": savings, "measures": measures(repeats)}


def _configured(fn, block: int, squaring: bool):
    """``fn`` called with this block size and with the specular pow by squaring or by the C library."""

    def call():
        saved = blocks.block_items(), lighting.SQUARING_MAX_EXPONENT
        blocks.set_block_items(block)
        lighting.SQUARING_MAX_EXPONENT = saved[1] if squaring else 0  # no integer exponent in [1, 0]: pow
        try:
            fn()
        finally:
            blocks.set_block_items(saved[0])
            lighting.SQUARING_MAX_EXPONENT = saved[1]

    return call


def measures(repeats: int) -> list[dict]:
    """The sphere at 512: C library pow, then squaring, then squaring in the other block size, taking turns."""
    scene, own = scenes(512)["sphere 64x32"], blocks.block_items()
    other = blocks.LARGE if own == blocks.SMALL else blocks.SMALL
    out = []
    for kind, fn in EXPECTATIONS.items():
        call = partial(fn, scene)
        pow_, squaring, swapped = measure([_configured(call, own, False), _configured(call, own, True),
                                           _configured(call, other, True)], repeats)  # fmt: skip
        out.append({"scene": "sphere 64x32", "size": "512x512", "expectation": kind, "blocks": own, "other_blocks": other,
                    "libm_pow": pow_, "squaring": squaring, "squaring_other_blocks": swapped})  # fmt: skip
    return out


def print_tables(mode: str, result: dict) -> None:
    print(f"\n== malloc: {mode}")
    print(f"{'scene':<30} {'size':>8} {'expectation':>11} {'wall ms':>8} {'cpu ms':>8} {'faults':>7}  aim")
    for r in result["expectations"]:
        aim = AIMS_MS.get((r["scene"], r["size"], r["expectation"]))
        verdict = "" if aim is None else f"<= {aim:g} ms: {'met' if r['wall_ms'] <= aim else 'not met'}"
        print(f"{r['scene']:<30} {r['size']:>8} {r['expectation']:>11} {r['wall_ms']:>8.1f} {r['cpu_ms']:>8.1f} "
              f"{r['page_faults']:>7.0f}  {verdict}")  # fmt: skip
    print(f"\n{'term plan saving':<30} {'size':>8} {'expectation':>11} {'FULL ms':>8} {'case ms':>8} {'saved':>7} "
          f"{'ratio':>6} {'(cpu)':>6}")  # fmt: skip
    for r in result["plan_savings"]:
        print(f"{r['scene']:<30} {r['size']:>8} {r['expectation']:>11} {r['full_plan']['wall_ms']:>8.1f} "
              f"{r['case_plan']['wall_ms']:>8.1f} {r['saved_wall_ms']:>7.1f} {r['ratio_wall']:>6.2f} "
              f"{r['ratio_cpu']:>6.2f}")  # fmt: skip
    print(f"\n{'speed measures, wall ms':<30} {'size':>8} {'expectation':>11} {'libm pow':>8} {'squaring':>8} "
          f"{'blocks':>7} {'other blocks':>13}")  # fmt: skip
    for r in result["measures"]:
        print(f"{r['scene']:<30} {r['size']:>8} {r['expectation']:>11} {r['libm_pow']['wall_ms']:>8.1f} "
              f"{r['squaring']['wall_ms']:>8.1f} {r['blocks']:>7} {r['squaring_other_blocks']['wall_ms']:>7.1f} "
              f"({r['other_blocks']})")  # fmt: skip


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=15, help="timed runs per figure (default 15)")
    parser.add_argument("--malloc", choices=("default", "keep", "both"), default="both",
                        help="allocator setting(s) to measure under (default both: default, then keep)")  # fmt: skip
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"JSON file to write (default {RESULTS})")
    args = parser.parse_args(argv)
    pinning = pin_to_one_core()
    costs = element_costs()
    result = {"environment": {
        "cpu": pinning, "cpu_model": cpu_name(), "python": platform.python_version(), "numpy": np.__version__,
        "machine": platform.machine(), "cpus_online": os.cpu_count(), "load_average_before": os.getloadavg(),
        "ns_per_element": costs, "repeats": args.repeats,
        "statistic": "medians after 2 warm-up runs, figures taking turns: wall ms, process CPU ms, minor page faults per call",
    }, "runs": {}}  # fmt: skip
    print(f"{cpu_name()}, one core ({pinning}), median of {args.repeats} runs, load average {os.getloadavg()[0]:.2f}")
    print("ns per element (in cache): " + ", ".join(f"{name} {ns:.2f}" for name, ns in costs.items()))
    for mode in ("default", "keep") if args.malloc == "both" else (args.malloc,):
        if mode == "keep" and not keep_freed_memory():
            print("\n(mallopt is not available here: no 'keep' run)")
            continue
        result["runs"][mode] = run(args.repeats)
        print_tables(mode, result["runs"][mode])
    result["environment"]["load_average_after"] = os.getloadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwritten to {args.out}")


if __name__ == "__main__":
    main()
