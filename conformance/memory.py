"""Keep freed memory in the process for reuse: what makes a run of many cases faster on Linux.

The reference is a NumPy pipeline: every expectation allocates and frees tens of megabytes of
temporaries. glibc hands large freed blocks back to the system (blocks above
``M_MMAP_THRESHOLD`` are unmapped, and the heap's top is trimmed above ``M_TRIM_THRESHOLD``),
so the next call faults the same memory in again, one page fault per 4 KiB, several
microseconds each on a virtual machine. ``benchmarks/bench_reference.py`` measures both
settings: on a 2-core EPYC VM the mesh expectation of the sphere at 512 x 512 took 97-127 ms
with glibc's defaults and 70 ms with freed memory kept; ``conformance run --backend reference``
over the 21 shipped cases 9.0-10.9 s and 8.0-8.2 s (2026-12-16, ``docs/speed.md``).

The price is that the process keeps its peak heap until it exits (each worker of
``grade --jobs N`` its own), which a command that exits after a run does not mind; so the
``conformance`` command (``cli.main``, also when called in-process) and the grading worker set
it, and the library (``reference_impl``, the pytest plugin) leaves the allocator of a process it
is imported into alone. An allocator put in with ``LD_PRELOAD`` (jemalloc, tcmalloc) ignores it.

Where glibc accepts, the reference also works in blocks four times as large
(:data:`reference_impl.blocks.LARGE`): a quarter of the NumPy calls, 11 % of the analytic
sphere at 512 (``reference_impl/blocks.py``). Under glibc's defaults the same blocks are slower.
"""

from __future__ import annotations

import ctypes
import ctypes.util

from reference_impl import blocks

_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3  # glibc's malloc.h


def keep_freed_memory() -> bool:
    """Ask glibc (``mallopt``) to keep freed memory for reuse, and then use large blocks; False where that
    is not glibc or it refused (the blocks stay small)."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"))
        # each asked for even if one is refused (a 32-bit glibc caps the mmap threshold below 32 MiB)
        accepted = [libc.mallopt(option, value) for option, value in
                    ((_M_MMAP_THRESHOLD, 32 << 20), (_M_TRIM_THRESHOLD, 1 << 30), (_M_TOP_PAD, 64 << 20))]  # fmt: skip
    except (OSError, AttributeError, TypeError):
        return False
    kept = all(accepted)
    if kept:
        blocks.set_block_items(blocks.LARGE)
    return kept
