"""How much the reference puts in one NumPy call: the size of the blocks its work is cut into.

The expectations cast rays, rasterise and shade in blocks of :func:`block_items` items
(pixels cast, (triangle, pixel) pairs, fragments shaded, pixels of the sample-position
term), each item one value per temporary array, or three for a position, a normal or a
colour. Two costs pull opposite ways:

- with glibc's default allocator a large freed array goes back to the system, and the
  next block's arrays come back as fresh pages, a page fault per 4 KiB: blocks of
  :data:`SMALL` items keep the temporaries within the sizes glibc reuses once its
  (dynamic) mmap threshold has risen after the first frees;
- a NumPy call costs 1-2 us whatever its size, and the shading of a block makes a few
  hundred of them: once freed memory is kept for reuse (:func:`conformance.memory.keep_freed_memory`,
  as ``conformance`` runs) blocks of :data:`LARGE` items pay that a quarter as often.

Measured by ``benchmarks/bench_reference.py`` (2026-12-17, a 2-core EPYC VM, one core, median
of 15; ``docs/speed.md``): the analytic sphere at 512 x 512 took 29.5 ms in small blocks and
26.3 ms in large ones with memory kept, but 32.9 and 46.7 ms with glibc's defaults. The blocks
never change a value: ``tests/reference_impl/test_expectation.py`` works in blocks of 7.
"""

from __future__ import annotations

import operator

SMALL = 1 << 14
LARGE = 1 << 16  # for a process that keeps freed memory
_MOST = 1 << 31  # the raster's pair indices are int64 products of this with a pair count

_items = SMALL


def block_items() -> int:
    """The number of items (pixels, pairs, fragments) per block."""
    return _items


def item_blocks(n: int):
    """Consecutive slices of ``range(n)`` of :func:`block_items` items each (the last may be shorter)."""
    step = _items
    for lo in range(0, n, step):
        yield slice(lo, min(lo + step, n))


def rows_per_block(row_items: int) -> int:
    """How many rows of ``row_items`` items each make a block (at least one)."""
    return max(1, _items // max(row_items, 1))


def set_block_items(items: int) -> None:
    """Set :func:`block_items` for this process: an integer from 1 to 2^31."""
    global _items
    if isinstance(items, bool):
        raise TypeError("a block size is an integer number of items, not a bool")
    n = operator.index(items)  # TypeError for 1.9 or "4096"
    if not 1 <= n <= _MOST:
        raise ValueError(f"a block holds 1 to 2^31 items, not {n}")
    _items = n
