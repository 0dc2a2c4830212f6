"""``index.html``: the conformance report, a pure function of ``results.json`` and the files it names.

``render_report(results, results_dir, out_dir)`` reads the records, the images and the
float data (``.npz``) they name under ``results_dir``, and writes into ``out_dir``:

- ``index.html``: one page, its style and its small script inline (no CDN, nothing
  fetched; a Content-Security-Policy lets only that script run);
- the named PNG and ``.npz`` files, copied when ``out_dir`` is another folder, so the
  folder can be zipped and opened anywhere;
- ``report-assets/``: what the report derives per record (|error| heatmap, tolerance
  exceedance mask, don't-care mask) and the error-over-tolerance plot.

Every string from a results file (case files, descriptions, shader paths, compile logs,
backend info) reaches the page through Jinja2 with autoescape on; file names become
percent-encoded relative URLs and only files inside ``results_dir`` are linked.
"""

from __future__ import annotations

import base64
import hashlib
import json
import re
import shlex
import shutil
import tomllib
import zipfile
from pathlib import Path
from urllib.parse import quote

import numpy as np
from jinja2 import Environment, FileSystemLoader, StrictUndefined
from markupsafe import Markup
from PIL import Image

from conformance.results import reason_headline
from reference_impl.tolerance import MASK_REASONS

TEMPLATES = Path(__file__).with_name("templates")
ASSETS = "report-assets"
HEATMAP_CMAP = "inferno"
# Don't-care reason code -> display colour; unknown codes are drawn white.
REASON_COLOURS = {1: (255, 140, 0), 2: (0, 200, 255), 3: (255, 0, 200), 4: (255, 230, 0), 5: (160, 90, 255),
                  6: (120, 255, 120), 7: (255, 90, 90), 8: (90, 140, 255), 9: (200, 255, 0), 10: (255, 170, 200)}
UNKNOWN_REASON_COLOUR = (255, 255, 255)
PASS_GREEN = np.array([40, 190, 70], dtype=np.float64)
FAIL_RED = np.array([255, 30, 30], dtype=np.uint8)
MASKED_GREY = np.array([128, 128, 128], dtype=np.uint8)
RATIO_FLOOR = 1e-6  # the plot's left edge: smaller ratios (identical images) are drawn there

METRIC_LABELS = [
    ("ssim", "SSIM"),
    ("psnr", "PSNR (dB)"),
    ("max_abs_error", "max |error| (judged)"),
    ("mean_abs_error", "mean |error| (judged)"),
    ("rmse", "RMSE (judged)"),
    ("max_error_over_tolerance", "max |error| / tolerance"),
    ("min_headroom", "min headroom (tolerance - |error|)"),
    ("failing_pixels", "failing pixels"),
    ("covered_pixels", "covered pixels"),
    ("masked_pixels", "masked pixels"),
    ("masked_share", "masked share of the object"),
    ("masked_share_cap", "masked share cap"),
    ("pixels", "pixels"),
]


# ---------------------------------------------------------------------------------- formatting


def _g(x, digits: int = 3) -> str:
    if x is None:
        return "–"
    if isinstance(x, bool):
        return str(x).lower()
    if isinstance(x, int):
        return f"{x:,}"
    if isinstance(x, float):
        if x == 0:
            return "0"
        return f"{x:.{digits}g}"
    return str(x)


def _metric_text(key: str, value) -> str:
    if value is None:
        return "∞ (identical)" if key == "psnr" else "–"
    if key == "ssim":
        return f"{value:.6f}"
    if key == "psnr":
        return f"{value:.2f}"
    if key in ("masked_share", "masked_share_cap"):
        return f"{100 * value:.2f}%"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_g(v)}" for k, v in value.items()) or "none"
    return _g(value, 4)


def _value_text(value) -> str:
    """A TOML, environment or info value as one line of text (escaped later by the template)."""
    if isinstance(value, str):
        return value
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_value_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return json.dumps(value, default=str)
    return str(value)


def _rgb(v) -> str:
    return "(" + ", ".join(f"{c:.6g}" for c in v) + ")"


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(text))[:80] or "_"


def _url(rel: Path) -> str:
    return quote(rel.as_posix(), safe="/")


# ---------------------------------------------------------------------------------- files


class _Files:
    """Publishes files named by records from ``results_dir`` into ``out_dir``."""

    def __init__(self, results_dir: Path, out_dir: Path):
        self.results_dir, self.out_dir = results_dir, out_dir

    def source(self, name) -> Path | None:
        """The named file, only if it is a regular file inside ``results_dir``."""
        if not isinstance(name, str) or not name:
            return None
        try:
            path = (self.results_dir / name).resolve()
            path.relative_to(self.results_dir)
        except (ValueError, OSError):
            return None
        return path if path.is_file() else None

    def publish(self, name) -> str | None:
        """Copy the named file to the same relative place in ``out_dir``; its URL, or None."""
        src = self.source(name)
        if src is None:
            return None
        rel = src.relative_to(self.results_dir)
        dst = self.out_dir / rel
        if dst.resolve() != src:
            st = src.stat()
            if not (dst.is_file() and dst.stat().st_size == st.st_size and dst.stat().st_mtime >= st.st_mtime):
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dst)
        return _url(rel)


def _write_png(array: np.ndarray, path: Path) -> None:
    Image.fromarray(array).save(path, compress_level=3)


# ---------------------------------------------------------------------------------- per record


def _case_parameters(case_file, results_dir: Path, working_dir=None) -> tuple[list, str]:
    """The case file's sections as ``[(section, [(key, text)])]`` and a note when it cannot be read.

    A relative ``case_file`` is looked for from the run's working folder first, then here.
    """
    if not isinstance(case_file, str) or not case_file:
        return [], ""
    candidates = [Path(case_file), results_dir / case_file, results_dir / Path(case_file).name]
    if isinstance(working_dir, str) and working_dir:
        candidates.insert(0, Path(working_dir) / case_file)
    path = next((p for p in candidates if p.is_file()), None)
    if path is None:
        return [], "the case file is not available here"
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        return [], f"the case file could not be read: {exc}"
    shown_elsewhere = ("description", "tags", "shading")  # in the case's heading
    top = [(k, _value_text(v)) for k, v in data.items() if not isinstance(v, dict) and k not in shown_elsewhere]
    sections = [("", top)] if top else []
    for name, table in data.items():
        if isinstance(table, dict):
            sections.append((name, [(k, _value_text(v)) for k, v in table.items()]))
    return sections, ""


def _override_text(override) -> str:
    """A case's tolerance override as one line: what it widens, and the reason written for it."""
    if not isinstance(override, dict):
        return ""
    parts = [f"masked share cap {_g(override.get('masked_share_cap'))}", f"extra {_g(override.get('extra_abs'))}"]
    return f"{', '.join(parts)}: {override.get('reason') or 'no reason given'}"


def _colourbar(cmap_lut: np.ndarray, vmax: float) -> dict:
    stops = []
    for i in range(11):
        r, g, b = cmap_lut[round(i * 25.5)]
        stops.append(f"#{r:02x}{g:02x}{b:02x} {10 * i}%")
    ticks = [(0, "0"), (50, _g(vmax / 2)), (100, _g(vmax))] if vmax > 0 else [(0, "0")]
    return {"gradient": "linear-gradient(to right, " + ", ".join(stops) + ")", "ticks": ticks}


def _luminance(image: np.ndarray) -> np.ndarray:
    return image @ np.array([0.2126, 0.7152, 0.0722])


def _diagnostics(npz: Path, assets: Path, stem: str, lut: np.ndarray) -> dict:
    """Heatmap, exceedance and don't-care images for one record's float data."""
    try:
        with np.load(npz, allow_pickle=False) as z:
            rendered, expected, tolerance, mask = (z[k] for k in ("rendered", "expected", "tolerance", "mask"))
            judged_failing = z["failing"] if "failing" in z.files else None  # older data files have none
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:  # damaged or foreign: say so
        return {"error": f"the data file could not be read: {exc}"}
    if not (
        rendered.shape == expected.shape == tolerance.shape and rendered.ndim == 3 and mask.shape == rendered.shape[:2]
    ):
        return {"error": f"the data file's arrays disagree in shape: rendered {rendered.shape}, expected "
                         f"{expected.shape}, tolerance {tolerance.shape}, mask {mask.shape}"}  # fmt: skip
    H, W = mask.shape
    r = np.clip(np.nan_to_num(rendered[..., :3].astype(np.float64), nan=0.0), 0.0, 1.0)
    e = np.clip(expected[..., :3].astype(np.float64), 0.0, 1.0)
    tol = tolerance[..., :3].astype(np.float64)  # as judged: a case's extra_abs is already in it
    abs_err = np.abs(r - e)
    judged = mask == 0
    failing = np.any(abs_err > tol, axis=-1) & judged
    if judged_failing is not None and judged_failing.shape == mask.shape:
        failing = judged_failing.astype(bool) & judged
    err = abs_err.max(axis=-1)
    vmax = float(err[judged].max()) if judged.any() else float(err.max())

    # |error| heatmap on a linear scale from 0 to the largest judged error; don't-care grey.
    idx = np.zeros((H, W), dtype=np.uint8) if vmax <= 0 else np.round(np.clip(err / vmax, 0, 1) * 255).astype(np.uint8)
    heat = lut[idx]
    heat[~judged] = MASKED_GREY
    _write_png(heat, assets / f"{stem}-error.png")

    # Exceedance: green within tolerance (brightness follows the expected image), red outside, grey masked.
    shade = 0.3 + 0.7 * _luminance(e)[..., None]
    exceed = np.round(PASS_GREEN * shade).astype(np.uint8)
    exceed[failing] = FAIL_RED
    exceed[~judged] = MASKED_GREY
    _write_png(exceed, assets / f"{stem}-exceed.png")

    # Don't-care mask: one colour per reason over a dim copy of the expected image.
    dim = np.round(np.repeat(_luminance(e)[..., None], 3, axis=-1) * 70).astype(np.uint8)
    codes = [int(c) for c in np.unique(mask) if c != 0]
    for code in codes:
        dim[mask == code] = REASON_COLOURS.get(code, UNKNOWN_REASON_COLOUR)
    _write_png(dim, assets / f"{stem}-dontcare.png")

    tol_judged = tol.max(axis=-1)[judged]
    return {
        "error": "",
        "width": W,
        "height": H,
        "colourbar": _colourbar(lut, vmax),
        "tolerance_range": (
            (_g(float(tol_judged.min())), _g(float(np.median(tol_judged))), _g(float(tol_judged.max())))
            if tol_judged.size
            else None
        ),
        "failing": int(failing.sum()),
        "codes": {code: int(np.count_nonzero(mask == code)) for code in codes},
        "heat": _url(Path(ASSETS) / f"{stem}-error.png"),
        "exceed": _url(Path(ASSETS) / f"{stem}-exceed.png"),
        "dontcare": _url(Path(ASSETS) / f"{stem}-dontcare.png"),
    }


def _status_view(rec: dict) -> tuple[str, str, int]:
    """(css class, label, sort rank): failures first, information never shown as a failure."""
    status = rec.get("status", "error")
    if rec.get("informational"):
        if status == "skipped":
            return "skipped", "skipped (info)", 4
        text = {"passed": "within tolerance", "failed": "outside tolerance"}.get(status, status)
        return "info", f"info: {text}", 3 if status != "passed" else 4
    rank = {"error": 0, "failed": 1, "skipped": 2, "passed": 4}.get(status, 0)
    return (status if status in ("passed", "failed", "error", "skipped") else "error"), status, rank


def _worst_pixel(w: dict | None) -> dict | None:
    if not w:
        return None
    rows = []
    for ch, rv, ev, tv in zip("RGB", w["rendered"], w["expected"], w["tolerance"]):
        d = abs(rv - ev)
        rows.append({"channel": ch, "rendered": f"{rv:.7g}", "expected": f"{ev:.7g}", "diff": f"{d:.3g}",
                     "tolerance": f"{tv:.3g}", "ratio": _g(d / tv if tv > 0 else float("inf")), "bad": d > tv})  # fmt: skip
    return {"row": w["row"], "col": w["col"], "rows": rows}


def _diagnosis_view(d) -> dict | None:
    """``record["diagnosis"]`` (the grader's likely mistake and per-term check) for the page; None if absent."""
    if not isinstance(d, dict) or not d:
        return None
    mistakes = []
    for m in d.get("mistakes") or []:
        if isinstance(m, dict):
            evidence = m.get("evidence") if isinstance(m.get("evidence"), dict) else {}
            mistakes.append({"id": str(m.get("id", "?")), "description": str(m.get("description") or ""),
                             "fix": str(m.get("fix") or ""),
                             "evidence": [(str(k), _g(v)) for k, v in evidence.items()]})  # fmt: skip
    terms = []
    for term, status in (d.get("terms") or {}).items() if isinstance(d.get("terms"), dict) else ():
        status = str(status)
        css = {"ok": "passed", "missing": "failed", "wrong": "failed"}.get(status, "skipped")
        terms.append((str(term), status, css))
    ruled = d.get("ruled_out_by_other_cases") if isinstance(d.get("ruled_out_by_other_cases"), list) else []
    kept = [m for m in mistakes if m["id"] not in ruled]
    return {"sentence": str(d.get("sentence") or ""), "mistakes": kept, "terms": terms,
            "ruled_out": [m["id"] for m in mistakes if m["id"] in ruled]}


def _rubric_view(rubric) -> list[dict]:
    rows = []
    for item, e in (rubric or {}).items() if isinstance(rubric, dict) else ():
        if not isinstance(e, dict):
            continue
        score = e.get("score")
        rows.append({"item": str(item), "judged": _g(e.get("judged")), "passed": _g(e.get("passed")),
                     "score": "–" if score is None else f"{100 * float(score):.0f}%",
                     "css": "skipped" if score is None else ("passed" if float(score) >= 1 else "failed"),
                     "feedback": str(e.get("feedback") or "")})  # fmt: skip
    return rows


def _record_view(i: int, rec: dict, files: _Files, assets: Path, lut: np.ndarray, mask_text: dict) -> dict:
    css, label, rank = _status_view(rec)
    m = rec.get("metrics") or {}
    images = rec.get("images") or {}
    seconds = {k: v for k, v in (rec.get("seconds") or {}).items() if isinstance(v, (int, float))}
    view = {
        "idx": i,
        "anchor": f"r{i}",
        "case": str(rec.get("case", "?")),
        "case_anchor": "case-" + slug(rec.get("case", "?")),
        "backend": str(rec.get("backend", "?")),
        "expectation": str(rec.get("expectation", "?")),
        "status": rec.get("status", "error"),
        "css": css,
        "label": label,
        "rank": rank,
        "informational": bool(rec.get("informational")),
        "bad": not rec.get("informational") and rec.get("status") in ("failed", "error"),
        "reason": str(rec.get("reason") or ""),
        "headline": reason_headline(str(rec.get("reason") or "")),
        "summary": str(rec.get("summary") or ""),
        "ssim": _metric_text("ssim", m["ssim"]) if "ssim" in m else "–",
        "max_err": _g(m.get("max_abs_error")) if m else "–",
        "ratio": _g(m.get("max_error_over_tolerance")) if m else "–",
        "ratio_value": m.get("max_error_over_tolerance"),
        "failing": _g(m.get("failing_pixels")) if m else "–",
        "masked": _g(m.get("masked_pixels")) if m else "–",
        "metrics": [(label_, _metric_text(k, m[k]), repr(m[k])) for k, label_ in METRIC_LABELS if k in m],
        "seconds": [(k, f"{v:.3f}") for k, v in seconds.items()],
        "total_seconds": f"{sum(seconds.values()):.2f}" if seconds else "–",
        "worst": _worst_pixel(m.get("worst_pixel")),
        "mismatches": [
            {
                "row": x["row"],
                "col": x["col"],
                "rendered": _rgb(x["rendered"]),
                "expected": _rgb(x["expected"]),
                "tolerance": _rgb(x["tolerance"]),
            }
            for x in rec.get("mismatches") or []
        ],
        "info": [
            (str(k), _value_text(v), [str(x) for x in v] if isinstance(v, list) and len(v) > 1 else None)
            for k, v in (rec.get("info") or {}).items()
        ],
        "expected_url": files.publish(images.get("expected")),
        "rendered_url": files.publish(images.get("rendered")),
        "data_url": files.publish(images.get("data")),
        "data_name": Path(str(images.get("data") or "")).name,
        "missing": [f"{k} ({v})" for k, v in images.items() if v and files.source(v) is None],
        "diag": None,
        "diagnosis": _diagnosis_view(rec.get("diagnosis")),
        "legend": [],
        "note": "",
    }
    src = files.source(images.get("data"))
    if src is not None:
        stem = f"{i:03d}-{slug(view['case'])}-{slug(view['backend'])}-{slug(view['expectation'])}"
        diag = _diagnostics(src, assets, stem, lut)
        view["diag"] = diag
        if not diag["error"]:
            by_reason = m.get("masked_by_reason") or {}
            for code, n in sorted(diag["codes"].items()):
                name, text = MASK_REASONS.get(code, (f"code {code}", "an unknown reason code"))
                r, g, b = REASON_COLOURS.get(code, UNKNOWN_REASON_COLOUR)
                view["legend"].append({"name": name, "count": _g(by_reason.get(name, n)),
                                       "text": mask_text.get(name, text), "colour": f"#{r:02x}{g:02x}{b:02x}"})  # fmt: skip
            if m and diag["failing"] != m.get("failing_pixels"):
                view["note"] = (f"Recomputed from the data file's float32 copies, {diag['failing']} pixels exceed "
                                f"their tolerance; the verdict, in float64, counted {m.get('failing_pixels')}.")  # fmt: skip
            w = m.get("worst_pixel")
            if w:
                view["marker"] = (100 * (w["col"] + 0.5) / diag["width"], 100 * (w["row"] + 0.5) / diag["height"])
    return view


# ---------------------------------------------------------------------------------- the page


def _ratio_plot(views: list[dict], path: Path) -> str | None:
    """Max |error| / tolerance per case and backend on a log scale; None when nothing was judged."""
    judged = [v for v in views if v["ratio_value"] is not None or v["status"] == "error"]
    if not judged:
        return None
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    def tex_safe(s: str) -> str:  # no mathtext from outside strings, no legend-hiding leading "_"
        return s.replace("$", r"\$").lstrip("_") or "?"

    cases = sorted({v["case"] for v in judged})
    series = list(dict.fromkeys((v["backend"], v["expectation"]) for v in judged))
    ratios = [v["ratio_value"] for v in judged if v["ratio_value"] is not None]
    top = max([10.0] + [2 * r for r in ratios])
    legend_rows = 0 if len(series) <= 6 else -(-2 * len(series) // 4)  # many series: legend below, 4 columns
    fig = Figure(figsize=(9, 0.9 + 0.32 * len(cases) + 0.22 * legend_rows), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_xscale("log")
    ax.axvspan(1, top, color="#d62728", alpha=0.08, lw=0)
    ax.axvline(1, color="#d62728", lw=1)
    ax.text(1.08, 1.0, "tolerance", color="#d62728", fontsize=8, va="bottom", transform=ax.get_xaxis_transform())
    markers = "osD^vP*X"
    step = 0.6 / max(len(series), 1)
    for k, (backend, kind) in enumerate(series):
        off = (k - (len(series) - 1) / 2) * step
        for informational in (False, True):
            pts = [v for v in judged if (v["backend"], v["expectation"]) == (backend, kind)
                   and v["informational"] == informational and v["ratio_value"] is not None]  # fmt: skip
            if not pts:
                continue
            colour = f"C{k % 10}"
            ax.scatter([max(v["ratio_value"], RATIO_FLOOR) for v in pts], [cases.index(v["case"]) + off for v in pts],
                       marker=markers[k % len(markers)], s=30, zorder=3,
                       facecolors="none" if informational else colour, edgecolors=colour,
                       label=tex_safe(f"{backend}/{kind}") + (" (information)" if informational else ""))  # fmt: skip
    errors = [v for v in judged if v["status"] == "error"]
    if errors:
        ax.scatter([top / 1.6] * len(errors), [cases.index(v["case"]) for v in errors], marker="X", s=50,
                   color="black", zorder=3, label="error (nothing judged)")  # fmt: skip
    ax.set_yticks(range(len(cases)), [tex_safe(c) for c in cases], fontsize=8)
    ax.set_ylim(len(cases) - 0.5, -0.5)
    ax.set_xlim(RATIO_FLOOR / 1.5, top)
    ax.grid(axis="x", which="major", alpha=0.3)
    ax.set_xlabel("max |rendered - expected| / tolerance over judged pixels (log scale; above 1 fails)", fontsize=9)
    ax.tick_params(axis="x", labelsize=8)
    if legend_rows:
        fig.legend(fontsize=8, loc="outside lower center", ncols=4, frameon=False)
    else:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    fig.savefig(path)
    return _url(Path(ASSETS) / path.name)


def _environment(env: dict) -> tuple[list, list]:
    """(machine rows, [(section, rows)]) from ``results["environment"]``."""
    machine, sections = [], []
    for key, value in (env or {}).items():
        if isinstance(value, dict):
            sections.append((str(key), [(str(k), _value_text(v)) for k, v in value.items()]))
        else:
            machine.append((str(key), _value_text(value)))
    return machine, sections


def _counts(views: list[dict]) -> dict:
    counted = [v for v in views if not v["informational"]]
    info = [v for v in views if v["informational"]]
    c = {s: sum(v["status"] == s for v in counted) for s in ("failed", "error", "skipped", "passed")}
    c["information"] = len(info)
    c["information_outside"] = sum(v["status"] != "passed" and v["status"] != "skipped" for v in info)
    c["verdict"] = "fail" if c["failed"] or c["error"] else ("pass" if c["passed"] else "empty")
    return c


def _environment_jinja() -> Environment:
    env = Environment(loader=FileSystemLoader(TEMPLATES), autoescape=True, undefined=StrictUndefined,
                      trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)  # fmt: skip
    return env


def _clear_assets(assets: Path) -> None:
    if assets.is_dir():
        for p in assets.glob("*.png"):
            p.unlink()
    assets.mkdir(parents=True, exist_ok=True)


def render_report(results: dict, results_dir: Path, out_dir: Path) -> Path:
    """Write ``out_dir/index.html`` (and the files it shows) for ``results``; return its path.

    Parameters
    ----------
    results : dict
        A ``conformance-results/1`` document (:func:`conformance.results.read_results`).
    results_dir : Path
        The folder the record's image and data paths are relative to.
    out_dir : Path
        Where the report goes; may be ``results_dir``.
    """
    import matplotlib

    results_dir, out_dir = Path(results_dir).resolve(), Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    assets = out_dir / ASSETS
    _clear_assets(assets)
    files = _Files(results_dir, out_dir)
    lut = np.round(matplotlib.colormaps[HEATMAP_CMAP](np.linspace(0, 1, 256))[:, :3] * 255).astype(np.uint8)
    mask_text = {str(k): str(v) for k, v in (results.get("mask_reasons") or {}).items()}
    for name, text in MASK_REASONS.values():
        mask_text.setdefault(name, text)

    records = results.get("records") or []
    views = [_record_view(i, rec, files, assets, lut, mask_text) for i, rec in enumerate(records)]
    rows = sorted(views, key=lambda v: (v["rank"], v["case"], v["idx"]))

    cases: dict[str, dict] = {}
    for v, rec in zip(views, records):
        c = cases.setdefault(v["case"], {"name": v["case"], "anchor": v["case_anchor"], "records": [], "rank": 9,
                                         "description": str(rec.get("description") or ""),
                                         "tags": [str(t) for t in rec.get("tags") or []],
                                         "shading": str(rec.get("shading") or ""),
                                         "hash": str(rec.get("case_hash") or ""),
                                         "file": str(rec.get("case_file") or ""),
                                         "override": _override_text(rec.get("tolerance_override"))})  # fmt: skip
        c["records"].append(v)
        c["rank"] = min(c["rank"], v["rank"])
    for c in cases.values():
        c["records"].sort(key=lambda v: (v["rank"], v["idx"]))
        c["bad"] = any(v["bad"] for v in c["records"])
        c["parameters"], c["parameters_note"] = _case_parameters(c["file"], results_dir, results.get("working_dir"))
        c["statuses"] = [
            (v["css"], v["label"], f"{v['backend']}/{v['expectation']}", v["anchor"]) for v in c["records"]
        ]
    ordered = sorted(cases.values(), key=lambda c: (c["rank"], c["name"]))

    machine, env_sections = _environment(results.get("environment") or {})
    script = (TEMPLATES / "report.js").read_text(encoding="utf-8")
    style = (TEMPLATES / "report.css").read_text(encoding="utf-8")
    script_hash = base64.b64encode(hashlib.sha256(script.encode()).digest()).decode()
    command = results.get("command") or []
    command = shlex.join(str(a) for a in command) if isinstance(command, list) else str(command)
    if command and isinstance(results.get("working_dir"), str):  # relative paths in it are from there
        command = f"cd {shlex.quote(results['working_dir'])} && {command}"
    results_file = results_dir / "results.json"
    if out_dir != results_dir and results_file.is_file():  # a shared folder rebuilds from itself
        shutil.copy2(results_file, out_dir / "results.json")
    page = (
        _environment_jinja()
        .get_template("report.html.j2")
        .render(
            title="Shading conformance report",
            created=str(results.get("created") or ""),
            schema=str(results.get("schema") or ""),
            command=command,
            rebuild="conformance report results.json  (in this page's folder)",
            counts=_counts(views),
            rows=rows,
            cases=ordered,
            plot=_ratio_plot(views, assets / "error-over-tolerance.png"),
            machine=machine,
            env_sections=env_sections,
            ssim_settings=[(str(k), _value_text(v)) for k, v in (results.get("ssim_settings") or {}).items()],
            mask_reasons=[
                (name, mask_text[name], "#{:02x}{:02x}{:02x}".format(*REASON_COLOURS.get(code, UNKNOWN_REASON_COLOUR)))
                for code, (name, _) in MASK_REASONS.items()
            ],
            submission=[(str(k), _value_text(v)) for k, v in (results.get("submission") or {}).items()]
            if isinstance(results.get("submission"), dict)
            else [],
            rubric=_rubric_view(results.get("rubric")),
            hashes=[(c["name"], c["hash"], c["file"]) for c in sorted(cases.values(), key=lambda c: c["name"])],
            style=Markup(style),  # our own constant files, never data
            script=Markup(script),
            csp=(
                f"default-src 'none'; img-src 'self' file: data:; style-src 'unsafe-inline'; "
                f"script-src 'sha256-{script_hash}'; base-uri 'none'; form-action 'none'"
            ),
        )
    )
    out = out_dir / "index.html"
    tmp = out.with_suffix(".html.tmp")
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(out)
    return out
