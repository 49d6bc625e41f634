"""The bpy <-> numpy adapter: read the evaluated scene into one robust_skeleton.Scene, write the
split faces back as meshes with attributes. All bulk data moves through foreach_get/foreach_set."""

from __future__ import annotations

from dataclasses import dataclass, field

import bpy
import numpy as np

from ..robust_skeleton import grouping as G

GEOMETRY_TYPES = {"MESH", "CURVE", "FONT", "SURFACE", "META", "CURVES"}

# attribute data types -> (foreach property, components, numpy dtype)
_ATTR = {
    "FLOAT": ("value", 1, np.float32),
    "INT": ("value", 1, np.int32),
    "INT8": ("value", 1, np.int8),
    "BOOLEAN": ("value", 1, bool),
    "FLOAT_VECTOR": ("vector", 3, np.float32),
    "FLOAT2": ("vector", 2, np.float32),
    "INT32_2D": ("value", 2, np.int32),
    "FLOAT_COLOR": ("color", 4, np.float32),
    "BYTE_COLOR": ("color", 4, np.float32),
    "QUATERNION": ("value", 4, np.float32),
}
_FLOATS = {"FLOAT", "FLOAT_VECTOR", "FLOAT2", "FLOAT_COLOR", "BYTE_COLOR", "QUATERNION"}
_SKIP = {"position", ".edge_verts", ".corner_vert", ".corner_edge"}


class JobError(Exception):
    """A user-facing problem: what is wrong and where."""


@dataclass
class Item:
    """One evaluated mesh (an object or an instance), in world space."""

    source: object  # the original bpy object the result belongs to (the instancer for instances)
    vertices: np.ndarray  # world space, float64
    face_offsets: np.ndarray
    corner_verts: np.ndarray
    edges: np.ndarray
    attrs: dict = field(default_factory=dict)  # name -> (domain, data_type, values)
    materials: list = field(default_factory=list)
    target: bool = True


def _get(coll, prop, n, comps, dtype):
    a = np.empty(n * comps, dtype=dtype)
    if n:
        coll.foreach_get(prop, a)
    return a.reshape(n, comps) if comps > 1 else a


def _read_mesh(me, M: np.ndarray) -> tuple:
    nv, nf, nc, ne = len(me.vertices), len(me.polygons), len(me.loops), len(me.edges)
    co = _get(me.vertices, "co", nv, 3, np.float32).astype(np.float64)
    V = co @ M[:3, :3].T + M[:3, 3]
    ls = _get(me.polygons, "loop_start", nf, 1, np.int32).astype(np.int64)
    off = np.r_[ls, nc].astype(np.int64) if nf else np.zeros(1, np.int64)
    cv = _get(me.loops, "vertex_index", nc, 1, np.int32).astype(np.int64)
    E = _get(me.edges, "vertices", ne, 2, np.int32).astype(np.int64)
    attrs = {}
    for a in me.attributes:
        if a.name in _SKIP or a.name.startswith(".") or a.data_type not in _ATTR:
            continue
        if a.domain not in {"POINT", "EDGE", "FACE", "CORNER"}:
            continue
        prop, comps, dt = _ATTR[a.data_type]
        n = {"POINT": nv, "EDGE": ne, "FACE": nf, "CORNER": nc}[a.domain]
        attrs[a.name] = (a.domain, a.data_type, _get(a.data, prop, n, comps, dt))
    return V, off, cv, E, attrs


def _visible(ob, view_layer) -> bool:
    return ob.visible_get(view_layer=view_layer) and not ob.hide_viewport


def read_scene(context, targets: str = "VISIBLE", progress=print) -> list[Item]:
    """Every visible geometry object as the depsgraph evaluates it (modifiers, constraints,
    parenting, instances realised), in world space. ``targets`` picks which get split."""
    dg = context.evaluated_depsgraph_get()
    vl = context.view_layer
    items: list[Item] = []
    # curves, text and metaballs also show their evaluated mesh as an instance of themselves:
    # read that instance, not the object a second time
    self_instanced = {
        inst.parent.original.name
        for inst in dg.object_instances
        if inst.is_instance and inst.parent and inst.parent.original.name == inst.object.original.name
    }
    for inst in dg.object_instances:
        ob = inst.object
        if ob.type not in GEOMETRY_TYPES:
            continue
        if not inst.is_instance and ob.type != "MESH" and ob.original.name in self_instanced:
            continue
        src = inst.parent.original if inst.is_instance and inst.parent else ob.original
        if not _visible(src, vl):
            continue
        M = np.array(inst.matrix_world, dtype=np.float64)
        try:
            me = ob.to_mesh()
        except RuntimeError:
            continue
        if me is None:
            continue
        try:
            V, off, cv, E, attrs = _read_mesh(me, M)
            # evaluated meshes hold evaluated copies of materials: keep the originals
            mats = [m.original if m is not None else None for m in me.materials]
        finally:
            ob.to_mesh_clear()
        if targets == "SELECTED":
            tgt = src.select_get(view_layer=vl)
        else:
            tgt = True
        items.append(Item(src, V, off, cv, E, attrs, mats, tgt))
    if targets == "ALL":
        for it in items:
            it.target = True
    progress(f"read {len(items)} meshes, {sum(len(i.face_offsets) - 1 for i in items)} faces")
    return items


def check_items(items: list[Item]) -> None:
    """Clear errors before any change: no targets, NaN vertices, empty meshes."""
    if not any(it.target for it in items):
        raise JobError("No mesh targets: no visible mesh, curve or text object to receive shadows")
    faces_of: dict = {}
    for it in items:
        if it.target:
            faces_of[it.source.name] = faces_of.get(it.source.name, 0) + len(it.face_offsets) - 1
    for name, nf in faces_of.items():
        if nf == 0:  # an instancer whose own mesh is empty still has its instances' faces
            raise JobError(f"Object '{name}' has an empty mesh (no faces)")
    for it in sorted(items, key=lambda i: not i.target):  # targets first
        bad = ~np.isfinite(it.vertices).all(axis=1)
        if bad.any():
            role = "" if it.target else " (a shadow caster)"
            raise JobError(
                f"Object '{it.source.name}'{role}: vertex {int(np.flatnonzero(bad)[0])} has a NaN or "
                "infinite coordinate"
            )


def concat(items: list[Item]):
    """One scene: concatenated arrays plus per-item vertex / face / corner offsets."""
    use = [it for it in items if len(it.face_offsets) > 1]
    vo = np.cumsum([0] + [len(it.vertices) for it in use])
    fo = np.cumsum([0] + [len(it.face_offsets) - 1 for it in use])
    co = np.cumsum([0] + [len(it.corner_verts) for it in use])
    V = np.concatenate([it.vertices for it in use])
    off = np.concatenate([it.face_offsets[:-1] + co[k] for k, it in enumerate(use)] + [co[-1:]])
    cv = np.concatenate([it.corner_verts + vo[k] for k, it in enumerate(use)])
    return use, V, off, cv, vo, fo, co


# ----------------------------------------------------------------- writing
def _set_attr(me, name, domain, dtype, values):
    prop, comps, dt = _ATTR[dtype]
    if name in me.attributes:
        me.attributes.remove(me.attributes[name])
    a = me.attributes.new(name, dtype, domain)
    a.data.foreach_set(prop, np.ascontiguousarray(values, dtype=dt).ravel())
    return a


def build_mesh(name: str, V_local, off, cv) -> bpy.types.Mesh:
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(V_local))
    me.vertices.foreach_set("co", V_local.astype(np.float32).ravel())
    me.loops.add(len(cv))
    me.loops.foreach_set("vertex_index", cv.astype(np.int32))
    me.polygons.add(len(off) - 1)
    me.polygons.foreach_set("loop_start", off[:-1].astype(np.int32))
    me.update(calc_edges=True)
    return me


def write_results(res, items_used, vo, fo, co, opts) -> list:
    """One new mesh per source object holding its split faces, with every attribute carried.
    ``opts``: the attribute names (lit_name, facing_name: skipped when lit_name is None;
    boundary_name), ``face_attrs`` (name, data type, value per output face) to add, and the
    scene's corner vertices."""
    from collections import OrderedDict

    groups: OrderedDict = OrderedDict()
    for k, it in enumerate(items_used):
        if it.target:
            groups.setdefault(it.source, []).append(k)
    # output vertex kind from the corner weights: 1 weight = input vertex, 2 = on an input edge
    w = res.corner_weights
    nw = np.diff(w.offsets)
    first_c = w.corners[w.offsets[:-1]]
    sec_c = w.corners[np.minimum(w.offsets[:-1] + 1, len(w.corners) - 1)]
    in_cv = opts["scene_corner_verts"]
    face_item = np.searchsorted(fo, res.source_face, side="right") - 1
    corner_item = np.repeat(face_item, np.diff(res.face_offsets))
    # per output vertex: one corner that references it
    vcorner = np.full(len(res.vertices), -1, dtype=np.int64)
    vcorner[res.corner_verts] = np.arange(len(res.corner_verts))
    out = []
    for src, ks in groups.items():
        fmask = np.isin(face_item, ks)
        faces = np.flatnonzero(fmask)
        oc, sizes = G.csr_gather(res.face_offsets, faces)  # output corners used
        offs = G.offsets_from_sizes(sizes)
        used_v, cv_local = np.unique(res.corner_verts[oc], return_inverse=True)
        Mw = np.array(src.matrix_world, dtype=np.float64)
        Minv = np.linalg.inv(Mw)
        Vw = res.vertices[used_v]
        Vl = Vw @ Minv[:3, :3].T + Minv[:3, 3]
        me = build_mesh(f"{src.name}_shadows", Vl, offs, cv_local.ravel())
        # --- materials: union of the items' materials, indices remapped
        mats = []
        for k in ks:
            for m in items_used[k].materials:
                if m not in mats:
                    mats.append(m)
        for m in mats:
            me.materials.append(m)
        src_face = res.source_face[faces]
        fitem = face_item[faces]
        citem = corner_item[oc]
        # --- attributes (union over the group's items)
        names = OrderedDict()
        for k in ks:
            for n, (dom, dt, _) in items_used[k].attrs.items():
                names.setdefault(n, (dom, dt))
        for n, (dom, dt) in names.items():
            prop, comps, npdt = _ATTR[dt]
            if dom == "FACE":
                vals = np.zeros((len(faces), comps) if comps > 1 else len(faces), dtype=npdt)
                for k in ks:
                    a = items_used[k].attrs.get(n)
                    if a is None or a[0] != dom:
                        continue
                    sel = fitem == k
                    v = a[2][src_face[sel] - fo[k]]
                    if n == "material_index":
                        remap = np.array([mats.index(m) for m in items_used[k].materials] or [0])
                        v = remap[np.clip(v, 0, len(remap) - 1)]
                    vals[sel] = v
                _set_attr(me, n, dom, dt, vals)
            elif dom in ("CORNER", "POINT"):
                vdt = np.float64 if dt in _FLOATS else npdt
                vals = np.zeros((len(oc), comps) if comps > 1 else len(oc), dtype=vdt)
                for k in ks:
                    a = items_used[k].attrs.get(n)
                    if a is None or a[0] != dom:
                        continue
                    sel = np.flatnonzero(citem == k)
                    data = a[2]
                    if dom == "POINT":
                        # per input corner of this item: the value at its vertex
                        per_corner = data[in_cv[co[k]:co[k + 1]] - vo[k]]
                    else:
                        per_corner = data
                    vals[sel] = _interp(w, oc[sel], per_corner, co[k], dt in _FLOATS)
                if dom == "CORNER":
                    _set_attr(me, n, dom, dt, vals)
                else:
                    pv = np.zeros((len(used_v), comps) if comps > 1 else len(used_v), dtype=vals.dtype)
                    pv[cv_local.ravel()] = vals
                    _set_attr(me, n, dom, dt, pv)
            elif dom == "EDGE":
                _edge_attr(me, n, dt, ks, items_used, res, used_v, nw, first_c, sec_c, vcorner,
                           in_cv, vo)
        # --- shadow attributes (a sun study writes its own face attributes instead)
        if opts.get("lit_name"):
            _set_attr(me, opts["lit_name"], "FACE", "BOOLEAN", res.lit[faces])
            _set_attr(me, opts["facing_name"], "FACE", "BOOLEAN", res.facing[faces])
        for name, dtype, values in opts.get("face_attrs", ()):
            _set_attr(me, name, "FACE", dtype, values[faces])
        be = res.boundary_edges
        loc = np.full(len(res.vertices), -1, dtype=np.int64)
        loc[used_v] = np.arange(len(used_v))
        MEv = _get(me.edges, "vertices", len(me.edges), 2, np.int32).astype(np.int64)
        bl = loc[be]
        bl = bl[(bl >= 0).all(1)]
        kb = np.sort(bl, axis=1) @ [len(used_v) + 1, 1] if len(bl) else np.zeros(0, np.int64)
        ke = np.sort(MEv, axis=1) @ [len(used_v) + 1, 1] if len(MEv) else np.zeros(0, np.int64)
        _set_attr(me, opts["boundary_name"], "EDGE", "BOOLEAN", np.isin(ke, kb))
        me.update()
        out.append((src, me, Mw))
    return out


def _interp(w, out_corners, per_corner, c0, is_float):
    """Values at output corners from values at the source face's input corners."""
    idx, cnt = G.csr_gather(w.offsets, out_corners)
    src = w.corners[idx] - c0
    ww = w.weights[idx]
    if is_float:
        v = per_corner[src].astype(np.float64)
        ww = ww.reshape((-1,) + (1,) * (v.ndim - 1))
        grp = np.repeat(np.arange(len(out_corners)), cnt)
        outv = np.zeros((len(out_corners),) + v.shape[1:])
        np.add.at(outv, grp, v * ww)
        return outv
    # integers and booleans: the value of the heaviest corner
    grp = np.repeat(np.arange(len(out_corners)), cnt)
    o = np.lexsort((-ww, grp))
    firsts = o[np.r_[True, grp[o][1:] != grp[o][:-1]]]
    return per_corner[src[firsts]]


def _edge_attr(me, name, dt, ks, items_used, res, used_v, nw, first_c, sec_c, vcorner, in_cv, vo):
    """Edge attributes stay on the parts of original edges; new edges get the default."""
    prop, comps, npdt = _ATTR[dt]
    MEv = _get(me.edges, "vertices", len(me.edges), 2, np.int32).astype(np.int64)
    vals = np.zeros((len(MEv), comps) if comps > 1 else len(MEv), dtype=npdt)
    # support of each used output vertex: (a, b) scene vertex ids, b = -1 for an input vertex
    c = vcorner[used_v]
    k = nw[c]
    a = in_cv[first_c[c]]
    b = np.where(k == 2, in_cv[sec_c[c]], -1)
    a = np.where(k <= 2, a, -2)
    pa, pb = MEv[:, 0], MEv[:, 1]
    A1, B1, A2, B2 = a[pa], b[pa], a[pb], b[pb]
    # the input edge (u, v) the output edge may lie on
    u = A1.copy()
    v = np.where(B1 >= 0, B1, np.where(B2 >= 0, np.where(A2 == A1, B2, A2), A2))
    u = np.where((B1 < 0) & (B2 >= 0) & (A1 != A2) & (A1 != B2), -3, u)

    def within(A, B):
        return ((A == u) | (A == v)) & ((B < 0) | (B == u) | (B == v))

    ok = (A1 >= 0) & (A2 >= 0) & (u >= 0) & (u != v) & within(A1, B1) & within(A2, B2)
    for kk in ks:
        it = items_used[kk]
        at = it.attrs.get(name)
        if at is None or at[0] != "EDGE":
            continue
        E = it.edges + vo[kk]
        NV = np.int64(vo[-1] + 1)
        ek = np.minimum(E[:, 0], E[:, 1]) * NV + np.maximum(E[:, 0], E[:, 1])
        o = np.argsort(ek)
        q = np.minimum(u, v) * NV + np.maximum(u, v)
        i = np.clip(np.searchsorted(ek[o], q), 0, len(o) - 1)
        hit = ok & (ek[o][i] == q)
        vals[hit] = at[2][o[i[hit]]]
    _set_attr(me, name, "EDGE", dt, vals)


def wire_object(context, name: str, V: np.ndarray, E: np.ndarray, coll=None):
    """A new wire-display object of vertices V (n,3) and edges E (m,2), linked to ``coll``."""
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(V))
    me.vertices.foreach_set("co", np.asarray(V, np.float32).ravel())
    me.edges.add(len(E))
    me.edges.foreach_set("vertices", np.asarray(E, np.int32).ravel())
    me.update()
    ob = bpy.data.objects.new(me.name, me)
    ob.display_type = "WIRE"
    (coll or context.scene.collection).objects.link(ob)
    return ob
