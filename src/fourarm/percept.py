"""What an operator perceives and how it acts: the types the closed loop (``fourarm.sim``) and
the operators (``fourarm.operator``) share, below both.

:class:`Percept` is the Python view an operator's ``act`` receives; the compiled loop writes
the same quantities into a flat percept buffer (:data:`PERCEPT_FIELDS` gives its layout) that
the compiled virtual participant reads.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

# the modes of Figure 4 as the status display shows them (their codes are the indices)
MODE_NAMES = ("individual", "coordinated", "released", "fetching")


class Percept(NamedTuple):
    """What an operator can perceive at one instant (positions world frame). Immutable."""

    t_s: float
    palm_position_m: np.ndarray  # (2, 3) seen
    object_position_m: np.ndarray  # (3,) seen
    object_quat_wxyz: np.ndarray  # (4,) seen
    scale_kg: float  # read on the display
    xi: np.ndarray  # (2, 5) felt (proprioception)
    xi_dot: np.ndarray  # (2, 5) felt
    tau_rendered: np.ndarray  # (2, 5) felt: the platform motors' torque on the foot
    mode: str  # shown on the set-up's status display


class Operator(Protocol):
    name: str

    def act(self, percept: Percept, rng: np.random.Generator) -> np.ndarray:
        """Foot forces and torques (2, 5) on the platform joints, xi order (N, N·m)."""


# the flat percept buffer: (field, size) in order; the offsets follow from the sizes
PERCEPT_FIELDS = (("palm_position_m", 6), ("object_position_m", 3), ("object_quat_wxyz", 4),
                  ("scale_kg", 1), ("xi", 10), ("xi_dot", 10), ("tau_rendered", 10),
                  ("t_s", 1), ("mode", 1))
_starts = np.cumsum([0] + [n for _, n in PERCEPT_FIELDS])
PERCEPT_OFFSET = {name: int(_starts[k]) for k, (name, _) in enumerate(PERCEPT_FIELDS)}
P_PALMS = PERCEPT_OFFSET["palm_position_m"]
P_OBJ = PERCEPT_OFFSET["object_position_m"]
P_QUAT = PERCEPT_OFFSET["object_quat_wxyz"]
P_SCALE = PERCEPT_OFFSET["scale_kg"]
P_XI = PERCEPT_OFFSET["xi"]
P_XID = PERCEPT_OFFSET["xi_dot"]
P_TAU = PERCEPT_OFFSET["tau_rendered"]
P_T = PERCEPT_OFFSET["t_s"]
P_MODE = PERCEPT_OFFSET["mode"]
N_P = int(_starts[-1])


def percept_from_buffer(b: np.ndarray) -> Percept:
    """A :class:`Percept` over a copy of the buffer ``b``."""
    b = b.copy()
    return Percept(float(b[P_T]), b[P_PALMS:P_OBJ].reshape(2, 3), b[P_OBJ:P_QUAT],
                   b[P_QUAT:P_SCALE], float(b[P_SCALE]), b[P_XI:P_XID].reshape(2, 5),
                   b[P_XID:P_TAU].reshape(2, 5), b[P_TAU:P_T].reshape(2, 5),
                   MODE_NAMES[int(b[P_MODE])])


def percept_buffer(pc: Percept) -> np.ndarray:
    """The percept buffer of a :class:`Percept`."""
    b = np.zeros(N_P)
    b[P_PALMS:P_OBJ] = np.ravel(pc.palm_position_m)
    b[P_OBJ:P_QUAT] = pc.object_position_m
    b[P_QUAT:P_SCALE] = pc.object_quat_wxyz
    b[P_SCALE] = pc.scale_kg
    b[P_XI:P_XID] = np.ravel(pc.xi)
    b[P_XID:P_TAU] = np.ravel(pc.xi_dot)
    b[P_TAU:P_T] = np.ravel(pc.tau_rendered)
    b[P_T] = pc.t_s
    b[P_MODE] = MODE_NAMES.index(pc.mode)
    return b
