"""Inverse kinematics for the initial arm configurations (damped least squares on MuJoCo).

Target: a palm position and a palm normal z_o (rotation about the normal is left free). The
7-DoF redundancy is resolved by trying a fixed, seeded set of starting postures and keeping the
converged solution with the most margin to the joint limits among those whose elbow is above
the wrist ("elbow up", as the LWR is usually set up over a table). Deterministic.
"""

from __future__ import annotations

import mujoco
import numpy as np

from fourarm.errors import SimulationError


def _dls(model, d, arm, q, target_pos, target_normal, jp, jr, iterations=200, tol=1e-7):
    lo = model.jnt_range[arm.joint_ids, 0]
    hi = model.jnt_range[arm.joint_ids, 1]
    err = np.inf
    for _ in range(iterations):
        d.qpos[arm.qadr] = q
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        mujoco.mj_jacSite(model, d, jp, jr, arm.palm_site)
        J = np.vstack((jp[:, arm.dadr], jr[:, arm.dadr]))
        pos = d.site_xpos[arm.palm_site]
        z = d.site_xmat[arm.palm_site].reshape(3, 3)[:, 2]
        e = np.concatenate((target_pos - pos, np.cross(z, target_normal)))
        err = float(np.linalg.norm(e))
        if err < tol and z @ target_normal > 0:
            return q, err
        pinv = J.T @ np.linalg.inv(J @ J.T + 1e-4 * np.eye(6))
        q = np.clip(q + np.clip(pinv @ e, -0.2, 0.2), lo, hi)
    ok = z @ target_normal > 0
    return q, (err if ok else np.inf)


_SOLVED: dict = {}  # the solve is deterministic: one per arm geometry and target per process


def _kinematic_key(model, arm, target_pos, target_normal, tol_m, tries) -> tuple:
    """Everything the solution depends on: the arm's kinematic tree and the target."""
    return (arm.side, np.asarray(target_pos, float).tobytes(),
            np.asarray(target_normal, float).tobytes(), tol_m, tries,
            *(getattr(model, f).tobytes() for f in (
                "body_pos", "body_quat", "body_parentid", "jnt_range", "jnt_axis", "jnt_pos",
                "jnt_bodyid", "site_pos", "site_quat", "site_bodyid")))


def solve_palm_pose(model: mujoco.MjModel, arm, target_pos: np.ndarray,
                    target_normal: np.ndarray, tol_m: float = 1e-6, tries: int = 40) -> np.ndarray:
    """Joint angles (7,) placing ``arm``'s palm site at target_pos with its z axis along
    target_normal. Raises SimulationError when no seed converges. Memoised per process on
    the arm's kinematic tree and the target (a study solves each rest pose once)."""
    key = _kinematic_key(model, arm, target_pos, target_normal, tol_m, tries)
    if key not in _SOLVED:
        _SOLVED[key] = _solve(model, arm, target_pos, target_normal, tol_m, tries)
    return _SOLVED[key].copy()


def _solve(model, arm, target_pos, target_normal, tol_m, tries) -> np.ndarray:
    d = mujoco.MjData(model)
    jp = np.zeros((3, model.nv))
    jr = np.zeros((3, model.nv))
    rng = np.random.default_rng(1234)
    limit = model.jnt_range[arm.joint_ids, 1]
    elbow = model.body(f"link4_{arm.side}").id
    wrist = model.body(f"link6_{arm.side}").id
    best, best_cost = None, np.inf
    for _ in range(tries):
        q0 = rng.uniform(-0.6, 0.6, 7) * limit
        q, err = _dls(model, d, arm, q0, target_pos, target_normal, jp, jr)
        if err > tol_m:
            continue
        d.qpos[arm.qadr] = q
        mujoco.mj_kinematics(model, d)
        if d.xpos[elbow][2] < d.xpos[wrist][2]:
            continue
        cost = float(np.max(np.abs(q) / limit)) + 0.1 * float(np.sum((q / limit) ** 2))
        if cost < best_cost:
            best, best_cost = q, cost
    if best is None:
        raise SimulationError(
            f"IK for the {arm.side} arm found no elbow-up solution at {target_pos.tolist()}")
    return best
