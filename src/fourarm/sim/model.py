"""Generate the MJCF of the whole four-arm set-up from the parameters (nothing downloaded).

World frame = the right robot's base frame (reference-data §1b): +x from the person towards the
robots, +y to the person's left, +z up; the robot bases are mounted at z = 0 and the table top
is at ``sim.table_height_m``.

Contents: two KUKA LWR IV+ (links as capsules with masses from reference-data §3, joint
damping, armature, torque-limited motors, gravity compensated as the paper assumes), each with a
6-axis F/T sensor at the flange carrying the flat palm tool (0.2 kg, CoM 0.02 m along the tool
axis); two 5-DoF foot platforms (chain y, x, pitch, roll, yaw; limits and efforts of the
authors' URDF; motors plus separate "foot" inputs through which the operator acts); the 4A
scene: table, object (0.525 kg, two flat grasp faces normal to y, four screw heads), a weighing
scale (a touch sensor on its plate), start and final zones.

Collision groups (contype/conaffinity bits): 1 static scene, 2 object, 4 palms, 8 arm links.
The object touches everything; palms touch the scene, the object and each other; arm links
touch only the object; the platforms touch nothing (their joint limits are the end stops).
"""

from __future__ import annotations

import math

import numpy as np

from fourarm.params.geometry import SCALE_HALF_M, SCREW_ANGLES_DEG
from fourarm.params.model import Params
from fourarm.sim.kinematics import (
    ARMATURE_KG_M2,
    JOINT_AXES,
    JOINT_LIMITS_DEG,
    LINK_MASSES_KG,
    LINK_OFFSETS_M,
    TORQUE_LIMITS_NM,
)

SIDES = ("left", "right")
PLATFORM_JOINTS = ("y", "x", "pitch", "roll", "yaw")  # chain order (reference-data §2)
# xi (paper order x, y, pitch, roll, yaw) -> chain index
XI_TO_CHAIN = (1, 0, 2, 3, 4)
PLATFORM_MASSES_KG = (3.0, 2.0, 1.0, 0.5, 0.8)  # carriage y, carriage x, cradle, roll, foot plate
FOOT_SPACING_M = 0.5  # initial distance between the feet (§3.1)


def _v(a) -> str:
    return " ".join(f"{float(x):.6g}" for x in a)


def _link_inertia(mass: float, length: float, radius: float) -> str:
    ixx = mass * (3 * radius**2 + length**2) / 12.0
    izz = mass * radius**2 / 2.0
    return _v((ixx, ixx, izz))


def _arm_xml(side: str, p: Params) -> str:
    s = p.sim
    pose = s.base_pose_world_left if side == "left" else s.base_pose_world_right
    tool = s.tool_offset_left_m if side == "left" else s.tool_offset_right_m
    hs = s.palm_half_size_m
    out = [f'<body name="base_{side}" pos="{_v(pose[:3])}" quat="{_v(pose[3:])}">',
           '<geom type="cylinder" size="0.08 0.05" pos="0 0 0.05" rgba="1 .5 0 1" '
           'contype="0" conaffinity="0" group="1"/>']
    depth = 0
    for k in range(7):
        off = LINK_OFFSETS_M[k]
        nxt = LINK_OFFSETS_M[k + 1] if k < 6 else 0.0
        m = LINK_MASSES_KG[k]
        lim = JOINT_LIMITS_DEG[k]
        r = 0.06 if k < 4 else 0.05
        out.append(f'<body name="link{k + 1}_{side}" pos="0 0 {off}" gravcomp="1">')
        out.append(f'<inertial pos="0 0 {nxt / 2:.5g}" mass="{m}" '
                   f'diaginertia="{_link_inertia(m, max(nxt, 0.05), r)}"/>')
        out.append(f'<joint name="j{k + 1}_{side}" axis="{_v(JOINT_AXES[k])}" '
                   f'range="{-lim} {lim}" damping="{s.arm_joint_damping_nm_s_per_rad}" '
                   f'armature="{ARMATURE_KG_M2[k]}"/>')
        if nxt > 0:
            colour = "1 .55 0 1" if k % 2 == 0 else ".9 .9 .9 1"
            out.append(f'<geom type="capsule" fromto="0 0 0 0 0 {nxt}" size="{r}" '
                       f'rgba="{colour}" contype="8" conaffinity="0" mass="0"/>')
        depth += 1
    # Flange: F/T sensor site, then the tool (palm), welded.
    out.append(f'<body name="tool_{side}" pos="0 0 0" gravcomp="1">')
    out.append(f'<site name="ft_{side}" size="0.01"/>')
    out.append(f'<inertial pos="0 0 {s.tool_com_m}" mass="{s.tool_mass_kg}" '
               f'diaginertia="2e-4 2e-4 2e-4"/>')
    out.append(f'<geom type="cylinder" fromto="0 0 0 0 0 {tool - 2 * hs[2]:.5g}" size="0.02" '
               f'rgba=".3 .3 .3 1" contype="0" conaffinity="0" mass="0"/>')
    out.append(f'<geom name="palm_{side}" type="box" size="{_v(hs)}" '
               f'pos="0 0 {tool - hs[2]:.5g}" rgba=".2 .6 1 1" contype="4" conaffinity="5" '
               f'friction="{s.palm_friction} 0.005 0.0001" condim="4" mass="0"/>')
    out.append(f'<site name="palm_{side}" pos="0 0 {tool:.5g}" size="0.005" rgba="1 0 0 1"/>')
    out.append("</body>")
    out.append("</body>" * depth)
    out.append("</body>")
    return "\n".join(out)


def platform_origin(side: str) -> np.ndarray:
    """World position of a platform's base (decorative: the platforms touch nothing)."""
    y = 0.45 + (FOOT_SPACING_M / 2 if side == "left" else -FOOT_SPACING_M / 2)
    return np.array((-1.45, y, -0.6))


def _platform_xml(side: str, p: Params) -> str:
    pp = p.platform
    lim = pp.joint_limit  # xi order
    fr = p.sim.platform_joint_friction
    o = platform_origin(side)
    # Platform frame: its y axis = world +x (away from the person), its x axis = world -y
    # (the person's right), z up. Chain: y slide, x slide, pitch about x, roll about y, yaw.
    axes = {"y": "1 0 0", "x": "0 -1 0", "pitch": "0 -1 0", "roll": "1 0 0", "yaw": "0 0 1"}
    out = [f'<body name="platform_{side}" pos="{_v(o)}">',
           '<geom type="box" size="0.16 0.16 0.02" rgba=".25 .25 .3 1" contype="0" '
           'conaffinity="0" group="1"/>']
    for k, jn in enumerate(PLATFORM_JOINTS):
        xi_idx = XI_TO_CHAIN.index(k)
        m = PLATFORM_MASSES_KG[k]
        jtype = "slide" if jn in ("x", "y") else "hinge"
        z = 0.05 if k == 0 else 0.0
        out.append(f'<body name="pf_{jn}_{side}" pos="0 0 {z}">')
        out.append(f'<inertial pos="0 0 0" mass="{m}" diaginertia="{_v((m * 0.01,) * 3)}"/>')
        # the compiler reads hinge ranges in degrees
        r = lim[xi_idx] if jtype == "slide" else math.degrees(lim[xi_idx])
        out.append(f'<joint name="pf_{jn}_{side}" type="{jtype}" axis="{axes[jn]}" '
                   f'range="{-r:.6g} {r:.6g}" limited="true" '
                   f'damping="{fr[xi_idx]}"/>')
        if jn == "yaw":
            out.append('<geom type="box" size="0.14 0.055 0.012" pos="0.03 0 0.03" '
                       'rgba=".1 .1 .1 1" contype="0" conaffinity="0" mass="0"/>')
    out.append("</body>" * len(PLATFORM_JOINTS))
    out.append("</body>")
    return "\n".join(out)


def _object_xml(p: Params) -> str:
    s = p.sim
    h = s.object_half_size_m
    x, y = s.object_start_xy_m
    z = s.table_height_m + h[2]
    out = [f'<body name="object" pos="{x} {y} {z:.5g}">', '<freejoint name="object"/>',
           f'<geom name="object" type="box" size="{_v(h)}" mass="{s.object_mass_kg}" '
           f'rgba=".95 .85 .2 1" contype="2" conaffinity="13" '
           f'friction="{s.palm_friction} 0.005 0.0001" condim="4"/>']
    # Four M5 hex-head screws on the top and front faces, at different angles (visual only).
    for k, ang in enumerate(SCREW_ANGLES_DEG):
        a = math.radians(ang)
        px = -0.07 + 0.045 * k
        d = np.array((-math.sin(a), 0.0, math.cos(a)))
        base = np.array((px, 0.0, 0.0)) + d * h[2]
        tip = base + d * 0.006
        out.append(f'<geom name="screw{k + 1}" type="cylinder" fromto="{_v(base)} {_v(tip)}" '
                   f'size="0.0045" rgba=".4 .4 .45 1" contype="0" conaffinity="0" mass="0"/>')
    out.append("</body>")
    return "\n".join(out)


def build_mjcf(p: Params, *, with_object: bool = True, extra_bodies: str = "") -> str:
    """The MJCF text of the set-up. ``extra_bodies`` is inserted in the worldbody (tests)."""
    s = p.sim
    th = s.table_height_m
    floor = th - 0.75
    sx, sy = s.scale_xy_m
    fx, fy = s.final_xy_m
    ox, oy = s.object_start_xy_m
    actuators = []
    for side in SIDES:
        for k in range(7):
            t = TORQUE_LIMITS_NM[k]
            actuators.append(f'<motor name="m{k + 1}_{side}" joint="j{k + 1}_{side}" '
                             f'ctrlrange="{-t} {t}" ctrllimited="true"/>')
    for side in SIDES:
        for k, jn in enumerate(PLATFORM_JOINTS):
            e = p.platform.effort_limit[XI_TO_CHAIN.index(k)]
            actuators.append(f'<motor name="pm_{jn}_{side}" joint="pf_{jn}_{side}" '
                             f'ctrlrange="{-e} {e}" ctrllimited="true"/>')
    for side in SIDES:
        for jn in PLATFORM_JOINTS:
            actuators.append(f'<motor name="foot_{jn}_{side}" joint="pf_{jn}_{side}" '
                             f'ctrlrange="-2000 2000" ctrllimited="true"/>')
    sensors = []
    for side in SIDES:
        sensors.append(f'<force name="ft_force_{side}" site="ft_{side}"/>')
        sensors.append(f'<torque name="ft_torque_{side}" site="ft_{side}"/>')
    sensors.append('<touch name="scale" site="scale_plate"/>')
    obj = _object_xml(p) if with_object else ""
    return f"""
<mujoco model="fourarm">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="{s.physics_dt_s}" integrator="implicitfast" cone="elliptic" impratio="10"
          gravity="0 0 -9.81"/>
  <visual><global offwidth="960" offheight="720"/><quality shadowsize="2048"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".5 .5 .5" rgb2=".6 .6 .6"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <material name="wood" rgba=".7 .55 .35 1"/>
  </asset>
  <worldbody>
    <light pos="-1 0.45 2.5" dir="0.3 0 -1" directional="true"/>
    <camera name="user" pos="-1.75 0.45 0.75" xyaxes="0 -1 0 0.45 0 0.9"/>
    <camera name="side" pos="-0.5 2.2 0.6" xyaxes="-1 0 0 0 -0.25 1"/>
    <geom name="floor" type="plane" size="4 4 0.1" pos="0 0.45 {floor:.4g}" material="floor"
          contype="1" conaffinity="0"/>
    <geom name="table" type="box" size="0.35 0.55 0.02" pos="-0.6 0.45 {th - 0.02:.4g}"
          material="wood" contype="1" conaffinity="0" friction="0.6 0.005 0.0001"/>
    <body name="scale" pos="{sx} {sy} {th + SCALE_HALF_M[2]:.4g}">
      <geom name="scale" type="box" size="{_v(SCALE_HALF_M)}" rgba=".8 .8 .85 1" contype="1"
            conaffinity="0" friction="0.6 0.005 0.0001"/>
      <site name="scale_plate" type="box"
            size="{SCALE_HALF_M[0] + 0.01} {SCALE_HALF_M[1] + 0.01} 0.006"
            pos="0 0 {SCALE_HALF_M[2]}" rgba="0 0 0 0"/>
    </body>
    <geom name="start_zone" type="box" size="0.11 0.07 0.0005" pos="{ox} {oy} {th + 0.0015:.4g}"
          rgba=".2 .8 .2 .4" contype="0" conaffinity="0"/>
    <geom name="final_zone" type="box" size="0.11 0.07 0.0005" pos="{fx} {fy} {th + 0.0015:.4g}"
          rgba=".8 .2 .2 .4" contype="0" conaffinity="0"/>
    {_arm_xml("left", p)}
    {_arm_xml("right", p)}
    {_platform_xml("left", p)}
    {_platform_xml("right", p)}
    {obj}
    {extra_bodies}
  </worldbody>
  <actuator>
    {chr(10).join(actuators)}
  </actuator>
  <sensor>
    {chr(10).join(sensors)}
  </sensor>
</mujoco>
"""
