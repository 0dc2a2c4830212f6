"""How many values the reference puts in one NumPy call: the size of the blocks its work is cut into.

The expectations cast rays, rasterise and shade in blocks of about :func:`block_values`
values per temporary array, for two reasons that pull opposite ways:

- with glibc's default allocator a freed array larger than its mmap threshold
  (128 KiB at first, 16 384 float64) goes back to the system, and the next block's
  arrays come back as fresh pages, a page fault per 4 KiB: small blocks
  (:data:`SMALL`) keep every temporary under it and in cache;
- a NumPy call costs 1-2 us whatever its size, and the shading of a block makes a few
  hundred of them: once freed memory is kept for reuse (:func:`conformance.memory.keep_freed_memory`,
  as ``conformance`` runs) blocks four times as large (:data:`LARGE`) pay that overhead
  a quarter as often.

Measured on a 2-core EPYC VM (2026-12-17, one core, best of 21): the analytic sphere at
512 x 512 took 30.5 ms in blocks of 16 384 and 27.2 ms in blocks of 65 536 with memory kept,
but 39.4 and 50.6 ms with glibc's defaults (``docs/speed.md``). The blocks never change a
value: ``tests/reference_impl/test_expectation.py`` shades in blocks of 37.
"""

from __future__ import annotations

SMALL = 1 << 14  # every temporary under glibc's default mmap threshold
LARGE = 1 << 16  # for a process that keeps freed memory

_values = SMALL


def block_values() -> int:
    """The number of values (pixels, fragments, pairs) per block."""
    return _values


def set_block_values(values: int) -> None:
    """Set :func:`block_values` for this process (at least 1)."""
    global _values
    if int(values) < 1:
        raise ValueError(f"a block holds at least one value, not {values}")
    _values = int(values)
