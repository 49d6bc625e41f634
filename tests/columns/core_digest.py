"""Run the core on fixed scenes and save every result array: python core_digest.py out.npz.

Run by tests/test_matrix.py in each column (numpy 1.26 / numpy 2.x) to compare the results."""

from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from robust_skeleton import PointLight, Scene, Sun, compute_shadows  # noqa: E402
from tests.scenes import Builder  # noqa: E402


def scenes():
    """(name, builder, light): aligned, touching, soup, n-gon and random scenes, a sun and a lamp."""
    city = Builder().grid(-6, -6, 6, 6, 12, 12, tri=True)
    for i in range(-2, 2):
        for j in range(-2, 2):
            city.box((2 * i + 0.5, 2 * j + 0.5, 0), (2 * i + 1.5, 2 * j + 1.5, 1 + ((i + j) % 3)))
    contact = Builder().grid(-4, -4, 4, 4, 8, 8).box((-1, -1, 0), (1, 1, 1)).box((1, -1, 0), (2, 1, 2))
    contact.box((-0.5, -0.5, 1), (0.5, 0.5, 1.5), soup=True).box((-3, -3, -0.4), (-2, -2, 0.8), flip=(1, 3))
    contact.add([[-4, 2, 0.3], [4, 2, 0.3], [4, 3, 0.3], [0, 3, 0.3], [0, 4, 0.3], [-4, 4, 0.3]],
                [[0, 1, 2, 3, 4, 5]])
    rng = np.random.default_rng(7)
    rnd = Builder().grid(-8, -8, 8, 8, 16, 16, tri=True).random_boxes(rng, 40, half=6.0)
    rnd.icosphere((1, 1, 2.5), 0.8, sub=2)
    return [
        ("city_sun", city, Sun((1.0, 1.0, -1.0))),
        ("city_lamp", city, PointLight((0.25, 0.5, 4.0))),
        ("contact_sun", contact, Sun((0.31, 0.17, -1.0))),
        ("contact_lamp", contact, PointLight((1.0, 0.0, 3.0))),
        ("random_sun", rnd, Sun((0.4, 0.3, -1.0))),
        ("random_lamp", rnd, PointLight((0.0, 0.0, 5.0))),
    ]


def main(path: str) -> int:
    out = {}
    for name, b, light in scenes():
        V, F = b.arrays()
        res = compute_shadows(Scene.from_polygons(V, F), light)
        cw = res.corner_weights
        for field, arr in (("vertices", res.vertices), ("face_offsets", res.face_offsets),
                           ("corner_verts", res.corner_verts), ("lit", res.lit), ("facing", res.facing),
                           ("source_face", res.source_face), ("boundary_edges", res.boundary_edges),
                           ("cw_offsets", cw.offsets), ("cw_corners", cw.corners), ("cw_weights", cw.weights),
                           ("areas", res.face_areas())):
            out[f"{name}.{field}"] = np.asarray(arr)
    out["numpy_version"] = np.array(np.__version__)
    np.savez(path, **out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1]))
