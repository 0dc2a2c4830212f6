"""``conformance grade``: many submissions, each graded in its own process under a
wall-clock limit, a few at a time, with a summary table rewritten as each finishes
(a killed batch keeps everything that finished).
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from urllib.parse import quote

from jinja2 import Environment, PackageLoader, select_autoescape
from tqdm import tqdm

from conformance.grading.glsl import DRIVER_DEPENDENT
from conformance.grading.grade import (
    RUBRIC,
    RUNAWAY_WARNING,
    every_term_off,
    naming_modes,
    ruled_out,
    told_sentence,
    whose_said,
)
from conformance.results import reason_headline

# Renders a case may cost at most, each under --timeout: the render; where it is slow, a warm re-render and two
# of the lab's shaders (grade.grading_run's runaway check); where it fails, three with a term zeroed and one with
# the texture made white (diagnosis).
RENDERS_PER_CASE = 8


RESERVED = {"summary.html", "summary.csv"}  # the batch's own files in OUT
MAX_NAME = 96  # characters of a folder name kept in OUT (a file system allows 255 bytes, and .NAME.log adds 5)


def _unique_names(submissions: list[Path]) -> list[str]:
    """The folder name in OUT of each submission: its own, made unique (``alice``, ``alice-2``; never one another
    submission is called), never one of the batch's files, and short enough for any file system."""
    names, used = [], set()
    for sub in submissions:
        # the name as given: a symlink alice -> bob is alice (a teacher reviewer's alice was graded as bob, bob as bob-2)
        base = Path(os.path.normpath(sub.absolute())).name or "submission"
        raw = os.fsencode(base)  # a name unzipped from another encoding need not be UTF-8
        try:
            raw.decode("utf-8")
            odd = False
        except UnicodeDecodeError:
            odd = True
        if odd or len(raw) > MAX_NAME or base in RESERVED or base.startswith("."):
            kept = raw.lstrip(b".")[: MAX_NAME - 9].decode("utf-8", "ignore")
            base = f"{kept}-{hashlib.sha1(raw).hexdigest()[:8]}"
        name, n = base, 1
        # casefold: Alice and alice are one folder on macOS and Windows
        while name.casefold() in used or name in RESERVED:
            n += 1
            name = f"{base}-{n}"
        used.add(name.casefold())
        names.append(name)
    return names


def _printable(text: str) -> str:
    """``text`` for a terminal: control characters (a folder named with escape sequences) shown as escapes."""
    return "".join(c if c.isprintable() else ascii(c)[1:-1] for c in text)


def _row(name: str, folder: Path, problem: str | None) -> dict:
    row = {"submission": name, "report": f"{quote(name)}/index.html", "status": "graded", "problem": "",
           "score": None, "cases_judged": 0, "cases_skipped": 0, "rubric": {}, "mistakes": [], "warnings": [],
           "names": "", "names_differ": False, "headline": "", "skipped_because": ""}  # what the summary reads, whatever went wrong
    results_file = folder / "results.json"
    if problem or not results_file.is_file():
        row.update(status="error", problem=problem or "no results were written")
        if not results_file.is_file():
            row["report"] = ""
            return row
    results = json.loads(results_file.read_text())
    records = [r for r in results["records"] if r["status"] in ("passed", "failed", "error")]
    row["cases_passed"] = sum(r["status"] == "passed" for r in records)
    row["cases_judged"] = len(records)
    row["cases_skipped"] = sum(r["status"] == "skipped" for r in results["records"])
    # Why cases were left out of the score: a submission that leaves out a light type or a mode is told apart
    # from one that tries it and fails (a reviewer's scored 100 % with the directional light deleted).
    skips = Counter(reason_headline(r["reason"] or "no reason given") for r in results["records"] if r["status"] == "skipped")
    row["skipped_because"] = "; ".join(f"{n} case{'s' if n > 1 else ''}: {why}" for why, n in skips.most_common())
    row["score"] = row["cases_passed"] / len(records) if records else None
    if results.get("submission", {}).get("error"):  # said once, as the problem: not again as every case's skip
        row.update(status="error", problem=results["submission"]["error"], skipped_because="")
    row["rubric"] = results.get("rubric", {})
    row["names"] = results.get("submission", {}).get("names in the feedback", "")
    row["warnings"] = sorted({w for r in results["records"] for w in r.get("info", {}).get("warnings", [])})
    # a role the profile names that the shaders do not declare: their names may differ (then --profile helps)
    row["names_differ"] = any(w.startswith("no uniform for") and "view space" not in w for w in row["warnings"])
    row["mistakes"] = likely_mistakes(results["records"])
    # the sentence of the likely mistakes (none where a mistake explains less than half the failures)
    sentences = Counter(told_sentence(r, records) for r in results["records"]
                        if (r.get("diagnosis", {}).get("mistakes") or [{}])[0].get("id") in row["mistakes"])  # fmt: skip
    if not sentences:  # then what broke most often: a compile error, a timeout
        sentences = Counter(reason_headline(r["reason"]) for r in records if r["status"] == "error")
    if not sentences:  # then what the diagnosis said most often ("nothing was drawn", a term that is off)
        told = [r for r in records if r["status"] == "failed" and r.get("diagnosis", {}).get("sentence")]
        sentences = Counter(told_sentence(r, records) for r in told)
        top = sentences.most_common(1)[0][0] if sentences else None
        # the same sentence with what more was found said after it (a factor that is the case's own number: a
        # teacher's (s + 2) / (2 pi) highlight was headed by the cases too textured to fit it)
        more = Counter({said: n for said, n in sentences.items() if top and said != top and said.startswith(top)})
        if more and more.total() >= sentences[top]:
            sentences = more
            top = sentences.most_common(1)[0][0]
        hints = Counter(e["hint"] for e in row["rubric"].values() if e.get("hint"))
        # where the failures are confined says more than a sentence that blames every term (a teacher's .bgr
        # texture was headed "The ambient, diffuse and specular terms are wrong.")
        # (not over an output a million times too bright, which is said first: a teacher's division by zero)
        if hints and all(every_term_off(r) and not r["diagnosis"].get("nothing_drawn")
                         and "absurd_output" not in r["diagnosis"]
                         for r in told if told_sentence(r, records) == top):  # fmt: skip
            sentences = hints
    row["headline"] = _passing_headline(row["warnings"])
    if sentences:
        top = sentences.most_common(1)[0][0]
        saying = [r for r in records if r.get("diagnosis", {}).get("sentence") and told_sentence(r, records) == top]
        row["headline"] = whose_said(top, saying, records)
    return row


def _passing_headline(warnings: list[str]) -> str:
    """The warning that heads a row no diagnosis or error heads (a submission that passes every case): a right
    image drawn as slowly as a runaway loop's, else the first of what another driver may draw otherwise
    (:data:`~conformance.grading.glsl.DRIVER_DEPENDENT`, most telling first), else none. A teacher reads the score
    and the headline: a pow of a bare dot (NaN on Mesa, clamped to 0) scored 100 % with an empty one."""
    for marks in ((RUNAWAY_WARNING,), DRIVER_DEPENDENT):
        for mark in marks:
            if said := next((w for w in warnings if mark in w), None):
                return said
    return ""


def _earlier_rows(out_dir: Path, graded: set[str]) -> list[dict]:
    """Rows of submissions an earlier batch graded into ``out_dir``: regrading one keeps the others in the summary."""
    rows = []
    for folder in sorted(p for p in out_dir.iterdir() if p.is_dir() and p.name not in graded):
        try:
            is_submission = "path" in json.loads((folder / "results.json").read_text())["submission"]
        except (OSError, ValueError, KeyError, TypeError):
            is_submission = False
        if not is_submission:  # another folder in OUT
            continue
        rows.append({**_row(folder.name, folder, None), "earlier": True})
    return rows


def likely_mistakes(records: list[dict]) -> list[str]:
    """The mistake ids named in the most failing cases (ties all named), where that is at least half of the cases
    that fail or break: a mistake one case of thirteen names is not the submission's (a reviewer's half vector
    left unnormalised was summed up as missing-specular). A render that broke without a diagnosis (a compile error)
    is not counted. Nor is one that more cases of its shading modes rule out than name (:func:`ruled_out`)."""
    counts, modes = Counter(m["id"] for r in records for m in r.get("diagnosis", {}).get("mistakes", [])), naming_modes(records)
    counts = {i: n for i, n in counts.items() if not ruled_out(i, records, modes[i])}
    top = max(counts.values(), default=0)
    # failures a mistake could explain: a compile error or a timeout is diagnosed as nothing
    failing = sum(r["status"] == "failed" or (r["status"] == "error" and bool(r.get("diagnosis"))) for r in records)
    return sorted(i for i, n in counts.items() if n == top) if 2 * top >= failing else []


def _csv_text(value: str) -> str:
    """A cell a spreadsheet shows as text: one starting like a formula (=, +, -, @) gets a leading quote."""
    return "'" + value if value[:1] in ("=", "+", "-", "@", "\t", "\r") else value


def _item_lines(row: dict, items: list[str]) -> list[tuple[str, str]]:
    """(item, feedback) to show under the row's headline: a sentence that is the headline is not said again,
    so "12 of 13 point light cases fail. It looks like ..." becomes "12 of 13 point light cases fail", and a later
    sentence of the headline (a note, the hint on where the failures are) is left off the item."""
    head, lines = row.get("headline", ""), []
    said = set(re.split(r"(?<=\.) (?=[A-Z])", head))
    for item in items:
        r = row.get("rubric", {}).get(item)
        if not r or not r.get("feedback"):
            continue
        if r["score"] is None and not r["feedback"].startswith("not graded"):
            continue  # skipped: the score cell and "Not in the score" say so
        hint = r.get("hint") or ""
        text = r["feedback"].removesuffix(" " + hint) if hint else r["feedback"]
        for sep in (". ", ": ", "; each: "):
            count, _, rest = text.partition(sep)
            if head and rest == head and count.endswith("cases fail"):
                text = count
        # a later sentence the headline says already (a note on an unused uniform) is not said again
        first, *later = re.split(r"(?<=\.) (?=[A-Z])", text)
        text = " ".join([first, *(sentence for sentence in later if sentence not in said)])
        if hint and hint != head:  # where the failures are confined to, unless it heads the row
            text = text.removesuffix(".") + ". " + hint
        lines.append((item, text))
    return lines


def write_summary(rows: list[dict], out_dir: Path) -> tuple[Path, Path]:
    items = [item for item, _ in RUBRIC]
    for row in rows:
        row["item_lines"] = _item_lines(row, items)
    csv_path = out_dir / "summary.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["submission", "status", "score", "cases_judged", "cases_skipped", *items, "mistakes", "headline",
                    "feedback", "problem", "warnings", "skipped_because"])  # fmt: skip
        for row in rows:
            rub = row.get("rubric", {})
            # Items with the same sentence (a compile error) named together; their counts are in the item columns.
            by_text: dict[str, list[str]] = {}
            for i in items:
                if rub.get(i, {}).get("feedback") and rub[i]["score"] is not None:
                    text = rub[i]["feedback"]
                    # what follows "N of M x cases fail": its ": " or "; " (not a path's "../")
                    _, fail, rest = text.partition(" cases fail")
                    said = re.sub(r"^[:;.]? *", "", rest) if fail else text
                    by_text.setdefault(said.removeprefix("each: "), []).append(i)
            feedback = " | ".join(f"{', '.join(names)}: {text}" for text, names in by_text.items())
            w.writerow([
                _csv_text(row["submission"]), row["status"],
                "" if row.get("score") is None else f"{row['score']:.3f}",
                row.get("cases_judged", ""), row.get("cases_skipped", ""),
                *["" if rub.get(i, {}).get("score") is None else f"{rub[i]['passed']}/{rub[i]['judged']}" for i in items],
                " ".join(row.get("mistakes", [])), _csv_text(row.get("headline", "")), _csv_text(feedback),
                _csv_text(row["problem"]),
                _csv_text(" | ".join(row.get("warnings", []))), _csv_text(row.get("skipped_because", "")),
            ])  # fmt: skip
    env = Environment(loader=PackageLoader("conformance.grading", "templates"), autoescape=select_autoescape(["html", "j2"]))
    page = env.get_template("summary.html.j2").render(rows=rows, items=items, created=time.strftime("%Y-%m-%d %H:%M"))
    html_path = out_dir / "summary.html"
    html_path.write_text(page)
    return html_path, csv_path


ARCHIVE_SUFFIXES = (".zip", ".tar", ".tgz", ".gz", ".bz2", ".xz", ".7z", ".rar")


def archive_problem(path: Path) -> str | None:
    """Why ``path``, a packed submission (a zip a student handed in), cannot be graded as it is; None for other files."""
    name = path.name.lower()
    if not path.is_file() or not name.endswith(ARCHIVE_SUFFIXES):
        return None
    stem = path.name[: -len(next(s for s in (".tar.gz", ".tar.bz2", ".tar.xz", *ARCHIVE_SUFFIXES) if name.endswith(s)))]
    unpack = (f"unzip {path.name} -d {stem}" if name.endswith(".zip")
              else f"mkdir {stem} && tar -xf {path.name} -C {stem}" if ".tar" in name or name.endswith(".tgz")
              else f"7z x {path.name} -o{stem}" if name.endswith((".7z", ".rar"))
              else f"unpack it into {stem}/")  # fmt: skip
    return (f"{path.name} is an archive, not a folder: unpack it (e.g. {unpack}) and grade the folder, which must "
            "hold phong.vert and phong.frag")  # fmt: skip


SHADER_SUFFIXES = (".vert", ".frag", ".glsl", ".vs", ".fs", ".vsh", ".fsh")


def path_problem(path: Path) -> str | None:
    """Why ``path``, given as a submission but no folder, cannot be graded, for its row in the summary: a packed
    submission, a path that does not exist (a typo), a lone shader file; None for another file (a README a shell
    glob caught), which the terminal alone is told of. A teacher reviewer's typo and lone phong.frag had no row, and
    the batch exited 0."""
    if path.is_symlink() and not path.exists():  # a diff reviewer's dangling link was called a typo
        return (f"{path.name} is a symbolic link to {os.readlink(path)}, which does not exist: grade the folder the "
                "student handed in")  # fmt: skip
    if not path.exists():
        return f"{path.name}: no such file or folder (a typo in its name?): grade the folder the student handed in"
    if path.is_file() and path.suffix.lower() in SHADER_SUFFIXES:
        return (f"{path.name} is one shader file, not a folder: put the student's phong.vert and phong.frag in a "
                "folder and grade the folder")  # fmt: skip
    return archive_problem(path)


def _snapshot(cases_dir: Path, case_globs, snapshot: Path) -> Path:
    """A copy of ``cases_dir`` in ``snapshot``, with the files its cases refer to outside it at the same place
    relative to it (a case reviewer's mesh at ../../suite/cases/meshes/torus.obj ran in ``run`` and crashed every
    submission of a batch); returns where the cases' copy is."""
    from conformance.cases import load_cases

    shutil.rmtree(snapshot, ignore_errors=True)
    folder = cases_dir.resolve()
    outside = sorted({f.resolve() for c in load_cases(cases_dir, case_globs) for f in c.files
                      if not f.resolve().is_relative_to(folder)})  # fmt: skip
    root = Path(os.path.commonpath([folder, *outside])) if outside else folder
    copy = snapshot / folder.relative_to(root)
    shutil.copytree(folder, copy, symlinks=False)
    for f in outside:
        (snapshot / f.relative_to(root)).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, snapshot / f.relative_to(root))
    return copy


def grade_batch(submissions, out_dir: Path, cases_dir, case_globs=None, jobs=2, timeout=20.0, profile="elte", quiet=False,
                archives=()) -> int:  # fmt: skip
    """Grade each submission folder in its own process; ``archives`` (paths given that are no folder: packed
    submissions, typos, lone files) get a row that says so."""
    from conformance.cases import discover

    out_dir.mkdir(parents=True, exist_ok=True)
    # Every submission is graded on the cases as they were when the batch began: a case edited meanwhile (a
    # reviewer's batch graded some submissions on 18 cases, the rest on 19) must not make two columns of one
    # summary mean different things.
    cases_dir = _snapshot(Path(cases_dir), case_globs, out_dir / ".cases")
    tellable = out_dir / ".tellable"  # what each case's diagnosis need not render, shared (diagnosis._Tellable)
    shutil.rmtree(tellable, ignore_errors=True)
    n_cases = len(discover(cases_dir, case_globs))
    limit = timeout * RENDERS_PER_CASE * n_cases + 120  # a safety net around the per-render limits
    names = _unique_names(list(submissions) + list(archives))
    pending = list(zip(names, submissions))
    running, rows = {}, {}
    for name, packed in zip(names[len(submissions):], archives):  # in the summary, not only on the terminal
        rows[name] = _row(name, out_dir / name, path_problem(packed))
    with tqdm(total=len(pending), disable=quiet, unit="submission", desc="grading") as bar:
        while pending or running:
            while pending and len(running) < max(1, jobs):
                name, sub = pending.pop(0)
                folder = out_dir / name
                cmd = [sys.executable, "-P", "-m", "conformance.grading.grade", str(sub), "--out", str(folder),
                       "--cases", str(cases_dir), "--profile", str(profile), "--timeout", str(timeout),
                       "--tellable", str(tellable)]  # fmt: skip
                for g in case_globs or ():
                    cmd += ["--case", g]
                log = (out_dir / f".{name}.log").open("w")
                running[name] = (subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT), time.monotonic(), log)
            time.sleep(0.1)
            for name, (proc, started, log) in list(running.items()):
                problem = None
                if proc.poll() is None:
                    if time.monotonic() - started <= limit:
                        continue
                    proc.kill()
                    proc.wait()
                    problem = f"timeout: grading took longer than {limit:g} s and was stopped"
                elif proc.returncode != 0:
                    log.flush()
                    tail = (out_dir / f".{name}.log").read_text(errors="replace").strip().splitlines()[-3:]
                    problem = f"grading crashed (exit code {proc.returncode}): {' '.join(tail)}"
                log.close()
                del running[name]
                rows[name] = _row(name, out_dir / name, problem)
                write_summary([rows[n] for n in names if n in rows], out_dir)
                bar.update(1)
    shutil.rmtree(tellable, ignore_errors=True)
    ordered = [rows[n] for n in names]
    html_path, csv_path = write_summary(ordered + _earlier_rows(out_dir, set(names)), out_dir)
    if not quiet:
        for row in ordered:
            score = "-" if row.get("score") is None else f"{100 * row['score']:.0f}%"
            said = " ".join(row.get("mistakes", [])) or row["problem"] or row.get("headline", "")
            print(f"{_printable(row['submission']):28s} {row['status']:7s} {score:>5s}  {_printable(said)}")
    print(f"summary: {html_path} and {csv_path}")
    return 1 if any(r["status"] == "error" and not r.get("cases_judged") for r in ordered) else 0
