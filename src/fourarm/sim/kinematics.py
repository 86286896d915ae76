"""KUKA LWR IV+ numbers (reference-data §3) and an independent DH forward kinematics.

The MJCF arm of :mod:`fourarm.sim.model` is built from the link offsets and axes below; the DH
computation here is independent of it and of MuJoCo, so tests can compare the two.
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.params.lwr import (  # noqa: F401 - re-exported: the arm's numbers in one place
    JOINT_LIMITS_DEG,
    TORQUE_LIMITS_NM,
    VELOCITY_LIMITS_DEG_S,
)

# Offsets along z between successive joints (base -> J1 ... J7 -> flange), m.
LINK_OFFSETS_M = (0.11, 0.2005, 0.20, 0.20, 0.20, 0.19, 0.078)
# Joint axes in their link frames at q = 0 (z, -y, z, y, z, -y, z).
JOINT_AXES = ((0, 0, 1), (0, -1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, 1))
# Approximate link masses from a dynamic identification (17.5 kg in all).
LINK_MASSES_KG = (4.0, 4.0, 3.0, 2.7, 1.7, 1.8, 0.3)
# Reflected rotor inertia (armature) per joint, kg m^2: our plausible values for a 1:160 harmonic
# drive; they also keep the 5 ms zero-order-hold torque loop well damped on the light wrist.
ARMATURE_KG_M2 = (0.3, 0.3, 0.2, 0.2, 0.1, 0.08, 0.05)

DH_D_M = (0.3105, 0.0, 0.4, 0.0, 0.39, 0.0, 0.078)
DH_ALPHA_RAD = (math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2,
                -math.pi / 2, 0.0)


def dh_joint_origins(q: np.ndarray) -> np.ndarray:
    """(8, 3) origins of the DH frames 0..7 (base to flange) in the base frame, for drawing."""
    T = np.eye(4)
    pts = [T[:3, 3].copy()]
    for th, d, al in zip(q, DH_D_M, DH_ALPHA_RAD, strict=True):
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(al), math.sin(al)
        A = np.array(((ct, -st * ca, st * sa, 0.0), (st, ct * ca, -ct * sa, 0.0),
                      (0.0, sa, ca, d), (0.0, 0.0, 0.0, 1.0)))
        T = T @ A
        pts.append(T[:3, 3].copy())
    return np.array(pts)


def dh_forward(q: np.ndarray) -> np.ndarray:
    """4x4 pose of the flange in the base frame from standard DH (a = 0 for all joints)."""
    T = np.eye(4)
    for th, d, al in zip(q, DH_D_M, DH_ALPHA_RAD, strict=True):
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(al), math.sin(al)
        A = np.array(((ct, -st * ca, st * sa, 0.0),
                      (st, ct * ca, -ct * sa, 0.0),
                      (0.0, sa, ca, d),
                      (0.0, 0.0, 0.0, 1.0)))
        T = T @ A
    return T
