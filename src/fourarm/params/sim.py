"""Parameters of the digital twin and the 4A scene (not in the paper's Appendix B).

Positions are in the world frame, which we define as the right robot's base frame (the frame of
Appendix B's x_o, reference-data §1b): +x from the person towards the robots, +y to the person's
left, +z up. Every value here is a modelling choice or a fact from reference-data; ``src`` says.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fourarm.params.fields import _f

REF = "reference-data"
OURS = "ours (modelling choice)"


@dataclass(frozen=True)
class SensorFaultParams:
    """Injectable sensor faults of the twin (``[sim.faults]``; none by default). Times are
    trial times (s); a negative time means never."""

    ft_side: str = _f("left", choices=("left", "right", "both"),
                      doc="the F/T sensor(s) the F/T faults act on", src=OURS)
    ft_spike_n: tuple = _f((0.0, 0.0, 0.0), lo=-1e7, hi=1e7, length=3,
                           doc="force added to one raw F/T sample (sensor frame) ...", src=OURS)
    ft_spike_t_s: float = _f(-1.0, lo=-1.0, hi=1e4, doc="... at this time", src=OURS)
    ft_drift_n_per_s: tuple = _f((0.0, 0.0, 0.0), lo=-100.0, hi=100.0, length=3,
                                 doc="bias drift of the raw F/T force from trial time 0 "
                                 "(sensor frame)", src=OURS)
    ft_freeze_t_s: float = _f(-1.0, lo=-1.0, hi=1e4,
                              doc="from this time on the F/T stream repeats its last sample "
                              "(its time stamp stops)", src=OURS)
    encoder_side: str = _f("left", choices=("left", "right", "both"),
                           doc="the platform(s) the encoder glitch and drops act on", src=OURS)
    encoder_glitch: tuple = _f((0.0, 0.0, 0.0, 0.0, 0.0), lo=-10.0, hi=10.0, length=5,
                               doc="offset on one platform reading (m, rad) ...", src=OURS)
    encoder_glitch_t_s: float = _f(-1.0, lo=-1.0, hi=1e4, doc="... at this time", src=OURS)
    platform_drop_probability: float = _f(
        0.0, lo=0.0, hi=1.0,
        doc="each tick, the platform message is lost with this probability (the strategy "
        "gets the last one, with its old time stamp)", src=OURS)


@dataclass(frozen=True)
class SimParams:
    physics_dt_s: float = _f(0.001, lo=1e-5, hi=0.01, doc="MuJoCo time step", src="issue 3")
    base_pose_world_left: tuple = _f(
        (0.0, 0.9, 0.0, 1.0, 0.0, 0.0, 0.0), lo=-10.0, hi=10.0, length=7,
        doc="[x, y, z, qw, qx, qy, qz] of the left robot base", src=REF + " §1")
    base_pose_world_right: tuple = _f(
        (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0), lo=-10.0, hi=10.0, length=7,
        doc="[x, y, z, qw, qx, qy, qz] of the right robot base", src=REF + " §1")
    tool_offset_left_m: float = _f(0.1173, lo=0.0, hi=0.5, doc="flange to palm surface",
                                   src=REF + " §1")
    tool_offset_right_m: float = _f(0.1056, lo=0.0, hi=0.5, doc="flange to palm surface",
                                    src=REF + " §1")
    tool_mass_kg: float = _f(0.2, lo=0.01, hi=5.0, doc="F/T tool (palm) mass", src=REF + " §1")
    tool_com_m: float = _f(0.02, lo=0.0, hi=0.5, doc="tool CoM along the tool axis",
                           src=REF + " §1")
    palm_half_size_m: tuple = _f((0.04, 0.04, 0.005), lo=0.001, hi=0.5, length=3,
                                 doc="flat palm box half sizes (u, v, thickness)", src=OURS)
    ft_filter_alpha: float = _f(0.1, lo=0.0, hi=1.0,
                                doc="F_f = (1-alpha) F_f + alpha F per control tick",
                                src=REF + " §1")
    ft_bias_samples: int = _f(50, lo=1, hi=10000, doc="samples averaged for bias removal",
                              src=REF + " §1")
    ft_noise_std_n: float = _f(0.0, lo=0.0, hi=10.0, doc="white noise on F/T forces (option)",
                               src=OURS)
    ft_bias_n: tuple = _f((0.0, 0.0, 0.0), lo=-100.0, hi=100.0, length=3,
                          doc="constant sensor bias added (option; removed at start)", src=OURS)
    palm_friction: float = _f(
        0.5, lo=0.0, hi=3.0,
        doc="palm-object sliding friction: a 2-palm grasp holds the 0.525 kg object above "
        "~5.2 N normal force each and drops it below (PLA on PLA/rubber tape ~0.3-0.6)", src=OURS)
    object_mass_kg: float = _f(0.525, lo=0.01, hi=10.0, doc="object mass", src="§3.1")
    object_half_size_m: tuple = _f((0.08, 0.05, 0.05), lo=0.005, hi=1.0, length=3,
                                   doc="object box half sizes; grasp faces are normal to y",
                                   src=REF + " §4")
    table_height_m: float = _f(0.10, lo=-2.0, hi=2.0,
                               doc="table top z (palm centre at the 0.15 m floor reaches the "
                               "object's centre)", src=OURS)
    object_start_xy_m: tuple = _f((-0.68, 0.70), lo=-3.0, hi=3.0, length=2,
                                  doc="object start, on the person's left", src=OURS)
    scale_xy_m: tuple = _f((-0.66, 0.45), lo=-3.0, hi=3.0, length=2,
                           doc="weighing scale, in front of the person", src=OURS)
    final_xy_m: tuple = _f((-0.68, 0.20), lo=-3.0, hi=3.0, length=2,
                           doc="final zone, on the person's right", src=OURS)
    front_position_m: tuple = _f((-0.65, 0.45, 0.32), lo=-3.0, hi=3.0, length=3,
                                 doc="where the object is held for the screws", src=OURS)
    rest_palm_separation_m: float = _f(
        0.2, lo=0.0, hi=0.8,
        doc="palms start this far apart along y around x_o (with both feet centred Appendix B's "
        "two attractors coincide at x_o, so the rest pose opens them)", src=OURS)
    arm_joint_damping_nm_s_per_rad: float = _f(0.5, lo=0.0, hi=50.0, doc="viscous joint friction",
                                               src=OURS)
    nullspace_stiffness_nm_per_rad: float = _f(
        5.0, lo=0.0, hi=500.0, doc="null-space posture spring towards the initial posture",
        src=OURS)
    nullspace_damping_nm_s_per_rad: float = _f(1.0, lo=0.0, hi=100.0,
                                               doc="null-space joint damping", src=OURS)
    platform_joint_friction: tuple = _f(
        (2.0, 2.0, 0.05, 0.05, 0.05), lo=0.0, hi=100.0, length=5,
        doc="platform viscous friction (N·s/m, N·m·s/rad)", src=OURS)
    seed_noise: bool = _f(True, doc="draw sensor noise from the trial seed", src=OURS)
    record_replay: bool = _f(
        True, doc="store replay.npz beside each trial (fourarm replay: the initial state, "
        "every tick's physics inputs, a keyframe every 2 s; ~3.8 MB per minute of trial)",
        src=OURS)
    # a disturbance on the object (fault injection: a hand that pulls the object out of the
    # palms, a bump); none by default
    disturbance_force_n: tuple = _f(
        (0.0, 0.0, 0.0), lo=-1000.0, hi=1000.0, length=3,
        doc="external force on the object's centre (world frame) while the disturbance acts",
        src=OURS)
    disturbance_start_s: float = _f(0.0, lo=0.0, hi=1e4,
                                    doc="the disturbance acts from this trial time on ...",
                                    src=OURS)
    disturbance_min_height_m: float = _f(
        0.0, lo=0.0, hi=2.0, doc="... once the object's centre is also this high above its "
        "start (0: from the start time; > 0: 'in mid-carry')", src=OURS)
    disturbance_duration_s: float = _f(0.0, lo=0.0, hi=1e4, doc="... for this long (0: none)",
                                       src=OURS)
    faults: SensorFaultParams = field(default_factory=SensorFaultParams)
