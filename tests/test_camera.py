"""The pinhole camera helpers (doduo.camera): look-at poses, projection and back-projection follow
the project's conventions (x right, y down, z forward; pixel centres at integers)."""
import numpy as np
import pytest

from doduo.camera import backproject, check_intrinsics, depth_to_points, intrinsics_from_fov, invert, look_at, project, transform


def test_look_at_and_projection_conventions():
    T = look_at(eye=(2.0, 0.0, 0.0), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0))
    k = intrinsics_from_fov(60, (48, 64))
    assert k[2] == 31.5 and k[3] == 23.5  # principal point at the centre of the pixel grid
    pix = project(transform(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5]]), T), k)
    np.testing.assert_allclose(pix[0], [31.5, 23.5], atol=1e-9)  # the target projects to the centre
    assert pix[1, 1] < pix[0, 1]  # world up appears up (smaller row)
    np.testing.assert_allclose(invert(T) @ T, np.eye(4), atol=1e-12)
    pts = np.random.default_rng(1).normal(size=(10, 3)) + [0, 0, 5]
    np.testing.assert_allclose(backproject(project(pts, k), pts[:, 2], k), pts, atol=1e-9)
    with pytest.raises(ValueError):
        look_at((0, 0, 1), (0, 0, 0), (0, 0, 1))  # view direction parallel to up


def test_depth_map_back_projects_onto_a_fronto_parallel_plane():
    k = (100.0, 80.0, 31.5, 23.5)
    pts = depth_to_points(np.full((48, 64), 2.0, np.float32), k).reshape(-1, 3)
    np.testing.assert_allclose(pts[:, 2], 2.0)
    np.testing.assert_allclose(project(pts, k).reshape(48, 64, 2)[5, 7], [7.0, 5.0], atol=1e-6)  # pixel (x=7, y=5)


def test_bad_intrinsics_are_refused():
    with pytest.raises(ValueError, match="intrinsics"):
        check_intrinsics((0.0, 1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="intrinsics"):
        check_intrinsics((1.0, 1.0, 1.0))
