"""A Rerun recording of a trial (``trial.rrd``): the 3D scene and the signals on one timeline.

Built from the trial log after the run (the arms are redrawn from the logged joint angles with
the DH kinematics and the logged base poses), so recording never changes the trial. Open it with
``rerun trial.rrd``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fourarm.control.spatial import quat_to_matrix
from fourarm.params.geometry import SCALE_HALF_M
from fourarm.sim.kinematics import dh_joint_origins

SIDES = ("left", "right")


def write_rerun(result, path: Path, every_ticks: int = 8) -> None:
    import rerun as rr

    log, p = result.log, result.params
    s = p.sim
    rec = rr.RecordingStream("fourarm")
    tmp = Path(path).with_name(Path(path).name + ".tmp")
    rec.save(str(tmp))
    rec.log("world/table", rr.Boxes3D(centers=[[-0.6, 0.45, s.table_height_m - 0.02]],
                                      half_sizes=[[0.35, 0.55, 0.02]], colors=[[178, 140, 90]]),
            static=True)
    sx, sy = s.scale_xy_m
    rec.log("world/scale", rr.Boxes3D(centers=[[sx, sy, s.table_height_m + SCALE_HALF_M[2]]],
                                      half_sizes=[list(SCALE_HALF_M)], colors=[[200, 200, 210]]),
            static=True)
    bases = {side: np.array(getattr(s, f"base_pose_world_{side}")) for side in SIDES}
    t = log["t_s"]
    for k in range(0, t.size, every_ticks):
        rec.set_time("t", duration=float(t[k]))
        q = np.array([log["object_qw"][k], log["object_qx"][k], log["object_qy"][k],
                      log["object_qz"][k]], dtype=float)
        rec.log("world/object", rr.Boxes3D(
            centers=[[log["object_x"][k], log["object_y"][k], log["object_z"][k]]],
            half_sizes=[list(s.object_half_size_m)], colors=[[240, 215, 50]],
            quaternions=[rr.Quaternion(xyzw=[q[1], q[2], q[3], q[0]])]))
        for side in SIDES:
            b = bases[side]
            joints = np.array([log[f"q_{side}_{j}"][k] for j in range(1, 8)], dtype=float)
            pts = dh_joint_origins(joints) @ quat_to_matrix(b[3:]).T + b[:3]
            palm = [log[f"x_{side}_{a}"][k] for a in "xyz"]
            rec.log(f"world/arm_{side}", rr.LineStrips3D([np.vstack((pts, palm))], radii=0.03,
                                                         colors=[[240, 140, 30]]))
            rec.log(f"world/palm_{side}", rr.Points3D([palm], radii=0.03, colors=[[50, 120, 255]]))
            rec.log(f"world/attractor_{side}", rr.Points3D(
                [[log[f"xd_{side}_{a}"][k] for a in "xyz"]], radii=0.01, colors=[[255, 0, 0]]))
            for name in (f"force_meas_{side}_n", f"force_des_{side}_n"):
                rec.log(f"signals/{name}", rr.Scalars(float(log[name][k])))
        rec.log("signals/grasped", rr.Scalars(float(log["grasped"][k])))
        rec.log("signals/coordinated", rr.Scalars(float(log["coordinated"][k])))
        rec.log("signals/subtask", rr.Scalars(float(log["subtask"][k])))
    rec.flush()
    del rec
    tmp.replace(path)
