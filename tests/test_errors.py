"""Bad input gets a ValueError that names the problem and the element."""

from __future__ import annotations

import numpy as np
import pytest

from robust_skeleton import PointLight, Scene, Sun, compute_shadows

V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])


def test_nan_vertex():
    W = V.copy()
    W[2, 1] = np.nan
    with pytest.raises(ValueError, match="vertex 2"):
        Scene.from_polygons(W, [[0, 1, 2, 3]])
    W[2, 1] = np.inf
    with pytest.raises(ValueError, match="vertex 2"):
        Scene.from_polygons(W, [[0, 1, 2, 3]])


def test_index_out_of_range():
    with pytest.raises(ValueError, match="face 1.*out of range"):
        Scene.from_polygons(V, [[0, 1, 2], [0, 2, 7]])
    with pytest.raises(ValueError, match="out of range"):
        Scene.from_polygons(V, [[0, 1, -1]])


def test_too_few_corners():
    with pytest.raises(ValueError, match="face 1 has 2 corners"):
        Scene.from_polygons(V, [[0, 1, 2], [0, 1]])


def test_bad_offsets_and_shapes():
    with pytest.raises(ValueError, match="face_offsets"):
        Scene(V, np.array([0, 3, 5]), np.array([0, 1, 2, 3]))
    with pytest.raises(ValueError, match="shape"):
        Scene(V[:, :2], np.array([0, 3]), np.array([0, 1, 2]))


def test_empty_scene():
    with pytest.raises(ValueError, match="empty"):
        Scene.from_polygons(V, [])
    with pytest.raises(ValueError, match="empty"):
        Scene(np.zeros((0, 3)), np.array([0]), np.array([], dtype=int))


def test_zero_light_direction_and_bad_lamp():
    with pytest.raises(ValueError, match="zero"):
        Sun((0, 0, 0))
    with pytest.raises(ValueError, match="finite"):
        Sun((0, np.nan, 1))
    with pytest.raises(ValueError, match="finite"):
        PointLight((0, 0, np.inf))


@pytest.mark.parametrize("eps", [0.0, -1e-3, np.nan])
def test_bad_eps(eps):
    sc = Scene.from_polygons(V, [[0, 1, 2, 3]])
    with pytest.raises(ValueError, match="eps"):
        compute_shadows(sc, Sun((0, 0, -1)), eps=eps)


def test_float32_input_kept_as_float64():
    sc = Scene.from_polygons(V.astype(np.float32), [[0, 1, 2, 3]])
    assert sc.vertices.dtype == np.float64
    res = compute_shadows(sc, Sun((0, 0, -1)))
    assert res.vertices.dtype == np.float64 and res.n_faces == 1
