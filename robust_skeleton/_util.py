"""Small vectorised helpers shared by the phases."""

from __future__ import annotations

import numpy as np


def rowdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product."""
    return np.einsum("ij,ij->i", a, b)


def normalize(v: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length (zero rows stay zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def orthonormal_axes(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors per row so that (ax, ay, n) is right-handed and orthonormal."""
    n = np.atleast_2d(n)
    pick = np.where(np.abs(n[:, [0]]) < 0.6, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    ax = normalize(np.cross(pick, n))
    zero = np.linalg.norm(ax, axis=1) == 0
    ax[zero] = [1.0, 0, 0]
    ay = np.cross(n, ax)
    ay[zero] = [0, 1.0, 0]
    return ax, ay


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def ragged_arange(counts: np.ndarray) -> np.ndarray:
    """Concatenation of arange(c) for each c in counts."""
    counts = np.asarray(counts, dtype=np.int64)
    tot = int(counts.sum())
    if tot == 0:
        return np.zeros(0, dtype=np.int64)
    starts = np.cumsum(counts) - counts
    return np.arange(tot, dtype=np.int64) - np.repeat(starts, counts)


def pairs_in_groups(keys: np.ndarray, items: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All unordered pairs (i, j), i != j, of items that share a key (deduplicated, i < j)."""
    if keys.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    o = np.lexsort((items, keys))
    k, it = keys[o], items[o]
    start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    size = np.diff(np.r_[start, len(k)])
    gstart = np.repeat(start, size)
    gend = gstart + np.repeat(size, size)
    pos = np.arange(len(k))
    cnt = gend - pos - 1
    a = np.repeat(pos, cnt)
    b = a + 1 + ragged_arange(cnt)
    i, j = it[a], it[b]
    keep = i != j
    i, j = np.minimum(i[keep], j[keep]), np.maximum(i[keep], j[keep])
    return unique_pairs(i, j)


def pairs_in_groups_chunked(keys: np.ndarray, items: np.ndarray, max_pairs: int = 4_000_000):
    """Like :func:`pairs_in_groups`, yielding the pairs in chunks of about ``max_pairs`` to bound
    memory. Pairs are deduplicated within a chunk only (a pair met in several groups may come
    again in another chunk)."""
    if keys.size == 0:
        return
    o = np.lexsort((items, keys))
    k, it = keys[o], items[o]
    start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    size = np.diff(np.r_[start, len(k)])
    gend = np.repeat(start + size, size)
    pos = np.arange(len(k))
    cnt = gend - pos - 1
    csum = np.cumsum(cnt)
    total = int(csum[-1]) if csum.size else 0
    cuts = np.searchsorted(csum, np.arange(max_pairs, total, max_pairs), side="left")
    bounds = np.r_[0, cuts + 1, len(k)]
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        if hi <= lo:
            continue
        c = cnt[lo:hi]
        a = np.repeat(pos[lo:hi], c)
        b = a + 1 + ragged_arange(c)
        i, j = it[a], it[b]
        keep = i != j
        i, j = np.minimum(i[keep], j[keep]), np.maximum(i[keep], j[keep])
        yield unique_pairs(i, j)


def cross_pairs_in_groups(
    keys_a: np.ndarray, items_a: np.ndarray, keys_b: np.ndarray, items_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """All pairs (a, b) with a from set A and b from set B sharing a key (deduplicated)."""
    if keys_a.size == 0 or keys_b.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    ob = np.argsort(keys_b, kind="stable")
    kb, ib = keys_b[ob], items_b[ob]
    lo = np.searchsorted(kb, keys_a, side="left")
    hi = np.searchsorted(kb, keys_a, side="right")
    cnt = hi - lo
    a = np.repeat(items_a, cnt)
    b = ib[np.repeat(lo, cnt) + ragged_arange(cnt)]
    return unique_pairs(a, b)


def unique_pairs(i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if i.size == 0:
        return i.astype(np.int64), j.astype(np.int64)
    m = int(max(i.max(), j.max())) + 1
    key = np.unique(i.astype(np.int64) * m + j)
    return key // m, key % m


def segment_cells_2d(
    p0: np.ndarray, p1: np.ndarray, origin: np.ndarray, h: np.ndarray, pad: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid cells (ix, iy) touched by 2-D segments fattened by pad; cell size h (per segment).

    Long segments are cut into pieces no longer than one cell, each covering at most 2x2 cells
    of its bounding box, so a diagonal segment costs O(length / h) cells, not O((length / h)^2).
    Returns (segment index, ix, iy) per entry.
    """
    n = len(p0)
    L = np.abs(p1 - p0).max(axis=1)
    npieces = np.maximum(1, np.ceil(L / h).astype(np.int64))
    seg = np.repeat(np.arange(n), npieces)
    k = ragged_arange(npieces)
    t0 = k / npieces[seg]
    t1 = (k + 1) / npieces[seg]
    d = p1 - p0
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
    r = ragged_arange(cnt)
    nxr = np.repeat(nx, cnt)
    ix = np.repeat(lo[:, 0], cnt) + r % nxr
    iy = np.repeat(lo[:, 1], cnt) + r // nxr
    return s, ix, iy


GRID_M = np.int64(1 << 20)  # cell coordinate range per axis in packed 3-D grid keys


def box_cells(
    lo: np.ndarray, hi: np.ndarray, per_item: int = 24
) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """A uniform 3-D grid for axis-aligned boxes (lo, hi): (item, packed cell key) per covered
    cell, the cell size and the grid's base corner. The cell starts at twice the median box
    extent and grows until about ``per_item`` cells per box suffice."""
    ext = np.max(hi - lo, axis=1)
    h = max(2.0 * float(np.median(ext)), 1e-300)
    budget = per_item * len(lo) + 1000
    base = lo.min(0)
    for _ in range(40):
        il = np.floor((lo - base) / h).astype(np.int64)
        ih = np.floor((hi - base) / h).astype(np.int64)
        cnt = np.prod(ih - il + 1, axis=1)
        if cnt.sum() <= budget and ih.max() < GRID_M:
            break
        h *= 1.6
    n = ih - il + 1
    item = np.repeat(np.arange(len(lo)), cnt)
    r = ragged_arange(cnt)
    nx, ny = np.repeat(n[:, 0], cnt), np.repeat(n[:, 1], cnt)
    cx = np.repeat(il[:, 0], cnt) + r % nx
    cy = np.repeat(il[:, 1], cnt) + (r // nx) % ny
    cz = np.repeat(il[:, 2], cnt) + r // (nx * ny)
    return item, (cx * GRID_M + cy) * GRID_M + cz, h, base
