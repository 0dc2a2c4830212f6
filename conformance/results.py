"""``results.json`` (schema ``conformance-results/1``): one flat record per
(case, backend, expectation), the run's environment, and the image files they name.

The HTML report is a pure function of this file and the files it names.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

SCHEMA = "conformance-results/1"
STATUSES = ("passed", "failed", "error", "skipped")
# The metrics the report formats as numbers (SPEC §7); each is a number or null.
_NUMERIC_METRICS = ("ssim", "psnr", "max_abs_error", "mean_abs_error", "rmse", "min_headroom",
                    "max_error_over_tolerance", "failing_pixels", "masked_pixels", "masked_share", "masked_share_cap",
                    "covered_pixels", "pixels")  # fmt: skip


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


@functools.lru_cache(maxsize=1)
def suite_version() -> str:
    """The suite's version, with the git commit it runs from when it runs from a checkout (``0.1.0+7b22142``,
    ``-dirty`` with uncommitted changes): results from two commits are told apart."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        release = version("shading-conformance")
    except PackageNotFoundError:
        release = "unknown"
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():  # installed, not a checkout: a repository around the install is not ours
        return release
    try:
        commit = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty", "--exclude", "*"],
                                capture_output=True, text=True, timeout=5, check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return release
    return f"{release}+{commit}" if commit else release


def base_environment() -> dict:
    import skimage

    return {
        "suite": suite_version(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": cpu_name(),
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "scikit-image": skimage.__version__,
    }


def display_png(image: np.ndarray, path: Path) -> None:
    """Write linear RGB as an 8-bit PNG of the display-clamped values (no gamma applied)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.round(np.clip(np.nan_to_num(image), 0, 1) * 255).astype(np.uint8)).save(path)


def write_results(results: dict, out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "results.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(results, indent=1, allow_nan=False))
    tmp.replace(path)  # a reader never sees a half-written file
    return path


def read_results(path: str | Path) -> dict:
    """Read a ``conformance-results/1`` file; ``ValueError`` with one line naming what is wrong when it is not one."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable results file ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(  # noqa: TRY004 - callers catch ValueError for every way a file is not a results file
            f"{path}: not a results file (the top level is a JSON {type(data).__name__}; expected an "
                         f"object with \"schema\": {SCHEMA!r})")  # fmt: skip
    if "schema" not in data:
        raise ValueError(f"{path}: not a results file (no \"schema\" field; expected {SCHEMA!r})")
    if data["schema"] != SCHEMA:
        raise ValueError(f"{path}: schema is {data['schema']!r}, expected {SCHEMA!r}")
    problem = _records_problem(data.get("records"))
    if problem:
        raise ValueError(f"{path}: {problem}")
    return data


def _records_problem(records) -> str | None:
    """What makes ``records`` not SPEC §7's list of records, or None."""
    if not isinstance(records, list):
        return f"\"records\" must be a list of records, not {type(records).__name__}"
    for i, r in enumerate(records):
        where = f"records[{i}]"
        if not isinstance(r, dict):
            return f"{where} must be an object, not {type(r).__name__}"
        for key in ("case", "backend", "expectation"):
            if not isinstance(r.get(key), str):
                return f"{where}.{key} must be a string"
        if r.get("status") not in STATUSES:
            return f"{where}.status is {r.get('status')!r}; expected one of {', '.join(STATUSES)}"
        metrics = r.get("metrics")
        if metrics is not None and not isinstance(metrics, dict):
            return f"{where}.metrics must be an object or null"
        for key, value in (metrics or {}).items():
            if key in _NUMERIC_METRICS and value is not None and (isinstance(value, bool)
                                                                  or not isinstance(value, (int, float))):  # fmt: skip
                return f"{where}.metrics.{key} must be a number or null, not {value!r}"
    return None


def counted(record: dict) -> bool:
    """Whether a record counts towards the exit status (informational ones never do)."""
    return not record.get("informational", False)


def reason_headline(reason: str) -> str:
    """The first line of a reason, with the line after it when the first only announces it ("compile error:")."""
    lines = [line for line in reason.splitlines() if line.strip()] or [reason]
    return f"{lines[0]} {lines[1]}" if lines[0].endswith(":") and len(lines) > 1 else lines[0]


def exit_status(results: dict) -> int:
    """0 when no counted record failed or broke and at least one was judged: a run that tested nothing (every record
    skipped) is never green."""
    statuses = [r["status"] for r in results["records"] if counted(r)]
    return 1 if any(s in ("failed", "error") for s in statuses) or "passed" not in statuses else 0
