"""The ports a strategy talks to: arm state and F/T in, wrench out; platform state in, torques
out. The MuJoCo twin implements them (:mod:`fourarm.sim.twin`); a hardware driver (FRI for the
LWR, the platforms' 500 Hz link) would implement the same four methods. Over the network the
same seam is a set of ROS 2 topics (:mod:`fourarm.bridge`, ``docs/bridge.md``): a driver that
publishes the readings and applies the commands there is driven by ``fourarm control``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class ArmReading:
    """One arm at one instant, world frame."""

    t_s: float
    palm_position_m: np.ndarray  # (3,)
    palm_velocity_m_s: np.ndarray  # (3,)
    palm_quat_wxyz: np.ndarray  # (4,)
    palm_angvel_rad_s: np.ndarray  # (3,)
    palm_force_n: np.ndarray  # (3,) external force on the palm (F_R,m), processed
    joint_position_rad: np.ndarray  # (7,)


@dataclass(frozen=True)
class PlatformReading:
    t_s: float
    xi: np.ndarray  # (5,) x, y, pitch, roll, yaw (m, rad)
    xi_dot: np.ndarray  # (5,)


class ArmPort(Protocol):
    def read(self) -> ArmReading: ...

    def command_wrench(self, force_n: np.ndarray, torque_nm: np.ndarray) -> None:
        """Apply the Cartesian control wrench W = [F; T] at the palm (tau = J^T W + posture)."""


class PlatformPort(Protocol):
    def read(self) -> PlatformReading: ...

    def command_torque(self, tau_nm: np.ndarray) -> None:
        """Apply tau_M,c (eq. 6) on the five platform joints (firmware adds walls and limits)."""
