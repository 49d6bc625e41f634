"""From boundary segments to simple pieces. In: per-face 2-D segments. Out: Regions (simple
polygons, each inside one source face). Bridges for shadow islands, pinched cycles split,
faces that cannot be bridged triangulated, and pieces of equal state merged."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _util as U
from . import grouping as G
from .arrangement import Arrangement, Cycles, Graph, Vertices, pt_xy_of
from .scene import Scene
from .tolerances import Tolerances


def segments_2d(scene: Scene, segs, eps: float, with_index: bool = False):
    """Boundary segments (3-D, one face each) in their face's 2-D frame: (face, start, end), with
    degenerate faces and segments shorter than the tolerance left out (and with ``with_index``
    the index in ``segs`` of each segment kept)."""
    keep = ~scene.degenerate_face[segs.face]
    sf, p0, p1 = segs.face[keep], segs.p0[keep], segs.p1[keep]
    q0, q1 = scene.face_xy(sf, p0, p1)
    ok = U.norm(q1 - q0) > Tolerances(eps).min_segment
    if with_index:
        return sf[ok], q0[ok], q1[ok], np.flatnonzero(keep)[ok]
    return sf[ok], q0[ok], q1[ok]


def split_faces(arr: Arrangement, sf, q0, q1, sources: bool = False):
    """Arrangement of all faces with segments; islands get two bridges to the face boundary.
    Returns (graph, vertices, cycles, faces still holding islands, to be triangulated), and with
    ``sources`` also every constraint sub-edge with the segment it lies on: (face, u, v,
    index into sf), in the returned vertex ids (a sub-edge of several segments comes once per
    segment)."""
    sc = arr.scene
    if len(sf) == 0:
        z = np.zeros(0, dtype=np.int64)
        graph = Graph(z, z, z, np.zeros(0, bool))
        verts = Vertices(len(sc.vertices), z, np.zeros(0), z, np.zeros((0, 2)))
        cyc = Cycles(z, z, z, z, z, z, np.zeros(0), z)
        return (graph, verts, cyc, z) + (((z, z, z, z),) if sources else ())
    graph, verts, src = arr.build_graph(sf, q0, q1, sources=True)
    cyc = arr.cycles(graph, verts)
    bad = _island_faces(arr, cyc)

    def out(graph, verts, cyc, src):
        return (graph, verts, cyc, _island_faces(arr, cyc)) + ((src,) if sources else ())

    if bad.size == 0:
        return out(graph, verts, cyc, src)
    # one bridging pass over the faces with islands only; the splits that the first pass put on
    # their edges are kept, so that their neighbours' boundaries still match. A bridge may still
    # split an edge anew (passing within eps of a concave or busy boundary); the faces on the
    # other side of that edge are then built again, alone, keeping every split now on their
    # edges (the new ones too), and so on while a build splits edges anew
    bf, b0, b1 = _bridges(arr, cyc, verts, bad)
    pending = bad
    for _ in range(Tolerances.rebuild_rounds):
        k = sc.face_sizes[pending]
        bcorner = sc.face_offsets[pending].repeat(k) + G.ragged_arange(k)
        fix = np.isin(verts.split_edge, np.unique(sc.corner_edge[bcorner]))
        inb = np.flatnonzero(np.isin(sf, pending))
        ib = np.flatnonzero(np.isin(bf, pending))
        g2, v2, src2 = arr.build_graph(np.concatenate([sf[inb], bf[ib]]), np.concatenate([q0[inb], b0[ib]]),
                                       np.concatenate([q1[inb], b1[ib]]),
                                       edge_splits=(verts.split_edge[fix], verts.split_t[fix]),
                                       sources=True)
        old_id = _first_pass_split(verts, v2)
        new_e = np.unique(v2.split_edge[old_id < 0])
        graph, verts, cyc, (map1, map2) = _splice(arr, graph, verts, cyc, pending, g2, v2,
                                                  arr.cycles(g2, v2), old_id)
        # sources: the earlier builds' outside the rebuilt faces, this one's on segments (not
        # bridges), both in the spliced ids
        keep1 = ~np.isin(src[0], pending)
        keep2 = src2[3] < len(inb)
        src = tuple(np.concatenate([a[keep1], b[keep2]]) for a, b in zip(
            (src[0], map1(src[1]), map1(src[2]), src[3]),
            (src2[0], map2[src2[1]], map2[src2[2]], inb[np.minimum(src2[3], len(inb) - 1)]),
            strict=True))
        # (a face without segments is no arrangement: its outline takes the splits on its edges)
        others = np.setdiff1d(sc.corner_face[np.isin(sc.corner_edge, new_e)], pending)
        others = others[np.isin(others, sf)]
        if others.size == 0:
            break
        pending = others
    else:  # not settled: build every face again, with the bridges
        graph, verts, src = arr.build_graph(np.concatenate([sf, bf]), np.concatenate([q0, b0]),
                                            np.concatenate([q1, b1]), sources=True)
        keep = src[3] < len(sf)
        src = tuple(a[keep] for a in src)
        cyc = arr.cycles(graph, verts)
    return out(graph, verts, cyc, src)


def _island_faces(arr: Arrangement, cyc: Cycles) -> np.ndarray:
    """Faces with more than one negative cycle: the outer cycle is the most negative, the others
    are islands (numerically flat cycles are degenerate, not islands)."""
    neg = cyc.cyc_area < -Tolerances(arr.eps).flat_area
    nneg = np.bincount(cyc.cyc_face[neg], minlength=arr.scene.n_faces)
    return np.flatnonzero(nneg > 1)


def _bridges(arr: Arrangement, cyc: Cycles, verts: Vertices, bad: np.ndarray):
    """Two bridge segments per island of the faces ``bad``: from its leftmost point to the
    face's leftmost corner, and from its rightmost point to the face's rightmost corner."""
    sc = arr.scene
    tiny = Tolerances(arr.eps).flat_area
    neg = cyc.cyc_area < -tiny
    outer = np.full(sc.n_faces, -1)
    ordr = np.argsort(cyc.cyc_area)[::-1]
    outer[cyc.cyc_face[ordr]] = ordr  # last write = most negative
    isl = np.flatnonzero(neg & (outer[cyc.cyc_face] != np.arange(len(cyc.cyc_area))))
    # island vertices in 2-D
    hc = cyc.he_cycle
    sel = np.isin(hc, isl)
    hf, hu, hcs = cyc.he_face[sel], cyc.he_u[sel], hc[sel]
    xy = pt_xy_of(verts, sc, hf, hu, arr.c2d)
    o = np.lexsort((xy[:, 0], hcs))
    first = o[np.r_[True, hcs[o][1:] != hcs[o][:-1]]]
    last = o[np.r_[hcs[o][1:] != hcs[o][:-1], True]]
    fI = hf[first]
    # corners of min and max x of each island's face
    c2 = arr.c2d
    k = sc.face_sizes[fI]
    rep = np.repeat(np.arange(len(fI)), k)
    cc = sc.face_offsets[fI][rep] + G.ragged_arange(k)
    cx = c2[cc, 0]
    om = np.lexsort((cx, rep))
    cmin = cc[om[np.r_[True, rep[om][1:] != rep[om][:-1]]]]
    cmax = cc[om[np.r_[rep[om][1:] != rep[om][:-1], True]]]
    return (np.concatenate([fI, fI]), np.concatenate([xy[first], xy[last]]),
            np.concatenate([c2[cmin], c2[cmax]]))


def _first_pass_split(verts: Vertices, v2: Vertices) -> np.ndarray:
    """For every edge split of a second build, the first build's split with the same edge and
    parameter (its index in the split table), or -1."""
    ns1, ns2 = len(verts.split_t), len(v2.split_t)
    e_all = np.concatenate([verts.split_edge, v2.split_edge])
    t_all = np.concatenate([verts.split_t, v2.split_t])
    src = np.r_[np.zeros(ns1, np.int8), np.ones(ns2, np.int8)]
    o = np.lexsort((src, t_all, e_all))  # a first-build split sorts just before its equal
    prev = np.r_[o[:1], o[:-1]]
    match = (src[prev] == 0) & (e_all[prev] == e_all[o]) & (t_all[prev] == t_all[o])
    is2 = src[o] == 1
    out = np.full(ns2, -1, dtype=np.int64)
    out[o[is2] - ns1] = np.where(match[is2], prev[is2], -1)
    return out


def _splice(arr: Arrangement, graph: Graph, verts: Vertices, cyc: Cycles, faces: np.ndarray,
            g2: Graph, v2: Vertices, cyc2: Cycles, old_id: np.ndarray):
    """The first build's arrangement with the faces ``faces`` replaced by a second build of them
    alone (g2, v2, cyc2). ``old_id``: the first build's split equal to each second-build split
    (-1 for new ones, which lie on edges of ``faces`` only). Also returns the maps of the two
    builds' vertex ids to the spliced ones (a function for the first, an array for the second)."""
    n0, ns1 = verts.n_orig, len(verts.split_t)
    new = np.flatnonzero(old_id < 0)
    nn = len(new)
    # vertex ids: original vertices stay; the first build's interior points move up by the new
    # splits; the second build's splits map to the first's or to the new ones, its interior
    # points come last
    n_in1 = len(verts.inner_face)
    split_id = old_id.copy()
    split_id[new] = ns1 + np.arange(nn)
    map2 = np.concatenate([np.arange(n0), n0 + split_id,
                           n0 + ns1 + nn + n_in1 + np.arange(len(v2.inner_face))])

    def map1(x):
        return np.where(x >= n0 + ns1, x + nn, x)

    rebuilt = np.zeros(arr.scene.n_faces, bool)
    rebuilt[faces] = True
    ke = ~rebuilt[graph.face]
    edge_id = np.cumsum(ke) - 1
    n_ke = int(ke.sum())
    gu2, gv2 = map2[g2.u], map2[g2.v]
    graph = Graph(np.concatenate([graph.face[ke], g2.face]),
                  np.concatenate([map1(graph.u[ke]), np.minimum(gu2, gv2)]),
                  np.concatenate([map1(graph.v[ke]), np.maximum(gu2, gv2)]),
                  np.concatenate([graph.constraint[ke], g2.constraint]))
    kc = ~rebuilt[cyc.cyc_face]
    cyc_id = np.cumsum(kc) - 1
    kh = kc[cyc.he_cycle]
    he_cycle = np.concatenate([cyc_id[cyc.he_cycle[kh]], cyc2.he_cycle + int(kc.sum())])
    cyc = Cycles(np.concatenate([cyc.he_face[kh], cyc2.he_face]),
                 np.concatenate([map1(cyc.he_u[kh]), map2[cyc2.he_u]]),
                 np.concatenate([map1(cyc.he_v[kh]), map2[cyc2.he_v]]),
                 np.concatenate([edge_id[cyc.he_edge[kh]], cyc2.he_edge + n_ke]),
                 he_cycle,
                 np.concatenate([cyc.cyc_face[kc], cyc2.cyc_face]),
                 np.concatenate([cyc.cyc_area[kc], cyc2.cyc_area]),
                 np.flatnonzero(np.r_[True, he_cycle[1:] != he_cycle[:-1]]))
    verts = Vertices(n0, np.concatenate([verts.split_edge, v2.split_edge[new]]),
                     np.concatenate([verts.split_t, v2.split_t[new]]),
                     np.concatenate([verts.inner_face, v2.inner_face]),
                     np.concatenate([verts.inner_xy, v2.inner_xy]))
    return graph, verts, cyc, (map1, map2)


@dataclass
class Regions:
    """Simple polygons, each inside one source face: vertex ids in CCW order (CSR)."""

    face: np.ndarray
    offsets: np.ndarray
    vids: np.ndarray
    cycle: np.ndarray  # cycle id in the arrangement (-1 for unsplit faces)


def regions_of(scene: Scene, cyc: Cycles, verts: Vertices, arr, island_faces=None) -> Regions:
    """Unsplit faces as they are, plus the positive cycles of split faces. Faces whose islands
    could not be bridged are triangulated (outline, islands as holes) by manifold3d."""
    split = np.zeros(scene.n_faces, bool)
    split[cyc.cyc_face] = True
    uf = np.flatnonzero(~split)
    k, uv = _outlines_with_splits(scene, verts, uf, scene.face_area[uf] > Tolerances(arr.eps).flat_area)
    isl = np.zeros(scene.n_faces, bool)
    if island_faces is not None and len(island_faces):
        isl[island_faces] = True
    pos = np.flatnonzero((cyc.cyc_area > 0) & ~isl[cyc.cyc_face])
    lens = np.diff(np.r_[cyc.cyc_start, len(cyc.he_u)])
    L = lens[pos]
    hi = cyc.cyc_start[pos].repeat(L) + G.ragged_arange(L)
    face = np.concatenate([uf, cyc.cyc_face[pos]])
    sizes = np.concatenate([k, L])
    offs = G.offsets_from_sizes(sizes)
    vids = np.concatenate([uv, cyc.he_u[hi]])
    cycle = np.concatenate([np.full(len(uf), -1), pos])
    if isl.any():
        tf, tv = triangulate_faces(scene, cyc, verts, arr, np.flatnonzero(isl))
        face = np.concatenate([face, tf])
        offs = np.concatenate([offs, offs[-1] + 3 * np.arange(1, len(tf) + 1)])
        vids = np.concatenate([vids, tv.ravel()])
        cycle = np.concatenate([cycle, np.full(len(tf), -1)])
    return split_pinched(Regions(face, offs, vids, cycle), scene, verts, arr)


def _outlines_with_splits(scene: Scene, verts: Vertices, faces: np.ndarray, real: np.ndarray):
    """Outlines of unsplit faces with the splits that their neighbours put on their edges, in
    order (so that the output has no T-junction between a split face and an unsplit one): the
    size of each outline and its vertex ids. Faces not ``real`` (numerically flat: their edges
    overlap, so splits would fold the outline) keep their corners only."""
    k = scene.face_sizes[faces]
    cc = scene.face_offsets[faces].repeat(k) + G.ragged_arange(k)
    so = G.lexsort2(verts.split_t, verts.split_edge)
    se = verts.split_edge[so]
    e = scene.corner_edge[cc]
    # each edge's splits in se (sorted by edge): a count and a start per scene edge, looked up
    cnt_e = np.bincount(se, minlength=len(scene.edges))
    first = (np.cumsum(cnt_e) - cnt_e)[e]
    m = cnt_e[e] * np.repeat(real, k)
    if not m.any():
        return k, scene.corner_verts[cc]
    per = 1 + m  # the corner, then the splits of its edge from this corner on
    start = np.cumsum(per) - per
    out = np.empty(int(per.sum()), dtype=np.int64)
    out[start] = scene.corner_verts[cc]
    rc = np.repeat(np.arange(len(cc)), m)
    pos = G.ragged_arange(m)
    fwd = scene.corner_edge_forward[cc][rc]
    j = np.where(fwd, first[rc] + pos, first[rc] + m[rc] - 1 - pos)
    out[start[rc] + 1 + pos] = verts.n_orig + so[j]
    sizes = np.bincount(np.repeat(np.arange(len(faces)), k), weights=per, minlength=len(faces))
    return sizes.astype(np.int64), out


def triangulate_faces(scene, cyc: Cycles, verts, arr, faces):
    """Triangles of the arrangement's regions of a few faces: every cycle but the outer one,
    nested as outlines and holes."""
    import manifold3d

    lens = np.diff(np.r_[cyc.cyc_start, len(cyc.he_u)])
    tf, tv = [], []
    for f in faces:
        cs = np.flatnonzero(cyc.cyc_face == f)
        outer = cs[np.argmin(cyc.cyc_area[cs])]
        loops, ids = [], []
        for c in cs:
            if c == outer or abs(cyc.cyc_area[c]) <= Tolerances(arr.eps).flat_area:
                continue
            h = cyc.cyc_start[c] + np.arange(lens[c])
            v = cyc.he_u[h]
            loops.append(pt_xy_of(verts, scene, np.full(len(v), f), v, arr.c2d))
            ids.append(v)
        if not loops:
            continue
        t = np.asarray(manifold3d.triangulate(loops), dtype=np.int64)
        allv = np.concatenate(ids)
        tf.append(np.full(len(t), f))
        tv.append(allv[t])
    if not tf:
        return np.zeros(0, np.int64), np.zeros((0, 3), np.int64)
    return np.concatenate(tf), np.concatenate(tv)


def split_pinched(regions: Regions, scene, verts, arr) -> Regions:
    """Cycles that touch themselves at a vertex (two shadows meeting at a point) become separate
    simple loops. Such cycles are rare, so the loop below runs over them only."""
    n = np.diff(regions.offsets)
    rid = np.repeat(np.arange(len(n)), n)
    key = rid * np.int64(verts.n + 1) + regions.vids
    ks = np.sort(key)
    dup_r = np.unique(ks[1:][ks[1:] == ks[:-1]] // np.int64(verts.n + 1))
    if dup_r.size == 0:
        return regions
    faces, loops, cycles = [], [], []
    for r in dup_r:
        seq = regions.vids[regions.offsets[r] : regions.offsets[r + 1]].tolist()
        stack, pos = [], {}
        out = []
        for v in seq:
            if v in pos:
                k = pos[v]
                out.append(stack[k:])
                for w in stack[k + 1 :]:
                    pos.pop(w, None)
                stack = stack[: k + 1]
            else:
                pos[v] = len(stack)
                stack.append(v)
        out.append(stack)
        f = int(regions.face[r])
        good, areas, xys = [], [], []
        for lp in out:
            if len(lp) < 3:
                continue
            xy = pt_xy_of(verts, scene, np.full(len(lp), f), np.asarray(lp), arr.c2d)
            a = 0.5 * np.sum(U.cross2(xy, np.roll(xy, -1, axis=0)))
            if abs(a) <= arr.eps**2:
                continue
            good.append(lp)
            areas.append(a)
            xys.append(xy)
        if not good:  # no loop with area (a degenerate face): it stays as it was
            good, areas = [seq], [0.0]
        if any(a < 0 for a in areas):
            # a hole touching the outline at a vertex: triangulate outline and holes together
            import manifold3d

            tris = np.asarray(manifold3d.triangulate(xys), dtype=np.int64)
            allv = np.concatenate([np.asarray(lp, dtype=np.int64) for lp in good])
            for t in tris:
                faces.append(f)
                loops.append(allv[t].tolist())
                cycles.append(int(regions.cycle[r]))
            continue
        for lp in good:
            faces.append(f)
            loops.append(lp)
            cycles.append(int(regions.cycle[r]))
    keep = np.setdiff1d(np.arange(len(n)), dup_r)
    L = n[keep]
    v_keep = regions.vids[regions.offsets[keep].repeat(L) + G.ragged_arange(L)]
    face = np.concatenate([regions.face[keep], np.asarray(faces, dtype=np.int64)])
    sizes = np.concatenate([L, np.array([len(x) for x in loops], dtype=np.int64)])
    offs = G.offsets_from_sizes(sizes)
    vids = np.concatenate([v_keep] + [np.asarray(x, dtype=np.int64) for x in loops])
    cycle = np.concatenate([regions.cycle[keep], np.asarray(cycles, dtype=np.int64)])
    return Regions(face, offs, vids, cycle)


def region_xy(scene, regions: Regions, verts, arr):
    """Each region's corner: its face, and its point in the face's frame. A region that is its
    whole face (the face's corners, in order) reads the face's own corner points."""
    n = np.diff(regions.offsets)
    rf = np.repeat(regions.face, n)
    cand = np.flatnonzero(n == scene.face_sizes[regions.face])
    pos, k = G.csr_gather(regions.offsets, cand)
    fc, _ = G.csr_gather(scene.face_offsets, regions.face[cand])
    same = regions.vids[pos] == scene.corner_verts[fc]
    whole = np.repeat(np.bincount(np.repeat(np.arange(len(cand)), k), weights=~same,
                                  minlength=len(cand)) == 0, k)
    xy = np.empty((len(rf), 2))
    xy[pos[whole]] = arr.c2d[fc[whole]]
    rest = np.ones(len(rf), bool)
    rest[pos[whole]] = False
    ri = np.flatnonzero(rest)
    xy[ri] = pt_xy_of(verts, scene, rf[ri], regions.vids[ri], arr.c2d)
    return rf, xy


def merge_equal(arr: Arrangement, graph: Graph, verts, cyc: Cycles, regions: Regions, lit_r):
    """Drop constraint edges between pieces of equal state, re-trace, keep faces that stay simple.
    ``lit_r``: a flag per region, or a row of flags per region (one per light: pieces merge
    where every flag agrees)."""
    if lit_r.ndim == 2:
        rows, label = G.unique_rows(lit_r)
        regions, label = merge_equal(arr, graph, verts, cyc, regions, label)
        return regions, rows[label]
    sc = arr.scene
    split_reg = regions.cycle >= 0
    if not split_reg.any():
        return regions, lit_r
    state = np.full(len(cyc.cyc_area), -1)
    state[regions.cycle[split_reg]] = lit_r[split_reg].astype(int)
    he_state = state[cyc.he_cycle]
    ne = len(graph.face)
    s_a = np.full(ne, -2)
    s_b = np.full(ne, -2)
    # the two half-edges of each edge: assign first and second sides
    o = np.argsort(cyc.he_edge, kind="stable")
    he_e = cyc.he_edge[o]
    first = np.r_[True, he_e[1:] != he_e[:-1]]
    s_a[he_e[first]] = he_state[o][first]
    s_b[he_e[~first]] = he_state[o][~first]
    drop = graph.constraint & (s_a == s_b) & (s_a >= 0)
    # only the faces that lose an edge are traced again (the others keep their pieces)
    if not drop.any():
        return Regions(regions.face, regions.offsets, regions.vids, np.full(len(regions.face), -1)), lit_r
    has_drop = np.zeros(sc.n_faces, bool)
    has_drop[graph.face[drop]] = True
    ke = has_drop[graph.face] & ~drop
    g2 = Graph(graph.face[ke], graph.u[ke], graph.v[ke], graph.constraint[ke])
    cyc2 = arr.cycles(g2, verts)
    # faces that stay simple: one outer cycle, no repeated vertex in a positive cycle
    neg = cyc2.cyc_area < -Tolerances(arr.eps).flat_area
    nneg = np.where(has_drop, np.bincount(cyc2.cyc_face[neg], minlength=sc.n_faces), 2)
    posc = cyc2.cyc_area > 0
    he_pos = posc[cyc2.he_cycle]
    key = np.stack([cyc2.he_cycle[he_pos], cyc2.he_u[he_pos]], axis=1)
    dup = np.zeros(sc.n_faces, bool)
    if len(key):
        ks = key[np.lexsort((key[:, 1], key[:, 0]))]
        d = G.row_all(ks[1:] == ks[:-1])
        dup[cyc2.cyc_face[ks[1:][d, 0]]] = True
    ok_face = (nneg <= 1) & ~dup
    # a pinched cycle's pieces (split_pinched) are classified one by one; where they disagree,
    # the cycle has no one state, and its face keeps its pieces
    sv = lit_r[split_reg].astype(int)
    hi = np.full(len(cyc.cyc_area), -1)
    lo = np.full(len(cyc.cyc_area), np.iinfo(np.int64).max)
    np.maximum.at(hi, regions.cycle[split_reg], sv)
    np.minimum.at(lo, regions.cycle[split_reg], sv)
    ok_face[cyc.cyc_face[(hi >= 0) & (lo != hi)]] = False
    # states of merged cycles: any of their half-edges' original left state
    st2 = np.full(len(cyc2.cyc_area), -1)
    # map new half-edges to old ones through (face, u, v) keys
    nv = verts.n + 1
    k_all = G.pack_keys(np.r_[cyc.he_face, cyc2.he_face], np.r_[cyc.he_u, cyc2.he_u],
                        np.r_[cyc.he_v, cyc2.he_v], bounds=(sc.n_faces, nv, nv))
    k_old, k_new = k_all[: len(cyc.he_u)], k_all[len(cyc.he_u) :]
    so = np.argsort(k_old)
    idx = so[np.clip(np.searchsorted(k_old[so], k_new), 0, len(so) - 1)]
    st_he = np.where(k_old[idx] == k_new, he_state[idx], -1)
    np.maximum.at(st2, cyc2.he_cycle, st_he)
    good_cyc = posc & ok_face[cyc2.cyc_face] & (st2 >= 0)
    # faces where every positive cycle got a state
    badc = posc & (st2 < 0)
    ok_face[cyc2.cyc_face[badc]] = False
    good_cyc = posc & ok_face[cyc2.cyc_face]
    keep_old = ~(split_reg & ok_face[regions.face])
    # rebuild regions: old ones that stay, plus merged cycles of good faces
    lens_old = np.diff(regions.offsets)
    ko = np.flatnonzero(keep_old)
    L1 = lens_old[ko]
    vid1 = regions.vids[regions.offsets[ko].repeat(L1) + G.ragged_arange(L1)]
    gc = np.flatnonzero(good_cyc)
    lens2 = np.diff(np.r_[cyc2.cyc_start, len(cyc2.he_u)])
    L2 = lens2[gc]
    vid2 = cyc2.he_u[cyc2.cyc_start[gc].repeat(L2) + G.ragged_arange(L2)]
    face = np.concatenate([regions.face[ko], cyc2.cyc_face[gc]])
    sizes = np.concatenate([L1, L2])
    offs = G.offsets_from_sizes(sizes)
    st_new = st2[gc] == 1 if lit_r.dtype == bool else st2[gc]
    lit = np.concatenate([lit_r[ko], st_new])
    return Regions(face, offs, np.concatenate([vid1, vid2]), np.full(len(face), -1)), lit


def region_areas(scene: Scene, regions: Regions, verts, arr) -> np.ndarray:
    """Unsigned 2-D area of every region (shoelace in its face's frame)."""
    _, xy = region_xy(scene, regions, verts, arr)
    n = np.diff(regions.offsets)
    ridx = np.repeat(np.arange(len(n)), n)
    nxt = G.next_in_rows(regions.offsets)
    return 0.5 * np.abs(np.bincount(ridx, weights=U.cross2(xy, xy[nxt]), minlength=len(n)))


def drop_repeats(regions: Regions, lit_r, scene, verts, arr, areas=None):
    """Output polygons never repeat a vertex in a row (triangulating a loop that touches itself
    can make a zero-area triangle (v, v, w)); pieces left with fewer than 3 corners or with no
    area (a triangle of three points in line) are dropped, unless they are all their face has (a
    degenerate input face passes through unchanged). ``areas``: the pieces' areas, if known."""
    n = np.diff(regions.offsets)
    rid = np.repeat(np.arange(len(n)), n)
    rep = regions.vids == regions.vids[G.next_in_rows(regions.offsets)]
    if areas is None:
        areas = region_areas(scene, regions, verts, arr)
    flat = areas <= Tolerances(arr.eps).flat_area
    if not (rep.any() or flat.any()):
        return regions, lit_r
    n2 = n - np.bincount(rid[rep], minlength=len(n))
    whole = (n2 < 3) | flat  # nothing left: keep the piece only if it is its face's only one
    per_face = np.bincount(regions.face[~whole], minlength=scene.n_faces)
    keep_r = ~whole | ((per_face[regions.face] == 0) & _first_of_face(regions.face))
    keep_c = keep_r[rid] & (~rep | (n2 < 3)[rid])
    sizes = np.bincount(rid[keep_c], minlength=len(n))[keep_r]
    offs = G.offsets_from_sizes(sizes)
    return Regions(regions.face[keep_r], offs, regions.vids[keep_c], regions.cycle[keep_r]), lit_r[keep_r]


def _first_of_face(face):
    """True for the first region of each face (in region order)."""
    o = np.argsort(face, kind="stable")
    first = np.zeros(len(face), bool)
    first[o[G.group_starts(face[o])]] = True
    return first
