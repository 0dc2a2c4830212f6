"""The benchmark scripts run and write what docs/speed.md quotes (their figures are not asserted: speed is
measured, not tested)."""

import json
import subprocess
import sys
from pathlib import Path

from reference_impl import blocks

ROOT = Path(__file__).resolve().parent.parent


def test_bench_reference_writes_every_table(tmp_path):
    out = tmp_path / "reference.json"
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_reference.py"), "--repeats", "1",
                          "--malloc", "default", "--out", str(out)], check=False, capture_output=True, text=True,
                         timeout=600)  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "speed measures" in run.stdout and "term plan saving" in run.stdout
    result = json.loads(out.read_text())["runs"]["default"]
    kinds = {(r["scene"], r["size"], r["expectation"]) for r in result["expectations"]}
    assert len(kinds) == 8 and ("sphere 64x32", "512x512", "analytic") in kinds
    assert {r["expectation"] for r in result["measures"]} == {"analytic", "mesh"}
    for r in result["measures"]:  # glibc's defaults keep the small blocks; the other size is the large one
        assert (r["blocks"], r["other_blocks"]) == (blocks.SMALL, blocks.LARGE)
        assert all(r[k]["wall_ms"] > 0 for k in ("libm_pow", "squaring", "squaring_other_blocks"))
