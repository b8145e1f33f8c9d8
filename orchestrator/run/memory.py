"""Process-wide memory settings for our own worker processes."""

from __future__ import annotations


def keep_freed_memory() -> None:
    """glibc hands large blocks back to the kernel on free, so the next one faults its
    pages in anew (the writer process's batch buffers: 30 000 faults a run, a quarter of
    its CPU; a sweep worker's 25 MB history per run: 10 % of the run): keep them, for
    this process. Blocks over 32 MB (glibc's largest threshold) are still handed back."""
    import ctypes
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc
        return
    M_TRIM_THRESHOLD, M_TOP_PAD, M_MMAP_THRESHOLD = -1, -2, -3
    libc.mallopt(M_MMAP_THRESHOLD, 32 << 20)   # glibc's largest
    libc.mallopt(M_TRIM_THRESHOLD, 1 << 30)
    libc.mallopt(M_TOP_PAD, 64 << 20)
