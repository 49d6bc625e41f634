"""The job shared by the operator, the CLI command and the headless script: read the scene, run
robust_skeleton once for all objects, write the results. Nothing is changed before the core has
succeeded, so an error leaves the scene as it was."""

from __future__ import annotations

import hashlib
import threading
import time
from dataclasses import dataclass

import bpy
import numpy as np

from ..robust_skeleton import Scene, compute_shadows
from ..robust_skeleton.lights import LIGHTS
from .adapter import JobError, check_items, concat, read_scene, wire_object, write_results

COLLECTION = "Exact Shadows"


@dataclass
class Options:
    light: str = ""
    eps: float = 0.0
    targets: str = "VISIBLE"
    output: str = "NEW"
    lit_attribute: str = "shadow_lit"
    facing_attribute: str = "shadow_facing"
    boundary_attribute: str = "shadow_boundary"
    show_skeleton: bool = False


@dataclass
class Summary:
    light: str
    faces_in: int  # faces of the target objects, as read
    faces_out: int  # their pieces after the split
    objects: int
    lit_area: float
    total_area: float
    seconds: float
    lit_attribute: str
    stats: dict

    def text(self) -> str:
        pct = 100.0 * self.lit_area / self.total_area if self.total_area > 0 else 0.0
        return (
            f"Exact shadows from '{self.light}': {self.objects} objects, {self.faces_in} faces split "
            f"into {self.faces_out}, lit {pct:.1f} % ({self.lit_area:.3f} m2 of "
            f"{self.total_area:.3f} m2), {self.seconds:.2f} s; attribute '{self.lit_attribute}'"
        )


def find_light(context, name: str):
    """The light object: by name, else the active object if it is a light, else the only one."""
    scene = context.scene
    if name:
        ob = scene.objects.get(name)
        if ob is None:
            raise JobError(f"No object named '{name}' in scene '{scene.name}'")
        if ob.type != "LIGHT":
            raise JobError(f"Object '{name}' is a {ob.type.lower()}, not a light")
    else:
        ob = context.view_layer.objects.active
        if ob is None or ob.type != "LIGHT":
            lights = [o for o in scene.objects if o.type == "LIGHT"]
            usable = [o for o in lights if o.data.type in LIGHTS]
            if len(usable) == 1 or (len(lights) == 1):
                ob = (usable or lights)[0]
            elif not lights:
                raise JobError("No light: add a sun or a point lamp, or name one")
            else:
                names = ", ".join(sorted(o.name for o in (usable or lights)))
                raise JobError(f"Several lights ({names}): make one active or name it")
    kind = ob.data.type
    if kind not in LIGHTS:
        supported = " and ".join(f"{c.label}s" for c in LIGHTS.values())
        raise JobError(
            f"Light '{ob.name}' is a{'n' if kind[0] in 'AEIOU' else ''} {kind.lower()} lamp: only "
            f"{supported} are supported ({kind.lower()} lamps are not supported yet)"
        )
    return ob, LIGHTS[kind].from_matrix(np.array(ob.matrix_world, dtype=np.float64))


def _unique_name(existing, base: str, light_name: str) -> str:
    if base not in existing:
        return base
    name = f"{base}_{light_name}"
    i = 1
    while name in existing:
        name = f"{base}_{light_name}.{i:03d}"
        i += 1
    return name


@dataclass
class Prepared:
    """Everything read from the scene before the core runs (main thread only)."""

    opts: Options
    light_ob: object
    light: object
    used: list
    V: object
    off: object
    cv: object
    vo: object
    fo: object
    co: object
    t0: float


def prepare(context, opts: Options, progress=print) -> Prepared:
    """Find the light, read and check the scene. Changes nothing."""
    t0 = time.perf_counter()
    light_ob, light = find_light(context, opts.light)
    check_options(opts)
    progress(f"light '{light_ob.name}': {light}")
    return Prepared(opts, light_ob, light, *read_checked(context, opts, progress), t0)


def check_options(opts) -> None:
    """The settings every job shares: eps, targets and output."""
    if opts.eps < 0:
        raise JobError(f"eps must be positive or 0 (automatic), got {opts.eps}")
    if opts.targets not in {"VISIBLE", "SELECTED", "ALL"} or opts.output not in {"NEW", "REPLACE"}:
        raise JobError(f"unknown targets '{opts.targets}' or output '{opts.output}'")


def read_checked(context, opts, progress=print):
    """Read the scene for ``opts.targets`` and check it (and REPLACE's mesh-only rule): the
    concatenated arrays of :func:`concat`. Changes nothing."""
    items = read_scene(context, opts.targets, progress)
    check_items(items)
    if opts.output == "REPLACE":
        bad = [it.source.name for it in items if it.target and it.source.type != "MESH"]
        if bad:
            raise JobError(
                f"REPLACE works on mesh objects only; '{bad[0]}' is not a mesh (use output NEW)"
            )
    return concat(items)


_LAST_SCENE: list = []  # [(key, Scene)]: the scene of the last run
_LAST_LOCK = threading.Lock()


def scene_of(V: np.ndarray, off: np.ndarray, cv: np.ndarray) -> Scene:
    """The core's Scene of these arrays, the last run's when they are the same (by content):
    its light-independent work (welding, topology, Embree's BVH, the intersections) is then
    done already, so moving the light and running again skips it. One scene is kept, until
    other geometry is read or another file is opened (:func:`forget_scene`)."""
    h = hashlib.blake2b(digest_size=20)
    for a in (V, off, cv):
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.view(np.uint8).reshape(-1))
    key = h.digest()
    with _LAST_LOCK:
        if _LAST_SCENE and _LAST_SCENE[0][0] == key:
            return _LAST_SCENE[0][1]
    scene = Scene(V, off, cv)
    with _LAST_LOCK:
        _LAST_SCENE[:] = [(key, scene)]
    return scene


def forget_scene(*_args) -> None:
    """Drop the kept scene (its memory), e.g. when another file is opened."""
    with _LAST_LOCK:
        _LAST_SCENE.clear()


def compute(prep: Prepared, progress=print, core_progress=None):
    """Run the core (no bpy: safe in a worker thread). ``core_progress`` may raise Cancelled."""
    try:
        scene = scene_of(prep.V, prep.off, prep.cv)
        progress(f"computing: {scene.n_faces} faces")
        eps = prep.opts.eps if prep.opts.eps > 0 else None
        res = compute_shadows(scene, prep.light, eps=eps, progress=core_progress)
    except ValueError as e:
        raise JobError(_locate(str(e), prep.used, prep.vo, prep.fo)) from e
    progress(
        f"skeleton: {res.stats['silhouette_edges']} silhouette edges, {res.stats['nodes']} nodes, "
        f"{res.stats['arcs']} arcs; {res.n_faces} faces out"
    )
    return res


def finish(context, prep: Prepared, res, progress=print) -> Summary:
    """Write the results into the scene (main thread)."""
    opts, used, fo = prep.opts, prep.used, prep.fo
    light_ob = prep.light_ob
    # attribute names: a second run keeps the first run's attributes (two lights, two names)
    existing = set()
    for it in used:
        existing |= set(it.attrs)
    names = dict(
        lit_name=_unique_name(existing, opts.lit_attribute, light_ob.name),
        facing_name=_unique_name(existing, opts.facing_attribute, light_ob.name),
        boundary_name=_unique_name(existing, opts.boundary_attribute, light_ob.name),
        scene_corner_verts=prep.cv,
    )
    meshes = write_results(res, used, prep.vo, fo, prep.co, names)
    coll, _ = place_results(context, meshes, opts.output)
    if opts.show_skeleton:
        _skeleton_object(context, res, light_ob, coll)
    A = res.face_areas()
    tgt_faces = np.zeros(res.n_faces, bool)
    for k, it in enumerate(used):
        if it.target:
            tgt_faces |= (res.source_face >= fo[k]) & (res.source_face < fo[k + 1])
    summary = Summary(
        light_ob.name, int(sum(fo[k + 1] - fo[k] for k, it in enumerate(used) if it.target)),
        int(tgt_faces.sum()), len(meshes),
        float(A[tgt_faces & res.lit].sum()), float(A[tgt_faces].sum()),
        time.perf_counter() - prep.t0, names["lit_name"], res.stats,
    )
    progress(summary.text())
    return summary


def place_results(context, meshes, output: str):
    """Put the new meshes in the scene: as new objects in the 'Exact Shadows' collection (the
    sources hidden), or as the sources' new data (the old data kept, renamed). Returns the
    collection (None for REPLACE) and the objects holding the results."""
    coll = None
    if output == "NEW":
        coll = bpy.data.collections.get(COLLECTION)
        if coll is None:
            coll = bpy.data.collections.new(COLLECTION)
        if coll.name not in context.scene.collection.children:
            context.scene.collection.children.link(coll)
    obs = []
    for src, me, _ in meshes:
        if output == "NEW":
            ob = bpy.data.objects.new(me.name, me)
            ob.matrix_world = src.matrix_world.copy()
            coll.objects.link(ob)
            ob["exact_shadows_source"] = src.name
            src.hide_set(True)
            src.hide_render = True
            obs.append(ob)
        else:
            old = src.data
            src.modifiers.clear()  # baked into the new geometry
            src.data = me
            name = old.name
            old.name = f"{name}.before_shadows"  # kept (and restored by undo)
            me.name = name
            obs.append(src)
    return coll, obs


def run_job(context, opts: Options, progress=print) -> Summary:
    """Compute exact shadows for the scene in ``context`` and write the results."""
    prep = prepare(context, opts, progress)
    res = compute(prep, progress)
    return finish(context, prep, res, progress)


def _locate(msg: str, used, vo, fo) -> str:
    """Turn a core error about scene vertex / face i into one about an object."""
    import re

    m = re.match(r"(vertex|face) (\d+)(.*)", msg)
    if not m:
        return msg
    kind, i, rest = m.group(1), int(m.group(2)), m.group(3)
    tab = vo if kind == "vertex" else fo
    k = int(np.searchsorted(tab, i, side="right") - 1)
    return f"Object '{used[k].source.name}': {kind} {i - tab[k]}{rest}"


def _skeleton_object(context, res, light_ob, coll):
    """The skeleton's nodes and arcs as a wire object: arcs along silhouettes, and their cuts by
    the end blockers (the shadow boundaries)."""
    V, E = res.skeleton.wire()
    return wire_object(context, f"{light_ob.name}_skeleton", V, E, coll)
