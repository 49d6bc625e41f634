"""The self-check. In: Regions of every face. Out: every face with a piece, the faces whose
pieces do not add up to the face's area (within eps x perimeter), and the loss-free fallback
that splits them again."""

from __future__ import annotations

import numpy as np

from . import _util as U
from . import grouping as G
from .arrangement import Vertices
from .classify import classify_regions
from .regions import Regions
from .scene import Scene
from .tolerances import Tolerances


def vote(scene, lights, eps, tracer, regions: Regions, verts, arr) -> np.ndarray:
    """The full vote of :func:`classify_regions` under each light: (n regions, n lights); the
    lights' votes run side by side."""
    cols = U.parallel_map(lambda lt: classify_regions(scene, lt, eps, tracer, regions, verts, arr), lights)
    return np.stack(cols, axis=1).reshape(len(regions.face), len(lights))


def restore_missing(scene, lights, eps, tracer, regions: Regions, lit_r, verts, arr):
    """Every input face keeps at least one piece: a face the split left with none (a sliver
    whose cycles measure zero area) comes back as its own polygon, classified like any piece
    (``lit_r``: one column per light of ``lights``)."""
    miss = np.flatnonzero(np.bincount(regions.face, minlength=scene.n_faces) == 0)
    if miss.size == 0:
        return regions, lit_r
    corners, k = G.csr_gather(scene.face_offsets, miss)
    add = Regions(miss, G.offsets_from_sizes(k), scene.corner_verts[corners], np.full(len(miss), -1))
    lit_add = vote(scene, lights, eps, tracer, add, verts, arr)
    face = np.concatenate([regions.face, add.face])
    offs = np.concatenate([regions.offsets, regions.offsets[-1] + add.offsets[1:]])
    return (Regions(face, offs, np.concatenate([regions.vids, add.vids]),
                    np.concatenate([regions.cycle, add.cycle])), np.concatenate([lit_r, lit_add]))


def area_check(scene: Scene, regions: Regions, arr, areas: np.ndarray) -> np.ndarray:
    """Faces whose pieces do not add up to the face's area within what moving points by eps can
    change (eps x perimeter): the split lost or doubled some of them. ``areas``: the pieces'
    areas (:func:`regions.region_areas`)."""
    got = np.bincount(regions.face, weights=areas, minlength=scene.n_faces)
    c2 = arr.c2d
    cn = scene.corner_next
    cf, nf = scene.corner_face, scene.n_faces
    want = 0.5 * np.abs(np.bincount(cf, weights=U.cross2(c2, c2[cn]), minlength=nf))
    perim = np.bincount(cf, weights=U.norm(c2[cn] - c2), minlength=nf)
    tol = Tolerances(arr.eps).area_slack(perim) + (1e-12 * scene.diagonal) ** 2
    return np.flatnonzero(np.abs(got - want) > tol)


def fallback(scene, lights, eps, tracer, arr, regions: Regions, lit_r, verts: Vertices, faces, sf, q0, q1):
    """Split the given faces again, by a method that cannot lose area: the face polygon is cut
    by the full lines of its boundary segments (manifold3d CrossSection booleans), so that every
    piece lies on one side of every segment and has one state; the pieces are classified anew.
    Their new vertices are interior points of the face (corners stay shared). ``lit_r``: one
    column per light of ``lights``."""
    from manifold3d import CrossSection, FillRule

    c2 = arr.c2d
    n0, ns = verts.n_orig, len(verts.split_t)
    # new vertices, as (kind, value): on a face edge (scene edge, parameter) or inside (face, xy)
    sp_e, sp_t, in_f, in_xy = [], [], [], []
    f_out, loops = [], []
    for f in faces:
        lo_c, hi_c = scene.face_offsets[f], scene.face_offsets[f + 1]
        outline = c2[lo_c:hi_c]
        cs = [CrossSection([outline], fillrule=FillRule.NonZero)]
        big = 4.0 * (np.ptp(outline, axis=0).max() + 1.0)
        lines = np.unique(np.round(line_keys(q0[sf == f], q1[sf == f]), 12), axis=0)
        for a, d in zip(lines[:, :2], lines[:, 2:], strict=True):
            nrm = np.array([-d[1], d[0]])
            box = [a - big * d, a + big * d, a + big * (d + nrm), a + big * (nrm - d)]
            half = CrossSection([box], fillrule=FillRule.NonZero)
            nxt = []
            for p in cs:
                for q in (p ^ half, p - half):
                    if not q.is_empty() and q.area() > Tolerances(eps).fallback_min_area:
                        nxt.append(q)
            cs = nxt
        ea = outline
        eb = np.roll(outline, -1, axis=0)
        for p in cs:
            for part in p.decompose():
                for loop in part.to_polygons():
                    loop = np.asarray(loop, dtype=np.float64)
                    if len(loop) < 3:
                        continue
                    if 0.5 * np.sum(U.cross2(loop, np.roll(loop, -1, axis=0))) < 0:
                        loop = loop[::-1]
                    vid = np.full(len(loop), -1, dtype=np.int64)
                    # a corner of the face is that corner; a point on one of its edges, a split
                    # of that edge (mean value weights do not hold on the boundary); else new
                    tol = 1e-9 * big
                    dc = U.norm(loop[:, None, :] - outline[None])
                    at = dc.min(1) <= tol
                    vid[at] = scene.corner_verts[lo_c + dc.argmin(1)[at]]
                    ab = eb - ea
                    t = ((loop[:, None, :] - ea[None]) * ab[None]).sum(2) / (ab * ab).sum(1)[None]
                    t = np.clip(t, 0, 1)
                    de = U.norm(loop[:, None, :] - (ea[None] + ab[None] * t[..., None]))
                    on = ~at & (de.min(1) <= tol)
                    for i in np.flatnonzero(on):
                        k = int(de[i].argmin())
                        c = lo_c + k
                        e = scene.corner_edge[c]
                        sp_e.append(e)
                        sp_t.append(t[i, k] if scene.corner_edge_forward[c] else 1 - t[i, k])
                        vid[i] = -2 - (len(sp_e) - 1)  # placeholder: split number
                    for i in np.flatnonzero(vid == -1):
                        in_f.append(f)
                        in_xy.append(loop[i])
                        vid[i] = -(1 << 40) - (len(in_f) - 1)  # placeholder: inner number
                    f_out.append(f)
                    loops.append(vid)
    # final ids: new splits after the old ones, so that old inner points shift by their count
    n_sp, n_in_old = len(sp_e), len(verts.inner_face)
    verts2 = Vertices(n0, np.concatenate([verts.split_edge, np.asarray(sp_e, dtype=np.int64)]),
                      np.concatenate([verts.split_t, np.asarray(sp_t, dtype=np.float64)]),
                      np.concatenate([verts.inner_face, np.asarray(in_f, dtype=np.int64)]),
                      np.concatenate([verts.inner_xy, np.asarray(in_xy, dtype=np.float64).reshape(-1, 2)]))

    def final(v):
        v = v.copy()
        inner_new = v <= -(1 << 40)
        split_new = (v <= -2) & ~inner_new
        old_inner = v >= n0 + ns
        v[old_inner] += n_sp
        v[split_new] = n0 + ns + (-2 - v[split_new])
        v[inner_new] = n0 + ns + n_sp + n_in_old + (-(1 << 40) - v[inner_new])
        return v

    loops = [final(v) for v in loops]
    regions = Regions(regions.face, regions.offsets, final(regions.vids), regions.cycle)
    sizes = np.array([len(x) for x in loops], dtype=np.int64)
    offs = G.offsets_from_sizes(sizes)
    fb = Regions(np.asarray(f_out, dtype=np.int64), offs,
                 np.concatenate(loops) if loops else np.zeros(0, np.int64), np.full(len(loops), -1))
    lit_fb = vote(scene, lights, eps, tracer, fb, verts2, arr)
    keep = ~np.isin(regions.face, faces)
    kr = np.flatnonzero(keep)
    L = np.diff(regions.offsets)[kr]
    vk = regions.vids[regions.offsets[kr].repeat(L) + G.ragged_arange(L)]
    allL = np.concatenate([L, sizes])
    offs2 = G.offsets_from_sizes(allL)
    out = Regions(np.concatenate([regions.face[kr], fb.face]), offs2, np.concatenate([vk, fb.vids]),
                  np.full(len(allL), -1))
    return out, np.concatenate([lit_r[kr], lit_fb]), verts2


def line_keys(q0, q1):
    """(point, unit direction) of the supporting line of each segment, the direction made unique."""
    d = q1 - q0
    d = d / np.maximum(U.norm(d, keepdims=True), 1e-300)
    flip = (d[:, 0] < 0) | ((d[:, 0] == 0) & (d[:, 1] < 0))
    d[flip] *= -1
    # the point of the line closest to the origin, so that one line has one key
    a = q0 - d * U.rowdot(q0, d)[:, None]
    return np.concatenate([a, d], axis=1)
