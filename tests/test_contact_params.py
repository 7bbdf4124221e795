"""The ``[obstacles]`` scene section and the reject-and-retry step controller."""
import math
import tomllib

import numpy as np
import pytest

from fiber.contact.params import AdaptiveStep, ObstacleLattice, ObstacleParams
from flow.shapes import Circle, Polygon


def test_defaults_are_the_papers():
    """The paper's eps_c, m and lattice; push_limit = 2/m (explicit stability bound) added."""
    p = ObstacleParams()
    assert (p.shape, p.spacing, p.eps_c, p.m, p.push_limit) == ("circle", 1.2, 0.005, 4.0,
                                                                        0.5)
    assert p.obstacle == Circle(1.0)
    assert ObstacleLattice(p, 1.7).eps_c == pytest.approx(0.0085)


TOML = """
[obstacles]
shape = "polygon"
vertices = [[0.5, -0.5], [0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5]]
spacing = inf
eps_c = 0.01
m = 6
push_limit = 0.5
"""


def test_toml_round_trip():
    p = ObstacleParams.from_dict(tomllib.loads(TOML)["obstacles"])
    assert isinstance(p.obstacle, Polygon) and p.obstacle.area() == 1.0
    assert p.spacing == math.inf and p.m == 6 and p.eps_c == 0.01 and p.push_limit == 0.5
    assert ObstacleParams.from_dict(p.to_dict()) == p
    for table in ({"shape": "ellipse", "semi_x": 0.3, "spacing": 2.0},
                  {"shape": "rounded_square", "corner_radius": 0.2}, {}):
        q = ObstacleParams.from_dict(table)
        assert ObstacleParams.from_dict(q.to_dict()) == q
        assert hash(q) == hash(ObstacleParams.from_dict(q.to_dict()))


@pytest.mark.parametrize("table, key", [
    ({"spacing": 0.9}, "spacing"),
    ({"spacing": float("nan")}, "spacing"),
    ({"spacing": -1.0}, "spacing"),
    ({"eps_c": 0.0}, "eps_c"),
    ({"eps_c": 1.5}, "eps_c"),
    ({"m": 0}, "m must"),
    ({"m": True}, "m must"),
    ({"shape": "hexagon"}, "obstacles.shape"),
    ({"diameter": -1.0}, "diameter"),
    ({"semi_x": 0.3}, "unknown key.*semi_x.*allowed"),
    ({"spacng": 1.5}, "unknown key.*spacng"),
    ({"push_limit": -0.5}, "push_limit"),
])
def test_bad_input_names_the_key(table, key):
    with pytest.raises(ValueError, match=key):
        ObstacleParams.from_dict(table)


def test_lattice_requires_finite_spacing():
    assert ObstacleParams(spacing=2.0).lattice().spacing == 2.0
    with pytest.raises(ValueError, match="finite"):
        ObstacleParams(spacing=math.inf).lattice()


def test_adaptive_step_shrinks_grows_and_counts():
    ctl = AdaptiveStep(1e-3, members=3, shrink=0.5, grow=1.25)
    acc = ctl.update(np.array([True, False, False]))
    assert acc.tolist() == [False, True, True]
    assert ctl.dt.tolist() == [5e-4, 1e-3, 1e-3]  # rejected halves, accepted stays capped
    ctl.update(np.array([False, True, False]))
    assert ctl.dt == pytest.approx([6.25e-4, 5e-4, 1e-3])
    assert ctl.time == pytest.approx([5e-4, 1e-3, 2e-3])
    assert ctl.accepted.tolist() == [1, 1, 2] and ctl.rejected.tolist() == [1, 1, 0]
    assert ctl.rejection_rate == pytest.approx(2 / 6)
    assert ctl.mean_dt == pytest.approx([5e-4, 1e-3, 1e-3])


def test_adaptive_step_gives_up_below_dt_min():
    ctl = AdaptiveStep(1.0, dt_min=0.1)
    for _ in range(3):
        ctl.update(np.array([True]))
    with pytest.raises(RuntimeError, match="dt_min"):
        ctl.update(np.array([True]))


@pytest.mark.parametrize("kwargs, key", [
    (dict(dt_max=0.0), "dt_max"), (dict(dt_max=1.0, shrink=1.0), "shrink"),
    (dict(dt_max=1.0, grow=0.9), "grow"), (dict(dt_max=1.0, members=0), "members"),
    (dict(dt_max=1.0, dt_min=2.0), "dt_min"),
])
def test_adaptive_step_bad_input(kwargs, key):
    with pytest.raises(ValueError, match=key):
        AdaptiveStep(**kwargs)
