import math

import numpy as np
import pytest

from tilenode import kinematics as kin


@pytest.mark.parametrize("theta", [0.1, 0.5, 1.0, 7 * math.pi / 18])
def test_equal_legs_are_level_at_l_sin_theta(theta: float) -> None:
    pose = kin.forward(np.full(3, theta))
    assert pose[1] == pytest.approx(0.0, abs=1e-9)
    assert pose[2] == pytest.approx(130.0 * math.sin(theta), rel=1e-12)


def test_level_tiles_alpha_is_spacing_minus_edge() -> None:
    for d in (160.0, 240.0, 400.0):
        assert kin.alpha([0, 0, 70], [0, 0, 70], [d, 0]) == pytest.approx(d - 150.0)
        assert kin.alpha([0, 0, 70], [0, 0, 70], [0, -d]) == pytest.approx(d - 150.0)


def test_paper_operating_point_reachable() -> None:
    theta, ok = kin.inverse([0.0, math.pi / 9, 70.0])
    assert ok
    assert np.allclose(kin.forward(theta), [0.0, math.pi / 9, 70.0])
