"""conformance.memory: with freed memory kept, the reference faults no fresh pages in after its first call
and works in large blocks."""

import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from reference_impl import blocks

CASE = Path(__file__).resolve().parent.parent / "cases" / "05_sphere_phong.toml"

# The page faults of each of three mesh expectations of one case, in a fresh process.
_FAULTS_PER_CALL = """
import resource, sys
from conformance.cases import load_case
from conformance.memory import keep_freed_memory
from reference_impl.blocks import block_items
from reference_impl.expectation import mesh_expectation
kept = keep_freed_memory() if sys.argv[2] == "keep" else None
scene = load_case(sys.argv[1]).scene
counts = []
for _ in range(3):
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    mesh_expectation(scene)
    counts.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
print(kept, block_items(), *counts)
"""


def _faults_per_call(mode: str) -> tuple[str, int, list[int]]:
    out = subprocess.run([sys.executable, "-c", _FAULTS_PER_CALL, str(CASE), mode], capture_output=True, text=True,
                         check=True)  # fmt: skip
    kept, block, *counts = out.stdout.split()
    return kept, int(block), [int(c) for c in counts]


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="mallopt is glibc's")
@pytest.mark.skipif("LD_PRELOAD" in os.environ, reason="an allocator put in with LD_PRELOAD ignores glibc's mallopt")
def test_keep_freed_memory_reuses_pages():
    kept, kept_block, with_keep = _faults_per_call("keep")
    _, default_block, with_default = _faults_per_call("default")
    assert kept == "True"
    assert (kept_block, default_block) == (blocks.LARGE, blocks.SMALL)
    # glibc's defaults give the temporaries back and fault them in again on every call (about 2300
    # pages, 9 MiB, for this 256 x 256 case); kept, the later calls reuse them.
    assert min(with_default[1:]) > 500, with_default
    assert max(with_keep[1:]) * 10 < min(with_default[1:]), (with_keep, with_default)


def test_cli_keeps_freed_memory(monkeypatch, tmp_path):
    from conformance import cli

    calls = []
    monkeypatch.setattr(cli, "keep_freed_memory", lambda: calls.append("kept") or True)
    assert cli.main(["random-cases", str(tmp_path / "cases"), "--count", "1"]) == 0
    assert calls == ["kept"]
