"""Output. In: Regions with flags. Out: the ShadowResult arrays: output vertices, polygons,
corner weights (mean value coordinates for interior points), facing, boundary edges."""

from __future__ import annotations

import numpy as np

from . import _util as U
from . import grouping as G
from .arrangement import Vertices
from .regions import Regions
from .result import CornerWeights, ShadowResult
from .scene import Scene
from .tolerances import Tolerances


def assemble(scene: Scene, light, regions: Regions, lit_r, verts: Vertices, sk, eps) -> ShadowResult:
    """The output arrays of the pieces. ``lit_r``: a flag per region, or a row of flags (one
    per light of a study: boundary edges are then where any flag changes); ``light`` None leaves
    ``facing`` False (a study sets it per light)."""
    V = scene.vertices
    E = scene.edges
    n0 = verts.n_orig
    ns = len(verts.split_t)
    # sort output faces by source face for locality
    order = np.argsort(regions.face, kind="stable")
    sizes = np.diff(regions.offsets)[order]
    offs = G.offsets_from_sizes(sizes)
    src = regions.offsets[order].repeat(sizes) + G.ragged_arange(sizes)
    vids = regions.vids[src]
    face = regions.face[order]
    lit = lit_r[order].astype(bool)
    cf = np.repeat(face, sizes)  # source face per output corner
    # ---- corner weights
    # original vertex: the source face's corner of that vertex
    NVk = np.int64(len(V) + 1)
    ckey = scene.corner_face * NVk + scene.corner_verts
    so = np.argsort(ckey)
    sk_sorted = ckey[so]

    def corner_of(f, v):
        k = f * NVk + v
        i = np.clip(np.searchsorted(sk_sorted, k), 0, len(so) - 1)
        return so[i]

    is_o = vids < n0
    is_s = (vids >= n0) & (vids < n0 + ns)
    is_i = vids >= n0 + ns
    nw = np.where(is_o, 1, np.where(is_s, 2, scene.face_sizes[cf]))
    woff = G.offsets_from_sizes(nw)
    wc = np.zeros(int(woff[-1]), dtype=np.int64)
    ww = np.zeros(int(woff[-1]))
    io = np.flatnonzero(is_o)
    wc[woff[io]] = corner_of(cf[io], vids[io])
    ww[woff[io]] = 1.0
    isx = np.flatnonzero(is_s)
    e = verts.split_edge[vids[isx] - n0]
    t = verts.split_t[vids[isx] - n0]
    wc[woff[isx]] = corner_of(cf[isx], E[e, 0])
    ww[woff[isx]] = 1 - t
    wc[woff[isx] + 1] = corner_of(cf[isx], E[e, 1])
    ww[woff[isx] + 1] = t
    ii = np.flatnonzero(is_i)
    if ii.size:
        fi = cf[ii]
        xy = verts.inner_xy[vids[ii] - n0 - ns]
        k = scene.face_sizes[fi]
        cc = scene.face_offsets[fi].repeat(k) + G.ragged_arange(k)
        # each point's weights are its own: chunks of points side by side
        scene.corner_2d(), scene.corner_next  # noqa: B018 (built here, not in the threads)
        chunks = U.thread_chunks(k, 2_000_000, 200_000)
        w = np.concatenate([np.zeros(0)] + U.parallel_map(
            lambda sl: mean_value_weights(scene, fi[sl], xy[sl]), chunks))
        dst = woff[ii].repeat(k) + G.ragged_arange(k)
        wc[dst] = cc
        ww[dst] = w
    cw = CornerWeights(woff, wc, ww)
    # ---- vertex positions: original, edge splits, interior points (by their weights)
    out_V = np.empty((verts.n, 3))
    out_V[:n0] = V
    if ns:
        out_V[n0 : n0 + ns] = (
            V[E[verts.split_edge, 0]] * (1 - verts.split_t)[:, None]
            + V[E[verts.split_edge, 1]] * verts.split_t[:, None]
        )
    n_weight_errors = 0
    if ii.size:
        # each interior point from its own weights only (its face's corners, in order)
        wV = G.take_rows(V, scene.corner_verts[cc]) * w[:, None]
        pos3 = np.add.reduceat(wV, G.offsets_from_sizes(k)[:-1], axis=0)
        # self-check: the weights must put each interior point where the split found it (its
        # 2-D point on the face's plane); where they do not, the point keeps its plane position
        o, ax, ay = scene.face_frame
        on_plane = o[fi] + ax[fi] * xy[:, :1] + ay[fi] * xy[:, 1:]
        off = U.norm(pos3 - on_plane) > Tolerances(eps).weight_error
        n_weight_errors = int(len(np.unique(vids[ii][off])))
        pos3[off] = on_plane[off]
        out_V[vids[ii]] = pos3
    # ---- compact: drop unused split / interior vertices
    keep = np.zeros(verts.n, bool)
    keep[:n0] = True
    keep[vids] = True
    remap = np.cumsum(keep) - 1
    out_V = out_V[keep]
    cv = remap[vids]
    # ---- facing
    n = scene.face_normals[face]
    q = scene.face_centroid[face]
    facing = light.plane_side(n, q) < 0 if light is not None else np.zeros(len(face), bool)
    bedges = boundary_edges(offs, cv, len(out_V), lit)
    res = ShadowResult(out_V, offs, cv, lit, facing, face, cw, bedges, sk)
    res.stats["weight_errors"] = n_weight_errors
    return res


def boundary_edges(offs: np.ndarray, cv: np.ndarray, n_verts: int, lit: np.ndarray) -> np.ndarray:
    """Output vertex pairs (b, 2) of the edges whose incident faces differ in ``lit`` (a flag per
    face, or a row of flags: differ in any)."""
    sizes = np.diff(offs)
    nxt = G.next_in_rows(offs)
    a, b = cv, cv[nxt]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo.astype(np.int64) * (n_verts + 1) + hi
    o2 = G.argsort_stable(key)
    ks = key[o2]
    grp = np.r_[True, ks[1:] != ks[:-1]]
    if not ks.size:
        return np.zeros((0, 2), np.int64)
    # each face's flags as one code (its bits, in words of 64 steps)
    bits = np.packbits(np.asarray(lit, bool).reshape(len(sizes), -1), axis=1, bitorder="little")
    codes = np.pad(bits, ((0, 0), (0, -bits.shape[1] % 8))).view(np.uint64).T
    # the copies of an edge are consecutive: lit in one and shadowed in another, at some step
    # (their faces' codes differ)
    starts = np.flatnonzero(grp)
    mixed = np.zeros(len(starts), bool)
    for c in codes:
        cs = np.repeat(c, sizes)[o2]
        mixed |= np.minimum.reduceat(cs, starts) != np.maximum.reduceat(cs, starts)
    ku = ks[grp][mixed]
    return np.stack([ku // (n_verts + 1), ku % (n_verts + 1)], axis=1)


def mean_value_weights(scene, face: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Mean value coordinates of 2-D points ``xy`` inside their faces (exact for linear
    functions): the weights of each point's face corners, in corner order, point after point."""
    k = scene.face_sizes[face]
    m = len(face)
    rep = np.repeat(np.arange(m), k)
    cc = scene.face_offsets[face].repeat(k) + G.ragged_arange(k)
    c2d = scene.corner_2d()
    cxy = c2d[cc]
    d = cxy - xy[rep]
    r = U.norm(d)
    nx = scene.corner_next[cc]
    dn = c2d[nx] - xy[rep]
    rn = U.norm(dn)
    cr = U.cross2(d, dn)
    dt = U.rowdot(d, dn)
    # tan(alpha/2) = cross / (r rn + d.dn): stable where the point is in line with a corner pair
    # (alpha = 0, where the form (r rn - d.dn) / cross divides rounding noise by rounding noise)
    den = r * rn + dt
    on_edge = den <= 1e-12 * r * rn  # alpha = pi: the point lies on this edge
    with np.errstate(divide="ignore", invalid="ignore"):
        tanh = np.where(on_edge, 0.0, cr / np.where(on_edge, 1.0, den))
    # previous corner's tan within each group
    k = np.bincount(rep, minlength=m)
    start = np.repeat(np.cumsum(k) - k, k)
    pos = np.arange(len(rep)) - start
    prev = start + (pos - 1) % np.repeat(k, k)
    nxt = start + (pos + 1) % np.repeat(k, k)
    w = (tanh[prev] + tanh) / np.maximum(r, 1e-300)
    s = np.bincount(rep, weights=w, minlength=m)
    w = w / np.where(np.abs(s[rep]) > 0, s[rep], 1.0)
    # a point on an edge takes the linear weights of its two corners, one on a corner that corner
    near = r <= 1e-14 * (1 + np.maximum(np.abs(cxy[:, 0]), np.abs(cxy[:, 1])))
    on_edge &= ~near & ~near[nxt]
    if on_edge.any():
        g = np.zeros(m, bool)
        g[rep[on_edge]] = True
        first = np.flatnonzero(on_edge)
        first = first[np.r_[True, rep[first[1:]] != rep[first[:-1]]]]
        w = np.where(g[rep], 0.0, w)
        tot = r[first] + rn[first]
        w[first] = rn[first] / tot
        w[nxt[first]] = r[first] / tot
    if near.any():
        g = np.zeros(m, bool)
        g[rep[near]] = True
        w = np.where(g[rep], near.astype(float), w)
    return w
