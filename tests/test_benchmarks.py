"""The benchmark scripts run and write what docs/speed.md quotes (their figures are not asserted: speed is
measured, not tested)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from reference_impl import blocks, lighting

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


def test_the_speed_measures_switch_what_they_say(monkeypatch):
    """bench_reference's configurations: the C library's pow or squaring, and the block size, restored after."""
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    import bench_reference

    x, seen = np.linspace(0.1, 0.9, 7), {}

    def probe():
        seen["block"], seen["power"] = blocks.block_items(), lighting.clamped_power(x, 25)

    saved = blocks.block_items(), lighting.SQUARING_MAX_EXPONENT
    bench_reference._configured(probe, blocks.LARGE, squaring=False)()
    assert seen["block"] == blocks.LARGE
    np.testing.assert_array_equal(seen["power"], np.power(x, 25.0))  # libm's pow, bit for bit
    bench_reference._configured(probe, blocks.SMALL, squaring=True)()
    assert seen["block"] == blocks.SMALL and not np.array_equal(seen["power"], np.power(x, 25.0))  # squaring
    assert (blocks.block_items(), lighting.SQUARING_MAX_EXPONENT) == saved
