"""The trial log's columns, defined once: name, unit and meaning of every column.

The compiled row writer (:func:`fourarm.sim.loop.write_log_row`) places each value at the
index this table gives (``COLUMN_INDEX``; the per-side starts below are computed from it), the
Parquet writer takes each field's unit and meaning from it as field metadata, and the list in
``docs/interfaces.md`` is :func:`markdown_table` (a test checks that it is up to date).
Derived columns the trial adds after the loop (``mode`` as text, ``subtask``) are listed in
``DERIVED``.
"""

from __future__ import annotations

from typing import NamedTuple

SIDES = ("left", "right")
AXES = "xyz"


class Column(NamedTuple):
    name: str
    unit: str
    meaning: str


def _side_columns(s: str) -> list[Column]:
    cols = [Column(f"force_meas_{s}_n", "N", f"{s} palm: measured normal force -F_R,m . z_o "
                   "(positive when pressing; eq. 12's input)"),
            Column(f"force_des_{s}_n", "N", f"{s} palm: desired normal force F_d (eqs. 11, 20)")]
    vectors = (("x", "m", "palm position, world frame"),
               ("xd", "m", "attractor x_d (eqs. 7-8; coordinated: x_d^C -/+ x_d^D / 2)"),
               ("vd", "m/s", "desired velocity xdot_d after saturation (tracked by eq. 3)"),
               ("zo", "1", "palm normal z_o, world frame"),
               ("v", "m/s", "palm velocity, world frame"),
               ("w", "rad/s", "palm angular velocity, world frame"),
               ("fc", "N", "control force F_R,c applied (eq. 3, after the safety and "
                "passivity layers)"),
               ("tc", "N·m", "control torque T_R,c applied (eq. 4, after the safety and "
                "passivity layers)"))
    for name, unit, meaning in vectors:
        cols += [Column(f"{name}_{s}_{a}", unit, f"{s}: {meaning}, {a}") for a in AXES]
    cols += [Column(f"q_{s}_{k}", "rad", f"{s} arm joint angle {k}") for k in range(1, 8)]
    joints = (("xi", "m or rad", "platform coordinate xi (x, y, pitch, roll, yaw), as the "
               "platform is (the strategy may see it late: [delay])"),
              ("xid", "m/s or rad/s", "platform speed xi_dot, as the platform is"),
              ("tau_d", "N or N·m", "reflected platform torque tau_d (eqs. 9, 13, 22-25)"),
              ("tau_m", "N or N·m", "platform command tau_M,c (eq. 6) as the motors apply it "
               "(after the network and the platform's tank)"),
              ("foot", "N or N·m", "the operator's foot force/torque on the platform"))
    for name, unit, meaning in joints:
        cols += [Column(f"{name}_{s}_{k}", unit, f"{s}: {meaning}, joint {k}")
                 for k in range(1, 6)]
    for port in ("robot", "platform"):
        cols += [Column(f"tank_{port}_{s}_j", "J", f"{s} {port}'s energy tank (passivity)"),
                 Column(f"power_{port}_{s}_w", "W", f"{s} {port} port power the controller "
                        "delivers (passivity layer's estimate; 0 with tanks off)"),
                 Column(f"scale_{port}_{s}", "1", f"{s} {port} command scale alpha of its tank "
                        "(1: unscaled)")]
    return cols


COLUMNS: tuple[Column, ...] = (
    Column("t_s", "s", "trial time (0 after the F/T calibration)"),
    Column("grasped", "bool", "grasp detected (eq. 12)"),
    Column("coordinated", "bool", "the robots coordinate (modes coordinated or released)"),
    Column("input_valid", "bool", "the tick's sensor sample was usable (else: hold)"),
    Column("hold_reason", "text", "why the tick held or the robots stopped ('' when they did "
           "not; fourarm.strategies.safety.REASONS, a code in the compiled log)"),
    *(Column(f"object_{a}", "m", f"object position, world frame, {a}") for a in AXES),
    *(Column(f"object_q{c}", "1", f"object orientation quaternion, {c}") for c in "wxyz"),
    Column("scale_kg", "kg", "the scale's display (filtered)"),
    Column("screws_done", "1", "screws the operator's hands have done"),
    *(Column(f"hand_force_{a}", "N", f"the hands' force on the object, {a}") for a in AXES),
    *(Column(f"hand_torque_{a}", "N·m", f"the hands' torque on the object, {a}") for a in AXES),
    *_side_columns("left"),
    *_side_columns("right"),
)
DERIVED: tuple[Column, ...] = (
    Column("mode", "text", "mode of Figure 4: individual, coordinated, released, fetching"),
    Column("subtask", "1", "current sub-task of the 4A task (0-8; task monitor)"),
)
COLUMN_NAMES: tuple[str, ...] = tuple(c.name for c in COLUMNS)
COLUMN_INDEX: dict[str, int] = {n: i for i, n in enumerate(COLUMN_NAMES)}
N_COLUMNS = len(COLUMNS)
BOOL_COLUMNS = tuple(c.name for c in COLUMNS if c.unit == "bool")

# where the compiled row writer puts each group (start index; per side a (left, right) pair)
T_S = COLUMN_INDEX["t_s"]
GRASPED = COLUMN_INDEX["grasped"]
COORDINATED_FLAG = COLUMN_INDEX["coordinated"]
INPUT_VALID = COLUMN_INDEX["input_valid"]
HOLD_REASON = COLUMN_INDEX["hold_reason"]
OBJECT_POSITION = COLUMN_INDEX["object_x"]
OBJECT_QUAT = COLUMN_INDEX["object_qw"]
SCALE_KG = COLUMN_INDEX["scale_kg"]
SCREWS_DONE = COLUMN_INDEX["screws_done"]
HAND_WRENCH = COLUMN_INDEX["hand_force_x"]  # force (3) then torque (3)


def _per_side(fmt: str) -> tuple[int, int]:
    return (COLUMN_INDEX[fmt.format(s="left")], COLUMN_INDEX[fmt.format(s="right")])


FORCE_MEAS = _per_side("force_meas_{s}_n")
FORCE_DES = _per_side("force_des_{s}_n")
PALM_X = _per_side("x_{s}_x")
ATTRACTOR = _per_side("xd_{s}_x")
VEL_DESIRED = _per_side("vd_{s}_x")
PALM_NORMAL = _per_side("zo_{s}_x")
PALM_VEL = _per_side("v_{s}_x")
PALM_ANGVEL = _per_side("w_{s}_x")
FORCE_CONTROL = _per_side("fc_{s}_x")
TORQUE_CONTROL = _per_side("tc_{s}_x")
XI_DOT = _per_side("xid_{s}_1")
TANK_ROBOT = _per_side("tank_robot_{s}_j")
POWER_ROBOT = _per_side("power_robot_{s}_w")
SCALE_ROBOT = _per_side("scale_robot_{s}")
TANK_PLATFORM = _per_side("tank_platform_{s}_j")
POWER_PLATFORM = _per_side("power_platform_{s}_w")
SCALE_PLATFORM = _per_side("scale_platform_{s}")
JOINTS = _per_side("q_{s}_1")
XI = _per_side("xi_{s}_1")
TAU_D = _per_side("tau_d_{s}_1")
TAU_M = _per_side("tau_m_{s}_1")
FOOT = _per_side("foot_{s}_1")


# the columns only the devices know (the object, the scale, the operator's hands and feet, the
# platforms as they are): over the bridge the stand-in sends them (``fourarm_msgs/LogRow``),
# the controller writes the rest (``fourarm.sim.loop.write_control_columns``)
DEVICE_PREFIXES = ("object_", "scale_kg", "screws_done", "hand_", "xi_", "xid_", "tau_m_",
                   "foot_", "tank_platform_", "power_platform_", "scale_platform_")
DEVICE_COLUMNS: tuple[int, ...] = tuple(
    i for i, n in enumerate(COLUMN_NAMES) if n.startswith(DEVICE_PREFIXES))

def column(name: str) -> Column:
    """The column called ``name`` (logged or derived); KeyError names it."""
    for c in COLUMNS + DERIVED:
        if c.name == name:
            return c
    raise KeyError(f"no log column {name!r}")


def markdown_table() -> str:
    """The columns as the Markdown table of ``docs/interfaces.md``."""
    lines = ["| column | unit | meaning |", "| --- | --- | --- |"]
    lines += [f"| `{c.name}` | {c.unit} | {c.meaning} |" for c in COLUMNS + DERIVED]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # uv run python -m fourarm.sim.log_schema > the table of the docs
    print(markdown_table(), end="")
