"""Small vectorised helpers shared by the phases."""

from __future__ import annotations

import itertools
import os
import sys
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from . import grouping as G

# row norms and cross products of 3-vectors, numpy's values bit for bit (defined in grouping,
# which uses them and cannot import this module)
norm = G.row_norm
cross = G.row_cross


def rowdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product."""
    return np.einsum("ij,ij->i", a, b)


def normalize(v: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length (zero rows stay zero)."""
    n = norm(v, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def orthonormal_axes(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors per row so that (ax, ay, n) is right-handed and orthonormal."""
    n = np.atleast_2d(n)
    pick = np.where(np.abs(n[:, [0]]) < 0.6, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    ax = normalize(cross(pick, n))
    zero = norm(ax) == 0
    ax[zero] = [1.0, 0, 0]
    ay = cross(n, ax)
    ay[zero] = [0, 1.0, 0]
    return ax, ay


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def clip_segments_2d(p0: np.ndarray, p1: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """The part of each 2-D segment p0 p1 inside its box [lo, hi] (one box per segment;
    Liang-Barsky): (start, end, whether any part is inside)."""
    d = p1 - p0
    t0 = np.zeros(len(p0))
    t1 = np.ones(len(p0))
    alive = np.ones(len(p0), bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for ax in (0, 1):
            a = (lo[:, ax] - p0[:, ax]) / d[:, ax]
            b = (hi[:, ax] - p0[:, ax]) / d[:, ax]
            flat = d[:, ax] == 0
            alive &= ~flat | ((p0[:, ax] >= lo[:, ax]) & (p0[:, ax] <= hi[:, ax]))
            t0 = np.where(flat, t0, np.maximum(t0, np.minimum(a, b)))
            t1 = np.where(flat, t1, np.minimum(t1, np.maximum(a, b)))
    alive &= (t0 <= t1) & G.row_all(lo <= hi)  # an empty box (lo > hi) holds nothing
    return p0 + d * t0[:, None], p0 + d * t1[:, None], alive


def segment_cells_2d(
    p0: np.ndarray, p1: np.ndarray, origin: np.ndarray, h: np.ndarray, pad: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid cells (ix, iy) touched by 2-D segments fattened by pad; cell size h (per segment).

    Long segments are cut into pieces no longer than one cell, each covering at most 2x2 cells
    of its bounding box, so a diagonal segment costs O(length / h) cells, not O((length / h)^2).
    Returns (segment index, ix, iy) per entry.
    """
    n = len(p0)
    d = p1 - p0
    L = G.row_max(np.abs(d))
    npieces = np.maximum(1, np.ceil(L / h).astype(np.int64))
    if len(npieces) and npieces.max() == 1:  # short segments (a split's sub-edges): one piece each
        seg, a, b = np.arange(n), p0, p1
    else:
        seg = np.repeat(np.arange(n), npieces)
        k = G.ragged_arange(npieces)
        t0 = k / npieces[seg]
        t1 = (k + 1) / npieces[seg]
        a = p0[seg] + d[seg] * t0[:, None]
        b = p0[seg] + d[seg] * t1[:, None]
    lo = (np.minimum(a, b) - pad[seg, None] - origin[seg]) / h[seg, None]
    hi = (np.maximum(a, b) + pad[seg, None] - origin[seg]) / h[seg, None]
    lo = np.floor(lo).astype(np.int64)
    hi = np.floor(hi).astype(np.int64)
    nx = hi[:, 0] - lo[:, 0] + 1
    ny = hi[:, 1] - lo[:, 1] + 1
    cnt = nx * ny
    s = np.repeat(seg, cnt)
    r = G.ragged_arange(cnt)
    nxr = np.repeat(nx, cnt)
    ix = np.repeat(lo[:, 0], cnt) + r % nxr
    iy = np.repeat(lo[:, 1], cnt) + r // nxr
    return s, ix, iy


GRID_M = np.int64(1 << 20)  # cell coordinate range per axis in packed 3-D grid keys


def box_grid(
    lo: np.ndarray, hi: np.ndarray, per_item: int = 6
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """A uniform 3-D grid for axis-aligned boxes (lo, hi): each box's first and last cell index
    per axis (il, ih, inclusive), the cell size and the grid's base corner. The cell starts at
    4x the median box extent and grows until about ``per_item`` cells per box suffice (the
    triangle pairs' sweep in each cell is cheaper than more cells: bench/scenes.py's room, big
    walls over fine bunnies, 0.60 -> 0.37 s with 24 cells per box and 2x at first; the others
    the same or a little faster)."""
    ext = G.row_max(hi - lo)
    h = max(4.0 * float(np.median(ext)), 1e-300)
    budget = per_item * len(lo) + 1000
    base = G.col_min(lo)
    for _ in range(40):
        il = np.floor((lo - base) / h).astype(np.int64)
        ih = np.floor((hi - base) / h).astype(np.int64)
        n3 = ih - il + 1
        cnt = n3[:, 0] * n3[:, 1] * n3[:, 2]
        if cnt.sum() <= budget and ih.max() < GRID_M:
            break
        h *= 1.6
    return il, ih, h, base


def level_cells(
    lo: np.ndarray, hi: np.ndarray, span: int = 3, ratio: float = 4.0, first: float = 2.0
) -> list[tuple[np.ndarray, np.ndarray, float, np.ndarray]]:
    """Uniform 3-D grids for axis-aligned boxes (lo, hi) of mixed sizes, one per size class:
    the first cell size is ``first`` times the median box extent, each next one ``ratio`` times
    larger, and each box goes to the first grid where it spans at most ``span`` cells per axis. Returns
    (item, packed cell key, cell size, base corner) per grid that holds boxes."""
    ext = G.row_max(hi - lo)
    base = G.col_min(lo) if len(lo) else np.zeros(3)
    h = max(first * float(np.median(ext)) if len(ext) else 1.0, 1e-300)
    top = float(np.max(hi - base)) if len(lo) else 0.0
    left = np.arange(len(lo))
    out = []
    while left.size:
        il = np.floor((lo[left] - base) / h).astype(np.int64)
        ih = np.floor((hi[left] - base) / h).astype(np.int64)
        fit = (G.row_all(ih - il < span) | (top / h < span)) & (top / h < GRID_M)
        if fit.any():
            item, key = cells_of(il[fit], ih[fit])
            out.append((left[fit][item], key, h, base))
        left = left[~fit]
        h *= ratio
    return out


def cells_of(il: np.ndarray, ih: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every cell of integer boxes il..ih (inclusive, 3-D): (box index, packed cell key)."""
    n = ih - il + 1
    cnt = np.prod(n, axis=1)
    item = np.repeat(np.arange(len(il)), cnt)
    r = G.ragged_arange(cnt)
    nx, ny = n[item, 0], n[item, 1]
    cx = il[item, 0] + r % nx
    cy = il[item, 1] + (r // nx) % ny
    cz = il[item, 2] + r // (nx * ny)
    return item, (cx * GRID_M + cy) * GRID_M + cz


_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_in_pool = threading.local()


def n_threads() -> int:
    """Threads for work that splits into independent parts (Embree and numpy's loops release
    the GIL): ``EXACT_SHADOWS_THREADS`` if set, else the machine's cores, at most 8."""
    env = os.environ.get("EXACT_SHADOWS_THREADS", "").strip()
    if env:
        return max(1, int(env))
    return max(1, min(os.cpu_count() or 1, 8))


def parallel_map(fn, parts) -> list:
    """``[fn(p) for p in parts]``, the parts run side by side on a shared pool of
    :func:`n_threads` threads (in order, serially, with one thread, one part, or when called
    from a part itself). Each part must be independent: the results are the same either way."""
    return list(parallel_imap(fn, parts))


def parallel_imap(fn, parts):
    """:func:`parallel_map` as a generator over an iterable of parts, drawing only a few parts
    ahead of the results it has handed out (a stream of large chunks stays a stream)."""
    global _pool, _pool_size
    k = n_threads()
    if k <= 1 or getattr(_in_pool, "on", False):
        for p in parts:
            yield fn(p)
        return
    if _pool is None or _pool_size != k:  # first use, or another thread count asked for
        if _pool is not None:
            _pool.shutdown(wait=False)
        _pool, _pool_size = ThreadPoolExecutor(k, thread_name_prefix="exact-shadows"), k

    def run(p):
        _in_pool.on = True
        return fn(p)

    it = iter(parts)
    head = list(itertools.islice(it, 2))
    if len(head) < 2:  # one part runs here, free to split its own work
        for p in head:
            yield fn(p)
        return
    window = []
    try:
        for p in itertools.chain(head, it):
            window.append(_pool.submit(run, p))
            if len(window) > k:
                yield window.pop(0).result()
        while window:
            yield window.pop(0).result()
    finally:
        for f in window:  # an error or a cancel: the parts not yet started do not start
            f.cancel()


def parts_beside(fn, parts) -> Callable[[], list]:
    """Start ``[fn(p) for p in parts]`` in a thread of its own, the parts one after another, for
    work that can go on while the caller does something else (its serial steps leave a core
    idle). Returns a function that, called later, takes the parts not yet started itself, waits
    for the thread and returns the results in order (re-raising a part's error). With one
    thread, or from a part of :func:`parallel_map`, the parts run when that function is called.
    Each part must be independent: the results are the same either way."""
    parts = list(parts)
    if n_threads() <= 1 or getattr(_in_pool, "on", False) or len(parts) == 0:
        return lambda: [fn(p) for p in parts]
    results = [None] * len(parts)
    errors = []
    lock = threading.Lock()
    order = iter(range(len(parts)))

    def take():
        while not errors:
            with lock:
                i = next(order, None)
            if i is None:
                return
            try:
                results[i] = fn(parts[i])
            except BaseException as e:  # noqa: BLE001 (handed to the caller by finish)
                errors.append(e)

    def run():
        _in_pool.on = True  # its parts' own parts run inline: the pool stays the caller's
        take()

    t = threading.Thread(target=run, name="exact-shadows-beside", daemon=True)
    t.start()

    def finish():
        take()
        t.join()
        if errors:
            raise errors[0]
        return results

    return finish


def even_slices(n: int, k: int, min_size: int) -> list[slice]:
    """At most k contiguous slices of range(n), each of at least min_size items (one slice
    when n is smaller than 2 x min_size)."""
    k = max(1, min(k, n // max(min_size, 1)))
    cuts = np.linspace(0, n, k + 1).astype(np.int64)
    return [slice(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]


def thread_chunks(weights: np.ndarray, max_total: int, min_part: int) -> list[slice]:
    """Consecutive chunks of items of total weight at most ``max_total`` (G.weight_chunks), and
    at least as many as there are threads when the total allows parts of ``min_part``."""
    total = int(np.sum(weights))
    k = max(1, min(n_threads(), total // max(min_part, 1)))
    return list(G.weight_chunks(weights, min(max_total, -(-total // k) if total else max_total)))


def _tune_malloc() -> None:
    """In a plain Python process on glibc (not inside Blender), called once at import, before
    any thread starts (glibc fixes its arena limit when a second thread first allocates):
    - one malloc arena for every thread (unless ``MALLOC_ARENA_MAX`` is set): threads (ours,
      Embree's) otherwise get arenas of their own, which keep the large blocks numpy frees (the
      forest benchmark peaks at about 1.67 GB this way, 1.97 GB without, at the same speed);
    - blocks up to 32 MB from the heap, and up to 512 MB of freed heap kept for the next arrays
      (unless a ``MALLOC_*`` threshold is set): glibc's default hands back the top of the heap
      as soon as 2x its mmap threshold lies free there, and each later array faults its pages
      in anew (README: Threads)."""
    if not sys.platform.startswith("linux") or "bpy" in sys.modules:
        return
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
    except (OSError, AttributeError):
        return
    if not os.environ.get("MALLOC_ARENA_MAX"):
        libc.mallopt(-8, 1)  # M_ARENA_MAX (malloc.h)
    if not any(os.environ.get(f"MALLOC_{k}_") for k in ("MMAP_THRESHOLD", "TRIM_THRESHOLD", "TOP_PAD")):
        libc.mallopt(-3, 32 << 20)  # M_MMAP_THRESHOLD (its largest allowed value)
        libc.mallopt(-1, 512 << 20)  # M_TRIM_THRESHOLD
        libc.mallopt(-2, 64 << 20)  # M_TOP_PAD


def _no_madvise_hugepage() -> None:
    """In a plain Python process on Linux (not inside Blender), unless ``NUMPY_MADVISE_HUGEPAGE``
    is set: numpy's large arrays are not marked for transparent huge pages. With the kernel's
    THP defrag setting ``madvise`` (this machine's), a page fault in a marked array can stall
    while the kernel compacts memory for a 2 MB page: the bunny field spent 1.1-1.5 s of kernel
    time in its setup and intersections so, 0.5-0.7 s without (README: Threads)."""
    if not sys.platform.startswith("linux") or "bpy" in sys.modules or "NUMPY_MADVISE_HUGEPAGE" in os.environ:
        return
    try:
        from numpy._core import multiarray  # numpy 2 (and 1.26)
    except ImportError:
        from numpy.core import multiarray
    toggle = getattr(multiarray, "_set_madvise_hugepage", None)
    if toggle is not None:
        toggle(False)


_tune_malloc()
_no_madvise_hugepage()
