import math

import numpy as np
import pytest

from fourarm.strategies import Observation

S = math.sqrt(0.5)
Q_LEFT = np.array([S, S, 0.0, 0.0])  # palm normal (0, -1, 0)
Q_RIGHT = np.array([S, -S, 0.0, 0.0])  # palm normal (0, 1, 0)


def make_obs(t=0.0, f_left=0.0, f_right=0.0, x_left=(-0.5, 0.5, 0.2), x_right=(-0.5, 0.4, 0.2),
             xi_left=None, xi_right=None, v=None, sample_t=None):
    """Palms facing each other along y, pressing with the given normal forces (N)."""
    xi = np.zeros((2, 5))
    if xi_left is not None:
        xi[0] = xi_left
    if xi_right is not None:
        xi[1] = xi_right
    return Observation(
        t_s=t,
        palm_position_m=np.array((x_left, x_right), dtype=float),
        palm_velocity_m_s=np.zeros((2, 3)) if v is None else np.asarray(v, dtype=float),
        palm_quat_wxyz=np.array((Q_LEFT, Q_RIGHT)),
        palm_angvel_rad_s=np.zeros((2, 3)),
        palm_force_n=np.array(((0.0, f_left, 0.0), (0.0, -f_right, 0.0))),
        xi=xi, xi_dot=np.zeros((2, 5)), sample_t_s=sample_t)


@pytest.fixture
def obs_factory():
    return make_obs
