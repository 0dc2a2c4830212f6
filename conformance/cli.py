"""The ``conformance`` command."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CASES = PROJECT_ROOT / "cases"
DEFAULT_SHADERS = PROJECT_ROOT / "shaders" / "reference"

DESCRIPTION = """\
Shading conformance suite: render canonical lighting cases (ambient, diffuse and
specular light; flat, Gouraud and Phong shading; point and directional lights) on
one or more backends and judge every pixel against a NumPy reference with a
per-pixel tolerance derived from an error model.
"""

RUN_EPILOG = """\
Backends:
  reference  the NumPy reference itself: float32 evaluation judged against the
             float64 `mesh` expectation, and the tessellation error against the
             `analytic` one (information only)
  gl         GLSL shaders through moderngl on a headless EGL context

Writes OUT/results.json (schema conformance-results/1) and the images it names.
Exit status: 0 when no counted result failed or broke, 1 otherwise, 2 for bad input.

Examples:
  conformance run --backend reference --out reports/ref
  conformance run --backend gl --shaders shaders/mistakes/no_ndl_guard --case '09_*'
"""


def _run(args) -> int:
    from conformance.backends.base import backend_names, create_backend
    from conformance.cases import CaseError, load_cases
    from conformance.harness import run_cases
    from conformance.results import exit_status

    try:
        cases = load_cases(args.cases, args.case)
    except CaseError as exc:
        print(f"conformance: bad case file: {exc}", file=sys.stderr)
        return 2
    if not cases:
        pattern = " or ".join(args.case) if args.case else "*"
        print(f"conformance: no case in {args.cases} matches {pattern}", file=sys.stderr)
        return 2
    names = args.backend or backend_names()
    unknown = [n for n in names if n not in backend_names()]
    if unknown:
        print(f"conformance: unknown backend {unknown[0]!r}; known: {', '.join(backend_names())}", file=sys.stderr)
        return 2
    options = {"shaders": args.shaders, "gl_renderer": args.gl_renderer, "timeout": args.timeout, "profile": args.profile}
    backends = [create_backend(n, **options) for n in names]
    for b in backends:
        if b.availability().fatal:  # the user asked for something that cannot be: never fall back silently
            print(f"conformance: backend {b.name}: {b.availability().reason}", file=sys.stderr)
            return 2
    if not args.backend:  # "every available backend"
        backends = [b for b in backends if b.availability().ok]
    results = run_cases(cases, backends, Path(args.out), quiet=args.quiet, command=sys.argv)
    _print_summary(results, Path(args.out))
    return exit_status(results)


def _print_summary(results: dict, out: Path) -> None:
    counts: dict[str, int] = {}
    for r in results["records"]:
        key = r["status"] + (" (info)" if r.get("informational") else "")
        counts[key] = counts.get(key, 0) + 1
    width = max(len(r["case"]) for r in results["records"])
    for r in results["records"]:
        m = r["metrics"] or {}
        line = f"{r['case']:<{width}}  {r['backend'] + '/' + r['expectation']:<20} {r['status']:<8}"
        if m:
            line += f" max err {m['max_abs_error']:.2e}  failing {m['failing_pixels']:>6}  masked {m['masked_pixels']:>5}"
        elif r["reason"]:
            line += f" {r['reason'].splitlines()[0][:90]}"
        if r.get("informational"):
            line += "  (information)"
        print(line)
    print(", ".join(f"{n} {k}" for k, n in sorted(counts.items())) + f"; results in {out / 'results.json'}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="conformance", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run = sub.add_parser("run", help="render and judge the cases", description=DESCRIPTION, epilog=RUN_EPILOG,
                         formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    run.add_argument("--backend", action="append", metavar="NAME",
                     help="backend to run (repeatable); default: every available backend")  # fmt: skip
    run.add_argument("--case", action="append", metavar="GLOB", help="only cases whose name matches (repeatable)")
    run.add_argument("--cases", default=str(DEFAULT_CASES), metavar="DIR", help="folder of case files (default: %(default)s)")
    run.add_argument("--shaders", default=str(DEFAULT_SHADERS), metavar="DIR",
                     help="GLSL folder for the gl backend (default: %(default)s)")  # fmt: skip
    run.add_argument("--gl-renderer", default="any", metavar="SUBSTRING",
                     help="refuse to run unless GL_RENDERER contains this (e.g. llvmpipe, NVIDIA); default: any")  # fmt: skip
    run.add_argument("--profile", default="elte", metavar="NAME_OR_FILE",
                     help="binding profile: GLSL names for each role (default: %(default)s; see shaders/profiles/)")  # fmt: skip
    run.add_argument("--timeout", type=float, default=20.0, metavar="S",
                     help="wall-clock limit per render in seconds (gl backend; default: %(default)s)")  # fmt: skip
    run.add_argument("--out", default="reports/latest", metavar="DIR", help="output folder (default: %(default)s)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=_run)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
