"""Shared array idioms (in the manner of trimesh's grouping.py): ragged ranges, CSR offsets and
gathers, group starts, packed integer keys that never overflow, pairs within groups, and the
distance from points to segments. numpy only."""

from __future__ import annotations

import numpy as np

_INT64_MAX = np.iinfo(np.int64).max


def lexsort2(minor: np.ndarray, major: np.ndarray) -> np.ndarray:
    """``np.lexsort((minor, major))`` for integer ``major`` and float ``minor`` keys, the same
    order, by one stable argsort of major + minor squeezed into [0, 0.5]: rounding keeps that
    key monotone, so it can only tie rows, and the tied runs whose minors it put out of order
    are lexsorted again. Several times faster than np.lexsort on float keys that are not
    nearly sorted already; non-finite minors go to np.lexsort."""
    m = np.asarray(minor, dtype=np.float64)
    n = len(m)
    if n < 2:
        return np.arange(n, dtype=np.int64)
    M = np.asarray(major, dtype=np.int64)
    lo, hi = m.min(), m.max()
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return np.lexsort((m, M))
    if int(M.max()) - int(M.min()) >= 1 << 31:  # dense ranks instead (fewer than 2**31)
        ob = np.argsort(M)
        Ms = M[ob]
        M = np.empty(n, np.int64)
        M[ob] = np.cumsum(np.r_[0, Ms[1:] != Ms[:-1]])
    key = (M - M.min()).astype(np.float64)
    if hi > lo:
        key += (m - lo) * (0.5 / (hi - lo))
    o = np.argsort(key, kind="stable")
    ks = key[o]
    eq = ks[1:] == ks[:-1]
    bad = eq & (m[o[1:]] < m[o[:-1]])
    if bad.any():
        run = np.cumsum(np.r_[True, ~eq])
        redo = np.zeros(int(run[-1]) + 1, bool)
        redo[run[1:][bad]] = True
        pos = np.flatnonzero(redo[run])
        sub = o[pos]
        o[pos] = sub[np.lexsort((sub, m[sub], run[pos]))]
    return o


def argsort_stable(keys: np.ndarray) -> np.ndarray:
    """``np.argsort(keys, kind="stable")``, the same order, faster for integer keys far from
    sorted: keys in order need no sort, keys nearly in order (fewer than 1 in 200 out of order)
    the stable sort (timsort takes their runs), the others the default (SIMD) sort of unique
    keys (key - min) * n + position, whose order is the stable one (2-3x faster on them)."""
    k = np.asarray(keys)
    n = len(k)
    if n < 2 or k.ndim != 1 or k.dtype.kind not in "iu":
        return np.argsort(k, kind="stable")
    d = np.count_nonzero(k[1:] < k[:-1])
    if d == 0:
        return np.arange(n, dtype=np.int64)
    lo, hi = int(k.min()), int(k.max())
    if 200 * d < n or (hi - lo + 1) * n >= 1 << 63:
        return np.argsort(k, kind="stable")
    comp = (k - np.asarray(lo).astype(k.dtype)).astype(np.int64) * np.int64(n)
    comp += np.arange(n, dtype=np.int64)
    return np.argsort(comp)


def offsets_from_sizes(sizes: np.ndarray) -> np.ndarray:
    """CSR offsets (n+1,) from row sizes (n,): row i is items[offsets[i]:offsets[i+1]]."""
    sizes = np.asarray(sizes, dtype=np.int64)
    offs = np.zeros(len(sizes) + 1, dtype=np.int64)
    np.cumsum(sizes, out=offs[1:])
    return offs


def csr_gather(offsets: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat item indices of the given rows of a CSR layout, in row order, and each row's size."""
    rows = np.asarray(rows, dtype=np.int64)
    sizes = offsets[rows + 1] - offsets[rows]
    return np.repeat(offsets[rows], sizes) + ragged_arange(sizes), sizes


def weight_chunks(weights: np.ndarray, max_total: int = 500_000):
    """Consecutive slices of items whose weights sum to about ``max_total`` each (at least one
    item each): to bound the memory of work that expands every item into ``weight`` rows."""
    w = np.asarray(weights, dtype=np.int64)
    if w.size == 0:
        return
    csum = np.cumsum(w)
    cuts = np.searchsorted(csum, np.arange(max_total, int(csum[-1]), max_total), side="right")
    bounds = np.unique(np.r_[0, cuts, len(w)])
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        yield slice(int(lo), int(hi))


def next_in_rows(offsets: np.ndarray) -> np.ndarray:
    """For each item of a CSR layout, the index of the next item of its row, cyclically (the
    next corner of a polygon)."""
    nxt = np.arange(int(offsets[-1])) + 1
    nxt[offsets[1:] - 1] = offsets[:-1]
    return nxt


def prev_in_rows(offsets: np.ndarray) -> np.ndarray:
    """For each item of a CSR layout, the index of the previous item of its row, cyclically
    (the inverse of :func:`next_in_rows`)."""
    prv = np.arange(int(offsets[-1])) - 1
    prv[offsets[:-1]] = offsets[1:] - 1
    return prv


def group_starts(sorted_keys: np.ndarray) -> np.ndarray:
    """True where a run of equal keys begins in a sorted array."""
    k = np.asarray(sorted_keys)
    return np.r_[True, k[1:] != k[:-1]] if len(k) else np.zeros(0, bool)


def interval_runs(group: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Intervals [lo, hi] (lo <= hi) of each group joined into runs where they overlap or leave
    gaps no wider than tol: each interval's run, and per run (numbered by group, then along it)
    the interval whose lo starts it and the one that reaches its highest hi."""
    n = len(group)
    if n == 0:
        z = np.zeros(0, np.int64)
        return z, z, z
    o = lexsort2(lo, group)
    g, a = group[o], lo[o]
    # the highest hi so far within the group: a cumulative max of keys that the group's place
    # in the order dominates (dense group number x n + the rank of hi)
    rank = np.empty(n, np.int64)
    by_hi = np.argsort(hi[o], kind="stable")
    rank[by_hi] = np.arange(n)
    gnew = np.r_[False, g[1:] != g[:-1]]
    reach = np.maximum.accumulate(np.cumsum(gnew).astype(np.int64) * n + rank) % n
    new = np.r_[True, gnew[1:] | (a[1:] > hi[o][by_hi[reach[:-1]]] + tol)]
    run = np.empty(n, np.int64)
    run[o] = np.cumsum(new) - 1
    starts = np.flatnonzero(new)
    ends = np.r_[starts[1:], n] - 1
    return run, o[starts], o[by_hi[reach[ends]]]


def unique_rows(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of a 2-D array in lexicographic order and each row's index among them:
    ``np.unique(X, axis=0, return_inverse=True)``, by a lexsort of the columns (several times
    faster than numpy's structured sort of whole rows)."""
    X = np.asarray(X)
    if X.ndim != 2 or not len(X):
        u, inv = np.unique(X, axis=0, return_inverse=True)
        return u, inv.reshape(-1)
    o = np.lexsort(X.T[::-1])
    Xs = X[o]
    new = np.r_[True, row_any(Xs[1:] != Xs[:-1])]
    inv = np.empty(len(X), dtype=np.int64)
    inv[o] = np.cumsum(new) - 1
    return Xs[new], inv


def pack_keys(*cols: np.ndarray, bounds: tuple[int, ...]) -> np.ndarray:
    """One int64 key per row of non-negative integer columns (col k < bounds[k]): equal rows get
    equal keys and keys sort like the rows (lexicographically). Mixed radix while the product of
    the bounds fits in int64, else the rank of each row among the distinct rows (no overflow)."""
    cols = [np.asarray(c, dtype=np.int64) for c in cols]
    prod = 1
    for b in bounds:
        prod *= int(max(b, 1))
    if prod <= _INT64_MAX:
        key = cols[0].copy()
        for c, b in zip(cols[1:], bounds[1:], strict=True):
            key = key * np.int64(max(b, 1)) + c
        return key
    if not len(cols[0]):
        return np.zeros(0, np.int64)
    return unique_rows(np.stack(cols, axis=1))[1]


def _row_hash(X: np.ndarray) -> np.ndarray:
    """A 64-bit hash of each row's bit patterns (float64, C-contiguous)."""
    bits = X.view(np.uint64)
    h = np.zeros(len(X), dtype=np.uint64)
    for c in range(X.shape[1]):
        h = (h ^ bits[:, c]) * np.uint64(0x9E3779B97F4A7C15)
        h ^= h >> np.uint64(29)
    return h


def first_of_equal_rows(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of X (floats) equal value for value, grouped: the index of each group's first row
    (in the order first seen) and each row's group (an index into the first array). Like
    np.unique with axis=0, its groups re-ordered by first occurrence: a sort of one 64-bit hash
    per row, checked row by row (on a hash collision, a lexsort of the columns)."""
    n = len(X)
    if n == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z
    Xn = np.ascontiguousarray(X, dtype=np.float64) + 0.0  # -0.0 becomes 0.0, as np.unique sees it
    h = _row_hash(Xn)
    # any order of equal hashes (the default sort, several times faster on random keys than
    # the stable one): each group's first row is its least index, taken below
    o = np.argsort(h)
    Xs = Xn[o]
    same = row_all(Xs[1:] == Xs[:-1])
    hs = h[o]
    if (same != (hs[1:] == hs[:-1])).any():  # two different rows share a hash
        o = np.lexsort(Xn.T[::-1])
        Xs = Xn[o]
        same = row_all(Xs[1:] == Xs[:-1])
    new = np.r_[True, ~same]
    grp = np.cumsum(new) - 1
    firsts = np.minimum.reduceat(o, np.flatnonzero(new))
    order = np.argsort(firsts)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    inv = np.empty(n, dtype=np.int64)
    inv[o] = rank[grp]
    return firsts[order], inv


def top_ranks_in_rows(values: np.ndarray, offsets: np.ndarray, k: int,
                      row: np.ndarray | None = None) -> np.ndarray:
    """Each item's rank in its row (CSR ``offsets``, no empty row; ``row``: each item's row, if
    the caller has it) by value, largest first, ties by position; items ranked k or later get k.
    The ranks of ``np.lexsort((-values, row))``, by k passes of a row maximum (for small k: no
    sort). Values must be finite."""
    v = np.array(values, dtype=np.float64)
    rank = np.full(len(v), k, dtype=np.int64)
    if not len(v):
        return rank
    if row is None:
        row = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    for r in range(k):
        m = np.maximum.reduceat(v, offsets[:-1])
        top = np.flatnonzero((v == m[row]) & (v > -np.inf))
        top = top[group_starts(row[top])]  # the first of equal values in each row
        rank[top] = r
        v[top] = -np.inf
    return rank


def row_norm(v: np.ndarray, keepdims: bool = False) -> np.ndarray:
    """Euclidean norm along the last axis, the same float64 values as ``np.linalg.norm(v,
    axis=-1)`` (the squares summed in the same order, for up to 4 components), about 3x faster."""
    v = np.asarray(v)
    if v.shape[-1] > 4 or v.dtype.kind != "f":
        return np.linalg.norm(v, axis=-1, keepdims=keepdims)
    s = v[..., 0] * v[..., 0]
    for k in range(1, v.shape[-1]):
        s += v[..., k] * v[..., k]
    np.sqrt(s, out=s)
    return s[..., None] if keepdims else s


_ROW_REDUCE = {"max": np.maximum, "min": np.minimum, "all": np.logical_and, "any": np.logical_or}


def _by_columns(a: np.ndarray, op: str, axis: int) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != 2 or a.size == 0:
        return getattr(a, op)(axis=axis)
    if axis == 1:  # one pass over each column, as 1-D arrays (the same values as the reduction)
        f = _ROW_REDUCE[op]
        out = f(a[:, 0], a[:, 1]) if a.shape[1] > 1 else a[:, 0].copy()
        for k in range(2, a.shape[1]):
            f(out, a[:, k], out=out)
        return out
    return np.array([getattr(a[:, k], op)() for k in range(a.shape[1])], dtype=a.dtype)


def row_count(a: np.ndarray) -> np.ndarray:
    """``a.sum(axis=1)`` of a boolean 2-D array with few columns (how many are set per row), as
    int64, column by column (:func:`row_max`)."""
    a = np.asarray(a, dtype=bool)
    if a.ndim != 2 or a.size == 0:
        return a.sum(axis=1).astype(np.int64)
    out = a[:, 0].astype(np.int64)
    for k in range(1, a.shape[1]):
        out += a[:, k]
    return out


def row_max(a: np.ndarray) -> np.ndarray:
    """``a.max(axis=1)`` of a 2-D array with few columns, column by column: the same values,
    5-20x faster (numpy reduces a short last axis one row at a time)."""
    return _by_columns(a, "max", 1)


def row_min(a: np.ndarray) -> np.ndarray:
    """``a.min(axis=1)``, column by column (:func:`row_max`)."""
    return _by_columns(a, "min", 1)


def row_all(a: np.ndarray) -> np.ndarray:
    """``a.all(axis=1)`` of a boolean 2-D array, column by column (:func:`row_max`)."""
    return _by_columns(np.asarray(a, dtype=bool), "all", 1)


def row_any(a: np.ndarray) -> np.ndarray:
    """``a.any(axis=1)`` of a boolean 2-D array, column by column (:func:`row_max`)."""
    return _by_columns(np.asarray(a, dtype=bool), "any", 1)


def col_min(a: np.ndarray) -> np.ndarray:
    """``a.min(axis=0)`` of a 2-D array with few columns, one 1-D reduction per column (numpy
    walks the rows of a short-row array one at a time, 10-20x slower)."""
    return _by_columns(a, "min", 0)


def col_max(a: np.ndarray) -> np.ndarray:
    """``a.max(axis=0)``, one 1-D reduction per column (:func:`col_min`)."""
    return _by_columns(a, "max", 0)


def row_cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of 3-vectors along the last axis (broadcast), the same float64 values as
    ``np.cross(a, b)`` (its products and differences, in its order), about 3x faster."""
    a, b = np.asarray(a), np.asarray(b)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b, np.float64))
    np.multiply(a[..., 1], b[..., 2], out=out[..., 0])
    out[..., 0] -= a[..., 2] * b[..., 1]
    np.multiply(a[..., 2], b[..., 0], out=out[..., 1])
    out[..., 1] -= a[..., 0] * b[..., 2]
    np.multiply(a[..., 0], b[..., 1], out=out[..., 2])
    out[..., 2] -= a[..., 1] * b[..., 0]
    return out


def point_segment_distance(P: np.ndarray, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from points P to segments AB (row by row, any dimension) and the parameter of the
    closest point along AB, clipped to [0, 1]."""
    ab = B - A
    den = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("ij,ij->i", P - A, ab) / np.where(den > 0, den, 1.0)
    t = np.clip(np.where(den > 0, t, 0.0), 0.0, 1.0)
    return row_norm(P - (A + ab * t[:, None])), t


def take_rows(a: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``a[idx]`` for an integer index array along the first axis, by ``np.take``: the same
    values, several times faster than fancy indexing for arrays of small rows ((n, 2), (n, 3),
    (n, 3, 3))."""
    return np.take(a, idx, axis=0)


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


def pairs_in_groups_keyed(keys: np.ndarray, items: np.ndarray, max_pairs: int = 4_000_000):
    """Every pair (i, j), i != j, of items sharing a key, with that key, in chunks of about
    ``max_pairs``: once per group that holds both (an item is listed once per key), not
    deduplicated across groups."""
    if keys.size == 0:
        return
    o = np.lexsort((items, keys))
    k, it = keys[o], items[o]
    start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    size = np.diff(np.r_[start, len(k)])
    gend = np.repeat(start + size, size)
    pos = np.arange(len(k))
    for a, b in range_pairs(pos + 1, gend - pos - 1, max_pairs):
        i, j = it[a], it[b]
        keep = i != j
        yield i[keep], j[keep], k[a[keep]]


def range_pairs(first: np.ndarray, count: np.ndarray, max_pairs: int = 4_000_000):
    """Pairs (p, q) for every entry p and each q in first[p] .. first[p] + count[p] - 1, in
    chunks of about ``max_pairs`` pairs (whole entries per chunk)."""
    csum = np.cumsum(count)
    total = int(csum[-1]) if csum.size else 0
    cuts = np.searchsorted(csum, np.arange(max_pairs, total, max_pairs), side="left")
    bounds = np.r_[0, cuts + 1, len(count)]
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        if hi <= lo:
            continue
        c = count[lo:hi]
        yield np.repeat(np.arange(lo, hi), c), np.repeat(first[lo:hi], c) + ragged_arange(c)


def unique_small(x: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(x, return_inverse=True)`` for integers 0 <= x < n, by a mask of n flags
    instead of a sort (for x that covers much of 0..n-1: a mesh's corner vertices)."""
    seen = np.zeros(n, bool)
    seen[x] = True
    rank = np.cumsum(seen, dtype=np.int64) - 1
    return np.flatnonzero(seen), rank[x]


def group_box(group: np.ndarray, pts: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per group 0..n-1, the low and high corners of its points' box (inf / -inf when it has
    none): ``np.minimum.at`` / ``np.maximum.at`` one column at a time (numpy's fast 1-D path;
    on (k, 2) rows they run several times slower)."""
    d = pts.shape[1]
    lo = np.full((d, n), np.inf)
    hi = np.full((d, n), -np.inf)
    for a in range(d):
        col = np.ascontiguousarray(pts[:, a])
        np.minimum.at(lo[a], group, col)
        np.maximum.at(hi[a], group, col)
    return lo.T.copy(), hi.T.copy()


def in_sorted(x: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """``np.isin(x, keys)`` for sorted ``keys``, by binary search (no sort of x)."""
    if not len(keys):
        return np.zeros(len(x), bool)
    j = np.minimum(np.searchsorted(keys, x), len(keys) - 1)
    return keys[j] == x


def unique_pairs(i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct pairs (i, j) of non-negative integers, sorted by i then j."""
    if i.size == 0:
        return i.astype(np.int64), j.astype(np.int64)
    m = int(max(i.max(), j.max())) + 1
    key = i.astype(np.int64) * m + j  # m * m fits in int64 up to 3e9 items
    # np.unique's values (any sort gives them): keys nearly in order (most callers' come in
    # order of i) go to a stable sort (timsort takes their runs); the others, more than 1 in 200
    # out of order, to the default sort, 2-10x faster on them (the chart grid's candidates:
    # 66M keys of a city study, 0.98 -> 0.50 s)
    d = np.count_nonzero(key[1:] < key[:-1])
    if d:
        key = np.sort(key, kind="stable" if 200 * d < len(key) else None)
    return np.divmod(key[group_starts(key)], m)


def components(n: int, a: np.ndarray, b: np.ndarray, max_rounds: int = 200) -> np.ndarray:
    """Connected components of n items linked by pairs (a, b): one root item per component, for
    every item (roots hooked to the smaller root of each link, then pointer jumping)."""
    lab = np.arange(n)
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    for _ in range(max_rounds):
        la, lb = lab[a], lab[b]
        diff = la != lb
        if not diff.any():
            return lab
        la, lb = la[diff], lb[diff]
        m = np.minimum(la, lb)
        np.minimum.at(lab, la, m)
        np.minimum.at(lab, lb, m)
        while True:  # every pointer goes to a smaller item: jumping ends at the roots
            nl = lab[lab]
            if np.array_equal(nl, lab):
                break
            lab = nl
    raise RuntimeError(f"connected components did not converge in {max_rounds} rounds")
