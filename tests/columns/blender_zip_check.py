"""Install a built zip into this Python's bpy and use it: python blender_zip_check.py ZIP WORKDIR.

Run by tests/test_matrix.py with each column's Python (bpy 5.0.1 / 5.2.x): installs the zip the
way a user does, runs the operator for a sun and then a lamp on its results, checks both against
the oracle, checks that embreex and manifold3d were imported from the zip's own wheels, runs the
registered CLI command, and prints one JSON line of facts for the test to judge."""

from __future__ import annotations

import json
import os
import sys
import warnings

zip_path, work = sys.argv[1], sys.argv[2]
os.environ["BLENDER_USER_RESOURCES"] = os.path.join(work, "user")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)


class _OnlyBundled:
    """Import the bundled packages only from the extension's installed wheels, as in a real
    Blender, which has none of them: the copies in this venv (there for the core tests) stay
    unseen."""

    names = ("embreex", "manifold3d", "astral", "ezdxf", "fontTools", "pyparsing")

    def find_spec(self, fullname, path=None, target=None):
        if fullname.partition(".")[0] not in self.names or path is not None:
            return None
        import importlib.machinery

        local = os.path.join(os.environ["BLENDER_USER_RESOURCES"], "extensions", ".local")
        where = [p for p in sys.path if p.startswith(local)]
        spec = importlib.machinery.PathFinder.find_spec(fullname, where)
        if spec is None:
            raise ModuleNotFoundError(f"{fullname} is not among the extension's wheels", name=fullname)
        return spec


sys.meta_path.insert(0, _OnlyBundled())

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from tests.oracle import check_shadows  # noqa: E402

caught: list[str] = []


def main() -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        res = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                       enable_on_install=True)
        assert res == {"FINISHED"}, res
        assert hasattr(bpy.ops.exact_shadows, "compute"), "the operator is not registered"
        mod = sys.modules["bl_ext.user_default.exact_shadows"]
        from tests.blender_scenes import build_scene, output_arrays, sun_dir, world_polys

        s = build_scene()
        sources = [s["ground"], s["cube"], s["inst"], s["txt"]]
        V, off, cv = world_polys(sources)
        assert bpy.ops.exact_shadows.compute(light="Sun") == {"FINISHED"}
        outs = list(bpy.data.collections["Exact Shadows"].objects)
        r_sun = output_arrays(outs)
        n1, bad1, _ = check_shadows(V, off, cv, r_sun, ("sun", sun_dir()), n_per_face=4, margin=2e-3)
        # a lamp on the sun's results, as a user does for a second light
        for o in bpy.context.view_layer.objects:
            o.select_set(o in outs)
        assert bpy.ops.exact_shadows.compute(light="Lamp", targets="SELECTED") == {"FINISHED"}
        outs2 = list(bpy.data.collections["Exact Shadows"].objects)
        lamp_objs = [o for o in outs2 if "shadow_lit_Lamp" in o.data.attributes]
        r_lamp = output_arrays(lamp_objs, attr="shadow_lit_Lamp")
        lamp = np.array(bpy.data.objects["Lamp"].matrix_world)[:3, 3]
        n2, bad2, _ = check_shadows(V, off, cv, r_lamp, ("point", lamp), n_per_face=3, margin=2e-3)
        area = float(sum(sum(p.area for p in o.data.polygons) for o in outs))
        faces_out = sum(len(o.data.polygons) for o in outs2)
        # the CLI command registered by the installed copy
        cli = sys.modules["bl_ext.user_default.exact_shadows.operators.cli"]
        out_blend = os.path.join(work, "cli_out.blend")
        build_scene()
        # the scene, for the job script
        bpy.ops.wm.save_as_mainfile(filepath=os.path.join(work, "scene.blend"), copy=True)
        rc_ok = cli.execute(["--light", "Sun", "--output", out_blend])
        rc_bad = cli.execute(["--light", "Nope", "--output", out_blend])
        # a sun study (astral's sun positions) with its report and plans (ezdxf writes the DXF)
        build_scene()
        files = [os.path.join(work, f"study.{k}") for k in ("csv", "dxf", "svg")]
        rc_study = cli.execute(["study", "--date", "2027-03-21", "--step", "120", "--latitude", "51.5",
                                "--longitude", "-0.13", "--csv", files[0], "--dxf", files[1],
                                "--svg", files[2]])
        kinds = (DeprecationWarning, PendingDeprecationWarning, FutureWarning)
        caught.extend(f"{x.category.__name__}: {x.message} ({x.filename}:{x.lineno})" for x in w
                      if issubclass(x.category, kinds))
    import astral
    import embreex
    import ezdxf
    import manifold3d

    local = os.path.join(os.environ["BLENDER_USER_RESOURCES"], "extensions", ".local")
    return dict(
        blender=bpy.app.version_string, python="{}.{}".format(*sys.version_info[:2]), numpy=np.__version__,
        installed_at=mod.__file__, user_resources=os.environ["BLENDER_USER_RESOURCES"],
        embreex=embreex.__file__, manifold3d=manifold3d.__file__, wheels_dir=local,
        astral=astral.__file__, ezdxf=ezdxf.__file__, study_ok=rc_study,
        study_files=[os.path.exists(f) for f in files],
        sun_checked=n1, sun_bad=bad1, lamp_checked=n2, lamp_bad=bad2, lamp_objects=len(lamp_objs),
        faces_out=faces_out, area=area,
        cli_ok=rc_ok, cli_bad=rc_bad, cli_saved=os.path.exists(out_blend), warnings=caught,
        cli_handle=mod._cli_handle is not None,
    )


if __name__ == "__main__":
    facts = main()
    print("ZIPCHECK " + json.dumps(facts), flush=True)
