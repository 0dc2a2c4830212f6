"""The ``conformance`` command."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from conformance.memory import keep_freed_memory

PROJECT_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CASES = PROJECT_ROOT / "cases"
DEFAULT_SHADERS = PROJECT_ROOT / "shaders" / "reference"
DEFAULT_TIMEOUT = 20.0  # seconds per render

DESCRIPTION = """\
Shading conformance suite: render canonical lighting cases (ambient, diffuse and
specular light; flat, Gouraud and Phong shading; point and directional lights) on
one or more backends and judge every pixel against a NumPy reference with a
per-pixel tolerance derived from an error model.
"""

RUN_DESCRIPTION = """\
Render every case on each backend, judge every pixel of each render against the NumPy
reference's expectation (colour, per-pixel tolerance and don't-care mask), and write
OUT/results.json, OUT/junit.xml and the HTML report OUT/index.html, failures first.
"""

RUN_EPILOG = """\
Backends:
  reference  the NumPy reference itself: float32 evaluation judged against the
             float64 `mesh` expectation, and the tessellation error against the
             `analytic` one (information only)
  gl         GLSL shaders through moderngl on a headless EGL context, each
             render in a separate worker process under --timeout
  mitsuba    Mitsuba 3 with the lab's model as the `lab_phong` integrator
             (llvm_ad_rgb when a libLLVM >= 17 is found, else scalar_rgb;
             CONFORMANCE_MITSUBA_VARIANT=scalar_rgb forces the fallback)
  images     float images a port outside Python rendered from `conformance
             export` (runs when --images DIR is given)

Writes OUT/results.json (schema conformance-results/1), the images it names, the
HTML report OUT/index.html and OUT/junit.xml.
A port of the model to another renderer is judged by the same engine: write a
Backend subclass and pass --backend FILE.py:CLASS (docs/backends.md).
Exit status: 0 when no counted result failed or broke and at least one was judged,
1 otherwise (a failure, an error, nothing judged, or a backend asked for with
--backend that is unavailable), 2 for bad input.

Examples:
  conformance run --backend reference --out reports/ref
  conformance run --backend gl --shaders shaders/mistakes/no-ndl-guard --case '09_*'
  conformance report reports/latest/results.json
"""


GRADE_EPILOG = """\
A submission is a folder with phong.vert + phong.frag and optionally gouraud.* and
flat.* (a shaders.toml may map other file names). Cases whose mode has no shader are
skipped. Rubric items: ambient, diffuse, specular, point light, directional light,
Phong, Gouraud, flat. Exit status: 0 when every submission was graded (whatever its
score), 1 when one could not be graded at all (a path that does not exist, a folder
without a phong.vert + phong.frag pair: the others are graded), 2 for bad input (an
option's value, a case file).

Example:
  conformance grade submissions/* --out reports/grades --jobs 2
"""


def positive_seconds(text: str) -> float:
    """argparse type of a time limit: a number of seconds above 0 (0 or less would limit nothing, or everything)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text} is not a time limit: give seconds above 0, e.g. 20")
    return value


def at_least_one(text: str) -> int:
    """argparse type of a count: a whole number of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text}: give at least 1")
    return value


def _out_problem(out: str, option: str = "--out") -> str | None:
    """Why the output folder cannot be written to, found before any work so that a typo costs no render; None when
    it can (it is made then)."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        return f"{option} {out}: is a file; give a folder to write to"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return f"{option} {out}: cannot be made ({exc.strerror or exc}); give a folder you can write to"
    if not os.access(path, os.W_OK):
        return f"{option} {out}: not writable; give a folder you can write to"
    return None


def _run(args) -> int:
    from conformance.backends.base import BUILTIN, backend_class, backend_names, create_backend
    from conformance.harness import availability_of, run_cases
    from conformance.results import counted, exit_status

    given_out = args.out  # its problem is told in the user's words
    # Absolute from here on: a port that changes the working directory (a renderer loading its assets) had the
    # whole output written under another folder (a port reviewer's went to /out, the summary naming the first).
    given = {}  # absolute -> as the user wrote it
    for option in ("cases", "shaders", "images", "out"):
        if value := getattr(args, option):
            absolute = str(Path(value).absolute())
            given[absolute] = value
            setattr(args, option, absolute)
    said = _in_words_given(given)
    cases = _cases(args, said)
    if cases is None:
        return 2
    problem = _out_problem(given_out)  # after the cases: it makes the folder
    if problem:
        print(f"conformance: {problem}", file=sys.stderr)
        return 2
    names = args.backend or backend_names()
    if "images" in (args.backend or ()) and not args.images:
        print("conformance: --backend images needs --images DIR, the folder `conformance export` wrote",
              file=sys.stderr)  # fmt: skip
        return 2
    args.timeout_given = args.timeout is not None  # a port that takes none is told so only then
    args.timeout = DEFAULT_TIMEOUT if args.timeout is None else args.timeout
    options = {"shaders": args.shaders, "gl_renderer": args.gl_renderer, "timeout": args.timeout, "profile": args.profile,
               "images": args.images, "images_expectation": args.images_expectation,
               "images_world_coordinates": args.images_world_coordinates, "images_cracks": args.images_cracks}  # fmt: skip
    backends = []
    for n in names:
        try:
            backend_class(n)
        except KeyError as exc:  # no such backend: bad input
            print(f"conformance: {exc.args[0]}", file=sys.stderr)
            return 2
        try:
            backends.append(create_backend(n, **options))
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - a port's constructor: whatever it raises, say which and why
            # it cannot run here (a device that does not open), as an unavailable backend cannot: exit 1, not 2
            print(said(f"conformance: backend {n} cannot be made: {type(exc).__name__}: {exc}"), file=sys.stderr)
            return 1

    for n, b in zip(names, backends):
        if ":" in n and b.name in BUILTIN:  # its records would read as the built-in's (gl/mesh)
            print(f"conformance: backend {n} calls itself {b.name!r}, a built-in backend's name: give it a name of "
                  'its own (name = "myport")', file=sys.stderr)  # fmt: skip
            return 2
    seen = [b.name for b in backends]
    twice = sorted({n for n in seen if seen.count(n) > 1})
    if twice or not all(seen):  # records, images and the report are keyed by name
        why = (f"{', '.join(map(repr, twice))} given twice" if twice else
               f"{type(backends[seen.index('')]).__name__} has no name: set name = \"myport\" on the class")
        print(f"conformance: every backend needs a name of its own: {why}", file=sys.stderr)
        return 2
    availability = {b.name: availability_of(b) for b in backends}
    for b in backends:
        if availability[b.name].fatal:  # the user asked for something that cannot be: never fall back silently
            print(said(f"conformance: backend {b.name}: {availability[b.name].reason}"), file=sys.stderr)
            return 2
    if not args.backend:  # "every available backend"
        backends = [b for b in backends if availability[b.name].ok]
    for warning in _ignored_options(args, backends):
        print(f"conformance: {warning}", file=sys.stderr)
    results = run_cases(cases, backends, Path(args.out), quiet=args.quiet, command=_command_line(sys.argv),
                        on_failure=_likely_mistake)  # fmt: skip
    if _rule_out_by_passes(results["records"], cases):
        from conformance.results import write_results

        write_results(results, Path(args.out))
    _print_summary(results, Path(args.out))
    from conformance.report import write_reports

    html, _ = write_reports(results, Path(args.out))
    print(f"report: {html}")
    # A backend asked for by name that cannot run here tested nothing: never a green run.
    missing = [b for b in backends if not availability[b.name].ok]
    for b in missing:
        print(said(f"conformance: backend {b.name} was asked for but is unavailable: {availability[b.name].reason}"),
              file=sys.stderr)  # fmt: skip
    if not any(counted(r) and r["status"] != "skipped" for r in results["records"]):
        # a port reviewer's backend whose every expectation is informational was told its records were skipped
        why = ("every record was skipped (the reasons are above)" if any(counted(r) for r in results["records"])
               or not results["records"] else "every record is information, which never counts (the backend's "
               "informational expectations)")  # fmt: skip
        print(f"conformance: nothing was judged: {why}; exit status 1", file=sys.stderr)
    return 1 if missing else exit_status(results)


def _command_line(argv: list[str]) -> list[str]:
    """The command as a user would type it again: ``python -m conformance`` runs it as ``.../__main__.py``."""
    if argv and Path(argv[0]).name in ("__main__.py", "cli.py"):
        return [Path(sys.executable).name, "-m", "conformance", *argv[1:]]
    return ["conformance", *argv[1:]] if argv and Path(argv[0]).name == "conformance" else list(argv)


def _ignored_options(args, backends) -> list[str]:
    """One line per option given for a backend that does not run (a typo'd --shaders would otherwise go unnoticed),
    and for a --timeout a backend's constructor does not take (a port engineer's hung render ran on unbounded)."""
    import inspect

    classes, names = {type(b).__name__ for b in backends}, [b.name for b in backends]
    images = [o for o, given in (("--images", args.images), ("--images-expectation", args.images_expectation != "mesh"),
                                 ("--images-world-coordinates", args.images_world_coordinates),
                                 ("--images-cracks", args.images_cracks)) if given]  # fmt: skip
    gl = [o for o, given in (("--shaders", args.shaders != str(DEFAULT_SHADERS)), ("--profile", args.profile != "elte"),
                             ("--gl-renderer", args.gl_renderer != "any")) if given]  # fmt: skip
    out = []
    if images and "images" not in names:
        out.append(f"{', '.join(images)} ignored: no images backend runs (--backend images)")
    if gl and "GLBackend" not in classes:
        out.append(f"{', '.join(gl)} ignored: no gl backend runs")
    if args.timeout_given:  # the default is the gl backend's own
        for b in (b for b in backends if not type(b).__module__.startswith("conformance.backends.")):  # ports
            params = inspect.signature(type(b)).parameters.values()
            if not any(p.name == "timeout" or p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
                out.append(f"--timeout ignored by the {b.name} backend: its constructor takes no timeout, so its "
                           "renders are not bounded (take timeout=... and stop a render that runs longer)")  # fmt: skip
    return out


def _likely_mistake(case, backend, render, expectation, verdict) -> dict:
    """The known mistakes that explain a failed ``mesh`` render (the reference renders each and compares), for the
    report; the term check, which re-renders with Ka, Kd or Ks zeroed, is for the gl backend's grading only.
    A render that is an error for its NaN output is diagnosed too: the mistakes that make NaN where it does."""
    if expectation.kind != "mesh" or backend.name == "reference":
        return {}
    import numpy as np

    from conformance.grading import diagnosis

    mistakes = diagnosis.diagnose_mistakes(case, render.image, expectation)
    # Then what no fixed image names: an output curve, a way the lab admits (which run judges strictly), a port's
    # own coverage, a ray caster judged as a rasteriser. The admissible ways before the coverage: the derivatives'
    # face normal is least precise on the edges, and a coverage gap's colours are another triangle's, far off.
    found = mistakes or [diagnosis.diagnose_output_curve(render.image, expectation)
                         or diagnosis.diagnose_cracks(render.image, expectation, np.asarray(case.scene.background))
                         or diagnosis.diagnose_admissible(case, render.image, expectation)
                         or diagnosis.diagnose_coverage(render.image, expectation)]  # fmt: skip
    mistakes = ([m for m in found if m] or _ray_cast(case, render.image, verdict)
                or _geometry(case, render, expectation, port=backend.name != "gl"))  # fmt: skip
    if not mistakes and backend.name != "gl":  # after the image's own precision (output-precision): the maths'
        mistakes = [m for m in [diagnosis.diagnose_half_precision(case, render.image, expectation)] if m]
    if backend.name == "gl":  # the driver is OpenGL: edge pixels it draws otherwise are the model's to explain
        mistakes = [{**m, "fix": "the GL driver draws the pixels on these edges otherwise than the reference models "
                     "it (docs/backends.md); with the lab's shaders that is a gap in the error model: report it, "
                     "with this case"} if m["id"] in ("coverage", "cracks") else m for m in mistakes]  # fmt: skip
    if not mistakes:
        return {}
    return {"diagnosis": {"mistakes": mistakes, "terms": {}, "sentence": diagnosis.sentence(mistakes, {})}}


def _rule_out_by_passes(records: list[dict], cases) -> bool:
    """Drop from each failed ``mesh`` record's likely mistakes those a case the same backend passed would have
    failed, where another stays named (a port engineer's directional light taken the wrong way was told "the
    diffuse term is missing, or the light direction's sign, or ...", though every point-light case passed); the
    grader's own rule-out (:func:`conformance.grading.grade._rule_out_by_passes`) per backend. Whether any changed."""
    from conformance.grading.diagnosis import sentence
    from conformance.grading.grade import _rule_out_by_passes as rule_out

    changed = False
    for name in sorted({r["backend"] for r in records if r["expectation"] == "mesh" and r.get("diagnosis")}):
        own = [r for r in records if r["backend"] == name and r["expectation"] == "mesh" and not r.get("informational")]
        rule_out(own, cases)
        passed_out = {m for r in own if r["status"] == "passed" for m in r.pop("ruled_out", [])}
        for r in own:
            named = r.get("diagnosis", {}).get("mistakes", [])
            kept = [m for m in named if m["id"] not in passed_out]
            if named and kept and len(kept) < len(named):
                r["diagnosis"].update(mistakes=kept, sentence=sentence(kept, {}),
                                      ruled_out=sorted({m["id"] for m in named} - {m["id"] for m in kept}))  # fmt: skip
                changed = True
    return changed


def _geometry(case, render, expectation, port: bool = True) -> list[dict]:
    """A background of another colour, or else the object drawn elsewhere (with a port's fix, for a port): no known
    mistake's image shows either (:func:`~conformance.grading.diagnosis.diagnose_background`, ``diagnose_outline``)."""
    import numpy as np

    from conformance.grading.diagnosis import diagnose_background, diagnose_outline

    background = np.clip(np.asarray(case.scene.background, float), 0, 1)
    if wrong := diagnose_background(render.image, expectation, background):
        if wrong["id"] == "background" and port:  # a mistake of the whole image, the background too? (a port
            # reviewer's sRGB-encoded image of case 22 was told only that its background is another colour)
            from conformance.grading.diagnosis import diagnose_mistakes, diagnose_output_curve

            image = np.array(render.image[..., :3], dtype=np.float64)
            image[~expectation.coverage & (expectation.mask == 0)] = background
            named = (diagnose_mistakes(case, image, expectation)
                     or [m for m in [diagnose_output_curve(image, expectation)] if m])  # fmt: skip
            shown = np.asarray(wrong["evidence"]["colour"])
            # the background too where the mistake, applied to the whole image, gives the colour it shows; else
            # both are said (a second diff reviewer's missing ambient beside a black background was "..., the
            # background too", and the background's own fix lost)
            if named and all(np.abs(_whole_image(m, background) - shown).max() <= 1e-3 for m in named):
                return [{**m, "description": f"{m['description']}, the background too"} for m in named]
            if named:
                return [*named, wrong]
        return [wrong]
    found = diagnose_outline(render.image, expectation, background)
    if found and not port:  # shaders: gl_Position, as the grader says
        return [found]
    return [{**found, "fix": "place the vertices as OpenGL does: gl_Position = proj * view * world * (x, y, z, 1) "
             "with the case's camera (lookAt, a perspective of fov_y and width / height, near, far), then the "
             "viewport; draw the triangles of drawn_mesh(case.scene) (docs/backends.md)"}] if found else []  # fmt: skip


def _whole_image(mistake: dict, colour):
    """The colour ``colour`` becomes under ``mistake`` applied to the whole image (an output transform: a curve,
    an encoding, channels reversed, 8 bits), or NaN where the mistake is no such transform."""
    import numpy as np

    from conformance.grading.variants import MISTAKES, shader_output

    c = np.clip(np.asarray(colour, dtype=np.float64), 0.0, 1.0)
    if mistake["id"] == "output-curve":
        return c ** mistake["evidence"]["exponent"]
    v = next((m for m in MISTAKES if m.id == mistake["id"]), None)
    if v is None or not (v.srgb or v.channels_reversed or v.output_8bit):
        return np.full(3, np.nan)
    c = shader_output(v, c)
    return np.round(c * 255) / 255 if v.output_8bit else c  # as render_variant rounds the whole image


def _ray_cast(case, image, verdict) -> list[dict]:
    """A render that fails the triangles but passes the ideal surface cast at pixel centres (or fails it on a tenth
    of the pixels at most) is a ray caster judged as a rasteriser: say which expectation it wants."""
    from conformance.judge import judge
    from reference_impl.expectation import AnalyticUnavailable, analytic_expectation

    if "failing_pixels" not in (verdict.metrics or {}):  # an error that judged no pixel (a non-finite tolerance)
        return []
    try:
        ideal = judge(image, analytic_expectation(case.scene), case.masked_share_cap, case.extra_tolerance)
    except AnalyticUnavailable:  # a mesh case, or a clipped surface
        return []
    m = ideal.metrics
    if ideal.status == "error" or m["masked_share"] > m["masked_share_cap"] or (
            m["failing_pixels"] > verdict.metrics["failing_pixels"] / 10):  # fmt: skip
        return []
    return [{"id": "ray-cast-surface", "description": "the image shows the ideal surface ray cast at pixel centres, "
             "not the case's triangles", "fix": "a ray caster is judged against the analytic expectation "
             "(--images-expectation analytic, or expectations = (\"analytic\",) in its Backend class)",
             "evidence": {"failing_pixels_mesh": verdict.metrics["failing_pixels"],
                          "failing_pixels_analytic": ideal.metrics["failing_pixels"]}}]  # fmt: skip


def _export(args) -> int:
    from conformance.export import export_cases

    cases = _cases(args)
    if cases is None:
        return 2
    problem = _out_problem(args.out)
    if problem:
        print(f"conformance: {problem}", file=sys.stderr)
        return 2
    manifest = export_cases(cases, Path(args.out))
    print(f"{len(cases)} case{'s' * (len(cases) != 1)} exported: {manifest}; render each into {Path(args.out) / 'renders'}/CASE.pfm, then: "
          f"conformance run --backend images --images {args.out}"
          + (f" --cases {args.cases}" if Path(args.cases).resolve() != DEFAULT_CASES.resolve() else "")
          + "".join(f" --case '{g}'" for g in args.case or ()))  # fmt: skip
    return 0


def _report(args) -> int:
    from conformance.report import write_reports
    from conformance.results import read_results

    try:
        results = read_results(args.results)
    except ValueError as exc:
        print(f"conformance: {exc}", file=sys.stderr)
        return 2
    results_dir = Path(args.results).parent
    html, junit = write_reports(results, results_dir, Path(args.out) if args.out else results_dir)
    print(f"report: {html}\njunit: {junit}")
    return 0


def _in_words_given(given: dict[str, str]):
    """A message with the absolute paths ``given`` maps back to the user's spelling of them (``--cases mycases``
    is told ``mycases/x.toml``, not ``/home/.../mycases/x.toml``); longest first, so a folder inside another
    given one keeps its own spelling."""
    def said(text: str) -> str:
        for absolute in sorted(given, key=len, reverse=True):
            text = text.replace(absolute, given[absolute])
        return text

    return said


def _cases(args, said=str):
    """The cases ``--cases`` and ``--case`` select, or None when that is bad input (said on stderr, through
    ``said``)."""
    from conformance.cases import BadCaseFiles, CaseError, load_cases

    if _no_cases(args, said):
        return None
    try:
        return load_cases(args.cases, args.case)
    except CaseError as exc:
        several = isinstance(exc, BadCaseFiles)
        print(said(f"conformance: bad case file{'s' if several else ''}: {exc}\n"
                   f"Nothing was run: fix the file{'s' if several else ''}, or leave {'them' if several else 'it'} "
                   "out with --case GLOB (the cases whose names match)"),
              file=sys.stderr)  # fmt: skip
        return None


def _no_cases(args, said=str) -> bool:
    """Say so (and return True) when ``--cases`` is no folder or no case in it matches ``--case``."""
    from conformance.cases import case_folder_problem

    problem = case_folder_problem(args.cases, args.case)
    if problem:
        print(said(f"conformance: {problem}"), file=sys.stderr)
    return problem is not None


def _grade(args) -> int:
    from conformance.grading.batch import grade_batch, path_problem

    folders = [Path(s) for s in args.submissions if Path(s).is_dir()]
    packed = {s: path_problem(Path(s)) for s in args.submissions if not Path(s).is_dir()}
    archives = [Path(s) for s, why in packed.items() if why]  # a row in the summary each
    for s, why in packed.items():  # a shell glob may catch a stray file (a README): say so, go on
        why = why or "not a folder (a submission is a folder with phong.vert and phong.frag)"
        print(f"conformance: skipping {s}: {why}", file=sys.stderr)
    if not folders and not archives:
        given = len(args.submissions)
        print(f"conformance: {'the path' if given == 1 else f'none of the {given} paths'} given "
              f"{'is not' if given == 1 else 'is'} a submission folder (a folder with phong.vert and phong.frag)",
              file=sys.stderr)  # fmt: skip
        return 2
    if _cases(args) is None:  # every bad case file said before any submission is graded
        return 2
    from conformance.grading.profiles import load_profile

    try:  # once, before any submission: a bad profile would fail each of them alike
        load_profile(args.profile)
    except ValueError as exc:
        print(f"conformance: {exc}", file=sys.stderr)
        return 2
    return grade_batch(folders, Path(args.out), args.cases, args.case, args.jobs, args.timeout, args.profile, args.quiet,
                       archives)  # fmt: skip


def _catches(args) -> int:
    from conformance.grading.catches import said, what_cases_catch, write

    cases = _cases(args)
    if cases is None:
        return 2
    if args.json and (problem := _out_problem(str(Path(args.json).parent), "--json FILE: its folder")):
        print(f"conformance: {problem}", file=sys.stderr)
        return 2
    found = what_cases_catch(cases, progress=not args.quiet and sys.stderr.isatty())
    print(said(found))
    if args.json:
        write(found, Path(args.json))
        print(f"written to {args.json}")
    return 0


def _random_cases(args) -> int:
    from conformance.random_cases import write_random_cases

    problem = next((f"--mesh {m}: no such file; give a Wavefront OBJ file" for m in args.mesh or () if not m.is_file()),
                   None) or _out_problem(args.out, "OUT")  # fmt: skip
    if problem:
        print(f"conformance: {problem}", file=sys.stderr)
        return 2
    try:
        paths = write_random_cases(Path(args.out), args.count, args.seed, args.mesh or (), args.extreme)
    except (OSError, ValueError, RuntimeError) as exc:  # a mesh that cannot be read, or never shows enough
        print(f"conformance: {exc}", file=sys.stderr)
        return 2
    print(f"{len(paths)} random cases in {args.out}; judge them with: conformance run --cases {args.out}")
    return 0


# An informational record (the reference's mesh against the analytic surface) never counts:
# it is said to differ or agree, not to fail or pass.
_INFO_STATUS = {"failed": ("differs", "differing"), "passed": ("agrees", "agreeing")}  # a record's, the count's


def _shown_status(record: dict) -> str:
    return _INFO_STATUS.get(record["status"], (record["status"],))[0] if record.get("informational") else record["status"]


def _shortened(text: str, most: int | None) -> str:
    """``text`` cut at a word boundary to at most ``most`` characters, with "..." where it was cut; None: whole."""
    if most is None or len(text) <= most:
        return text
    return text[: most - 3].rsplit(" ", 1)[0] + " ..."


def _print_summary(results: dict, out: Path) -> None:
    from conformance.results import reason_headline

    counts: dict[str, int] = {}
    for r in results["records"]:
        key = f"{_INFO_STATUS.get(r['status'], (r['status'],))[-1]} (info)" if r.get("informational") else r["status"]
        counts[key] = counts.get(key, 0) + 1
    width = max(len(r["case"]) for r in results["records"])
    for r in results["records"]:
        m = r["metrics"] or {}
        line = f"{r['case']:<{width}}  {r['backend'] + '/' + r['expectation']:<20} {_shown_status(r):<8}"
        if m:
            line += f" max err {m['max_abs_error']:.2e}  failing {m['failing_pixels']:>6}  masked {m['masked_pixels']:>5}"
        elif r["reason"]:
            line += f" {_shortened(reason_headline(r['reason']), None if r['status'] == 'error' else 90)}"
        if r.get("informational"):
            line += "  (information, not counted)"
        print(line)
        fix = next((s for s in r["reason"].splitlines() if s.startswith("Fix:")), None) if r["status"] == "error" else None
        if fix:  # what to do about a broken render (a compile error's, a missing file's), under its line
            print(f"{'':<{width}}  {fix}")
    print(", ".join(f"{n} {k}" for k, n in sorted(counts.items())) + f"; results in {out / 'results.json'}")


class _Version(argparse.Action):
    """``--version``: the version is looked up (git) only when asked for."""

    def __call__(self, parser, namespace, values, option_string=None):
        from conformance.results import suite_version

        print(f"{parser.prog} {suite_version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="conformance", description=DESCRIPTION,
                                     epilog="`conformance COMMAND --help` explains each command's options;\n"
                                            "the documentation is in docs/ (README.md has the tour).",
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("--version", action=_Version, nargs=0, help="print the suite's version (and git commit) and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run = sub.add_parser("run", help="render and judge the cases", description=RUN_DESCRIPTION, epilog=RUN_EPILOG,
                         formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    run.add_argument("--backend", action="append", metavar="NAME",
                     help="backend to run (repeatable): a name below, or FILE.py:CLASS / MODULE:CLASS for one of "
                          "your own (docs/backends.md); default: every available backend; one asked for by name "
                          "that cannot run here makes the exit status 1")  # fmt: skip
    run.add_argument("--case", action="append", metavar="GLOB",
                     help="only cases whose name (the file name without .toml) matches, e.g. '05_*': quote it for "
                          "the shell (repeatable)")  # fmt: skip
    run.add_argument("--cases", default=str(DEFAULT_CASES), metavar="DIR", help="folder of case files (default: %(default)s)")
    run.add_argument("--shaders", default=str(DEFAULT_SHADERS), metavar="DIR",
                     help="GLSL folder for the gl backend (default: %(default)s)")  # fmt: skip
    run.add_argument("--gl-renderer", default="any", metavar="SUBSTRING",
                     help="refuse to run unless GL_RENDERER contains this (e.g. llvmpipe, NVIDIA); default: any")  # fmt: skip
    run.add_argument("--profile", default="elte", metavar="NAME_OR_FILE",
                     help="binding profile: GLSL names for each role (default: %(default)s; see shaders/profiles/)")  # fmt: skip
    run.add_argument("--timeout", type=positive_seconds, default=None, metavar="S",  # None: not given (_run)
                     help=f"wall-clock limit per render in seconds (gl backend, and a port whose constructor "
                          f"takes timeout; default: {DEFAULT_TIMEOUT:g})")  # fmt: skip
    run.add_argument("--images", metavar="DIR",
                     help="images backend: the folder `conformance export` wrote, with the port's renders in "
                          "DIR/renders/CASE.pfm (or .npy)")  # fmt: skip
    run.add_argument("--images-expectation", default="mesh", choices=("mesh", "analytic"),
                     help="images backend: what the images are judged against (default: %(default)s; analytic "
                          "for a port that ray casts the ideal surfaces)")  # fmt: skip
    run.add_argument("--images-world-coordinates", action="store_true",
                     help="images backend: the port is handed the vertices and the eye in float32 world coordinates "
                          "(a ray tracer), not a camera-relative MVP: far from the origin their rounding is allowed "
                          "(docs/error-model.md, item 8b)")  # fmt: skip
    run.add_argument("--images-cracks", action="store_true",
                     help="images backend: the port's ray-triangle test is not watertight, so a ray may slip through "
                          "at a shared edge (mask reason crack)")  # fmt: skip
    run.add_argument("--out", default="reports/latest", metavar="DIR", help="output folder (default: %(default)s)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=_run)
    export = sub.add_parser(
        "export", help="write the cases for a port outside Python (JSON, OBJ, PFM), to judge its images with "
        "--backend images", description="Write OUT/manifest.json and, per case, OUT/CASE/case.json (camera, "
        "matrices, material, light, texture, shading, background), OUT/CASE/mesh.obj (the triangles to draw) and "
        "OUT/CASE/texture.pfm. The port writes OUT/renders/CASE.pfm (float RGB, linear, bottom row first as "
        "glReadPixels gives it) or CASE.npy (row 0 at the top); then: conformance run --backend images --images OUT.",
    )  # fmt: skip
    export.add_argument("--out", required=True, metavar="DIR", help="folder to write to")
    export.add_argument("--cases", default=str(DEFAULT_CASES), metavar="DIR",
                        help="folder of case files (default: %(default)s)")  # fmt: skip
    export.add_argument("--case", action="append", metavar="GLOB", help="only cases whose name matches (repeatable)")
    export.set_defaults(func=_export)
    report = sub.add_parser("report", help="rebuild the HTML report and junit.xml from a results.json",
                            description="Rebuild OUT/index.html and OUT/junit.xml from RESULTS_JSON and the image "
                            "and data files it names (nothing is rendered again).")  # fmt: skip
    report.add_argument("results", metavar="RESULTS_JSON", help="a results.json written by conformance run")
    report.add_argument("--out", metavar="DIR",
                        help="output folder (default: the results file's folder); another one gets a copy of "
                             "results.json and of the images it names, so that it can be zipped and shared")  # fmt: skip
    report.set_defaults(func=_report)
    grade = sub.add_parser(
        "grade", help="grade student submissions (folders of GLSL shaders)", epilog=GRADE_EPILOG,
        description="Grade each SUBMISSION_DIR in its own process under a wall-clock limit: judge its shaders\n"
        "against every case (allowing the admissible ways of writing the model), diagnose each failure,\n"
        "score the rubric items, and write OUT/NAME/results.json + index.html and OUT/summary.html +\n"
        "summary.csv.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    grade.add_argument("submissions", nargs="+", metavar="SUBMISSION_DIR",
                       help="a student's folder of shaders (phong.vert + phong.frag, optionally gouraud.* and "
                            "flat.*); the folder's name is the submission's in the summary")  # fmt: skip
    grade.add_argument("--out", default="reports/grades", metavar="DIR", help="output folder (default: %(default)s)")
    grade.add_argument("--jobs", type=at_least_one, default=2, metavar="N", help="submissions graded at once (default: %(default)s)")
    grade.add_argument("--timeout", type=positive_seconds, default=DEFAULT_TIMEOUT, metavar="S",
                       help=f"limit per render, seconds (default: {DEFAULT_TIMEOUT:g}); a submission's whole grading "
                            "is limited to that times the renders a case may cost (a few: the term re-renders), times "
                            "the cases, plus 2 minutes")  # fmt: skip
    grade.add_argument("--profile", default="elte", metavar="NAME_OR_FILE", help="binding profile (default: %(default)s)")
    grade.add_argument("--cases", default=str(DEFAULT_CASES), metavar="DIR",
                       help="folder of case files (default: %(default)s)")  # fmt: skip
    grade.add_argument("--case", action="append", metavar="GLOB", help="only cases whose name matches (repeatable)")
    grade.add_argument("--quiet", action="store_true", help="no progress bar")
    grade.set_defaults(func=_grade)
    catches = sub.add_parser(
        "catches", help="which known mistakes each case catches (a case author's check; no shader, no GPU)",
        description="Render each case under every known mistake a student's shaders can make (the reference's "
        "model of each, as the diagnosis does) and judge it as grading does: a mistake is caught where its image "
        "fails the case. Prints, per case, how many it catches and which it misses, then the mistakes no case "
        "catches. A case that cannot be judged is said with its reason. About a second per case at 256 x 256.",
    )  # fmt: skip
    catches.add_argument("--cases", default=str(DEFAULT_CASES), metavar="DIR",
                         help="folder of case files (default: %(default)s)")  # fmt: skip
    catches.add_argument("--case", action="append", metavar="GLOB", help="only cases whose name matches (repeatable)")
    catches.add_argument("--json", metavar="FILE", help="also write the table as JSON to FILE")
    catches.add_argument("--quiet", action="store_true", help="no progress bar")
    catches.set_defaults(func=_catches)
    rand = sub.add_parser(
        "random-cases", help="write random valid case files (a stress run of the error model or a backend)",
        description="Write --count random valid cases to OUT (and the mesh they may use): any camera, transform, "
        "material, exponent, light, texture and shading mode, 64-160 pixels on a side. The same seed writes the same "
        "files. Then: conformance run --cases OUT.",
    )  # fmt: skip
    rand.add_argument("out", metavar="OUT", help="folder to write the cases to")
    rand.add_argument("--count", type=at_least_one, default=40, metavar="N", help="how many (default: %(default)s)")
    rand.add_argument("--seed", type=int, default=1, metavar="S", help="random seed (default: %(default)s)")
    rand.add_argument("--mesh", action="append", type=Path, metavar="FILE",
                      help="an OBJ mesh that every case shows instead of the shipped objects, with the "
                      "camera and light around its centre, scaled to its size (repeatable)")  # fmt: skip
    rand.add_argument("--extreme", action="store_true",
                      help="wider ranges, where float32 runs out: each scene scaled by 0.01 to 1000 and moved up "
                      "to 30 000 from the origin, exponents 0.05 to 1e5, checkers of a few hundred texels; "
                      "many such cases cannot be judged and are skipped with the reason")  # fmt: skip
    rand.set_defaults(func=_random_cases)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    keep_freed_memory()  # 10-25 % of a reference run is page faults otherwise (conformance/memory.py)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
