"""Memory over a long run: resident size, data-block counts, and freed heap pages handed back.

One process renders clip after clip (SURREACT-sized data sets are ~100,000 clips), so nothing may
pile up per clip: no data-block left behind in ``bpy.data``, no Python object kept, no C heap
that only grows. :func:`release_freed_heap` runs after every clip (``worker.render_clip``);
:func:`rss_mb` and :func:`datablock_counts` are what ``memory-bench`` and the tests measure.

bpy-free: :func:`datablock_counts` takes ``bpy.data`` as its argument.
"""

import ctypes
import math
import sys

_libc = None


def rss_mb() -> float:
    """This process's resident memory in MB (``VmRSS`` of ``/proc/self/status``; NaN without
    procfs)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return math.nan


def _malloc_trim():
    global _libc
    if _libc is None:
        _libc = False
        if sys.platform.startswith("linux"):
            try:
                lib = ctypes.CDLL(None)
                trim = lib.malloc_trim  # glibc only
            except (OSError, AttributeError):
                pass
            else:
                trim.argtypes = [ctypes.c_size_t]
                trim.restype = ctypes.c_int
                _libc = trim
    return _libc or None


def release_freed_heap() -> None:
    """Hand the C heap's free pages back to the system (glibc's ``malloc_trim``; nothing
    elsewhere).

    A clip's large temporaries (the body's distance grid, its mesh, skin weights and colours;
    sizes that change with the drawn shape) are freed when the clip ends, but glibc keeps the
    pages of freed blocks in the middle of its heap resident, and a heap fragmented by blocks of
    ever-different sizes takes new pages faster than it reuses old ones: about 0.03–0.05 MB per
    clip with the body. Trimming costs about 1.5 ms per clip and changes no result.
    """
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


def datablock_counts(data) -> dict[str, int]:
    """Number of data-blocks in every ID collection of ``data`` (``bpy.data``): ``actions``,
    ``meshes``, ``materials``, ``images``, ``objects``, ``node_groups`` …"""
    counts = {}
    for prop in data.bl_rna.properties:
        if prop.type == "COLLECTION" and prop.identifier != "rna_type":
            counts[prop.identifier] = len(getattr(data, prop.identifier))
    return counts


def grown(before: dict[str, int], after: dict[str, int]) -> dict[str, tuple[int, int]]:
    """The collections of ``after`` with more data-blocks than in ``before``: name → (before,
    after)."""
    return {k: (before.get(k, 0), n) for k, n in sorted(after.items()) if n > before.get(k, 0)}
