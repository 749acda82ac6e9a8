"""The lowest point of a collision shape, against points sampled on its surface."""

from __future__ import annotations

import numpy as np
import pytest

from tandem.messages import Geom
from tandem.shapes import lowest_point, reach, rotation_matrix


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    return rotation_matrix(rng.normal(size=4))


def surface(geom: Geom, count: int = 4000) -> np.ndarray:
    """Points on ``geom``'s surface in its own frame: a box's corners and faces, a capsule's
    and a cylinder's caps and rims."""
    rng = np.random.default_rng(0)
    if geom.type == "box":
        size = np.asarray(geom.size)
        corners = np.array(np.meshgrid(*([(-1.0, 1.0)] * 3))).reshape(3, -1).T * size
        return np.vstack((corners, rng.uniform(-1, 1, (count, 3)) * size))
    radius, half = geom.size
    angle = np.linspace(0.0, 2 * np.pi, 720)
    rim = np.stack((radius * np.cos(angle), radius * np.sin(angle)), axis=1)
    if geom.type == "cylinder":
        return np.vstack([np.column_stack((rim, np.full(len(rim), end))) for end in (-half, half)])
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    caps = directions * radius
    caps[:, 2] += np.where(caps[:, 2] >= 0.0, half, -half)
    return caps


@pytest.mark.parametrize("seed", range(20))
def test_the_lowest_point_is_the_surfaces_lowest(seed: int) -> None:
    rng = np.random.default_rng(seed)
    kind = ("box", "capsule", "cylinder")[seed % 3]
    size = tuple(rng.uniform(0.005, 0.1, 3 if kind == "box" else 2).tolist())
    orientation = tuple(rng.normal(size=4).tolist())
    position = tuple(rng.normal(size=3).tolist())
    geom = Geom(type=kind, size=size, position=position, orientation=orientation)
    rotation, origin = random_rotation(rng), rng.normal(size=3)
    frame = rotation @ rotation_matrix(geom.orientation)
    points = origin + rotation @ np.asarray(geom.position) + surface(geom) @ frame.T
    lowest = lowest_point(geom, rotation, origin)
    assert points[:, 2].min() >= lowest[2] - 1e-12  # nothing lower
    assert points[:, 2].min() - lowest[2] < 2e-3 * max(size)  # and it is on the surface
    assert np.linalg.norm(points - lowest, axis=1).min() < 0.05 * max(size)


def test_an_upright_cylinder_and_a_turned_box_reach_down_by_their_sizes() -> None:
    upright = Geom(type="cylinder", size=(0.02, 0.05), position=(0.0, 0.0, 0.0))
    np.testing.assert_allclose(lowest_point(upright, np.eye(3), np.zeros(3)), (0, 0, -0.05))
    box = Geom(type="box", size=(0.1, 0.2, 0.3), position=(0.0, 0.0, 0.0))
    turned = rotation_matrix((np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0))  # x by 90 deg
    assert lowest_point(box, turned, np.zeros(3))[2] == pytest.approx(-0.2)


@pytest.mark.parametrize("seed", range(6))
def test_a_shape_reaches_no_further_from_its_body_origin_than_its_reach(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    kind = ("box", "capsule", "cylinder")[seed % 3]
    size = tuple(rng.uniform(0.005, 0.1, 3 if kind == "box" else 2).tolist())
    position = tuple(rng.normal(scale=0.1, size=3).tolist())
    geom = Geom(type=kind, size=size, position=position, orientation=tuple(rng.normal(size=4)))
    points = np.asarray(position) + surface(geom) @ rotation_matrix(geom.orientation).T
    assert np.linalg.norm(points, axis=1).max() <= reach(geom) + 1e-12
