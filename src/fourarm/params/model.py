"""Every parameter of the paper (Appendix B) and of the digital twin, as frozen dataclasses.

Units are part of each field's name. Defaults are Appendix B of the paper
(``shared/paper/method.md``); where the paper is silent they come from the authors' lab code
(``shared/docs/reference-data.md`` §1-§2) and say so in ``src``. Where the printed text is
garbled, the reading we implement is written next to the value (``doc``).

Each field carries metadata: ``lo``/``hi`` (allowed closed range of the value or of every
element of a tuple), ``length`` for tuples, ``choices`` for strings, ``doc`` and ``src``.
Validation (``fourarm.params.io``) uses it; so does ``fourarm params``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from fourarm.params.fields import _f
from fourarm.params.sim import SimParams

STRATEGIES = ("U", "U+F", "C", "C+F")
SIDES = ("left", "right")


APPX_B = "Appendix B"
LAB = "lab code (reference-data §1)"


@dataclass(frozen=True)
class TimingParams:
    control_dt_s: float = _f(0.005, lo=1e-4, hi=0.1, doc="strategy period (200 Hz)", src=APPX_B)
    sensor_max_age_s: float = _f(
        0.02, lo=0.0, hi=1.0,
        doc="an observation older than this is stale: the strategy holds", src="ours (4 ticks)")


@dataclass(frozen=True)
class ArmParams:
    """Robot-side laws: eq. 3 (DS impedance), eq. 4 (orientation PD), eq. 7-8 (linear DS)."""

    damping_task_n_s_per_m: float = _f(150.0, lo=0.0, hi=2000.0, doc="d1 of eq. 3", src=APPX_B)
    damping_orthogonal_n_s_per_m: float = _f(
        150.0, lo=0.0, hi=2000.0,
        doc="d2 of eq. 3 (paper silent). Chosen = d1 as in a later LASA project: with A = 2/s the "
        "orthogonal stiffness d2*A = 300 N/m keeps the palm's sag under half the object weight "
        "(2.6 N) below 1 cm and resists screwing disturbances; eq. 3 is passive for any d2 >= 0.",
        src=LAB)
    damping_basis_min_speed_m_per_s: float = _f(
        1e-6, lo=0.0, hi=1.0, doc="below this desired speed the damping basis is kept", src=LAB)
    orientation_stiffness_nm_per_rad: tuple = _f(
        (15.0, 15.0, 15.0), lo=0.0, hi=500.0, length=3, doc="K_o of eq. 4", src=APPX_B)
    orientation_damping_nm_s_per_rad: tuple = _f(
        (2.0, 2.0, 2.0), lo=0.0, hi=100.0, length=3, doc="D_o of eq. 4", src=APPX_B)
    orientation_gain_k_omega_per_s: float = _f(5.0, lo=0.0, hi=100.0, doc="k_omega", src=APPX_B)
    orientation_error_clip_rad: float = _f(
        0.2, lo=0.0, hi=math.pi, doc="axis-angle error clipped before omega_d,zeta", src=LAB)
    attractor_gain_per_s: tuple = _f(
        (2.0, 2.0, 2.0), lo=0.0, hi=50.0, length=3, doc="A^i of eq. 7", src=APPX_B)
    attractor_offset_m: tuple = _f(
        (-0.5, 0.45, 0.2), lo=-2.0, hi=2.0, length=3,
        doc="x_o^i of eq. 8, both arms, world frame (= right robot base frame)", src=APPX_B)
    palm_normal_desired_left: tuple = _f(
        (0.0, -1.0, 0.0), lo=-1.0, hi=1.0, length=3, doc="z_o,d^L", src=APPX_B)
    palm_normal_desired_right: tuple = _f(
        (0.0, 1.0, 0.0), lo=-1.0, hi=1.0, length=3, doc="z_o,d^R", src=APPX_B)
    speed_limit_individual_m_per_s: float = _f(
        0.3, lo=0.0, hi=2.0, doc="bound on ||xdot_d|| in individual control", src=LAB)
    speed_limit_coordinated_m_per_s: float = _f(
        0.4, lo=0.0, hi=2.0, doc="bound on ||xdot_d|| in coordinated control", src=LAB)
    min_height_m: float = _f(
        0.15, lo=-1.0, hi=2.0, doc="lowest palm height (world z): attractor clipped, no descent",
        src=LAB)
    effective_mass_min_kg: float = _f(
        1.5, lo=0.01, hi=100.0,
        doc="smallest translational effective mass at the palm, 1 / max eig(J_p M^-1 J_p^T), "
        "over the 4A workspace: the mass the stability bound of eq. 3's discrete loop uses "
        "(twin: 1.64 kg at the demo trials' poses; the twin turns unstable at d1 * control_dt "
        "~ 3 kg = 2 m, so m = 1.5 kg). Set it from the real arm's model",
        src="ours (measured on the twin; tests/test_safety.py)")
    effective_inertia_min_kg_m2: float = _f(
        0.03, lo=1e-4, hi=10.0,
        doc="smallest rotational effective inertia at the palm, 1 / max eig(J_r M^-1 J_r^T) "
        "(twin: 0.034 kg·m²): the orientation loop's stability bound (eq. 4)",
        src="ours (measured on the twin)")


@dataclass(frozen=True)
class MappingParams:
    """Tele-functioning matrices of Appendix B from ranges and scalings (eqs. 8, 9, 21-23)."""

    robot_range_x_m: float = _f(0.4, lo=0.0, hi=2.0, doc="R_x", src=APPX_B)
    robot_range_y_m: float = _f(0.4, lo=0.0, hi=2.0, doc="R_y", src=APPX_B)
    robot_range_z_m: float = _f(0.3, lo=0.0, hi=2.0, doc="R_z", src=APPX_B)
    robot_range_omega_rad_s: float = _f(1.5, lo=0.0, hi=10.0, doc="R_omega", src=APPX_B)
    robot_range_squeeze_m_s: float = _f(0.3, lo=0.0, hi=2.0, doc="R_xdot", src=APPX_B)
    foot_range_x_m: float = _f(0.195, lo=1e-3, hi=1.0, doc="r_x (full span)", src=APPX_B)
    foot_range_y_m: float = _f(0.18, lo=1e-3, hi=1.0, doc="r_y (full span)", src=APPX_B)
    foot_range_pitch_deg: float = _f(48.0, lo=1.0, hi=180.0, doc="r_theta", src=APPX_B)
    foot_range_roll_deg: float = _f(40.0, lo=1.0, hi=180.0, doc="r_phi", src=APPX_B)
    foot_range_yaw_deg: float = _f(40.0, lo=1.0, hi=180.0, doc="r_psi", src=APPX_B)
    roll_deadzone_deg: float = _f(5.0, lo=0.0, hi=30.0, doc="before self-rotation", src=LAB)
    yaw_deadzone_deg: float = _f(7.0, lo=0.0, hi=30.0, doc="before squeeze velocity", src=LAB)
    deadzone_rescale: bool = _f(
        False, doc="roll and yaw gains R / (r/2 - dead zone) instead of 2R / r, so that the "
        "foot's half range reaches the robot's range despite the dead zones. Off (the printed "
        "gains): the largest omega_h is 4.297 x (20.5 - 5) deg = 1.16 rad/s < 1.5 at the roll "
        "limit and the largest xdot_h 0.859 x (25 - 7) deg = 0.27 m/s < 0.3 at the yaw limit",
        src="ours (docs/readings.md, dead zones)")
    force_scale_x: float = _f(1.0, lo=0.0, hi=10.0, doc="s_x (N per N)", src=APPX_B)
    force_scale_y: float = _f(1.0, lo=0.0, hi=10.0, doc="s_y (N per N)", src=APPX_B)
    force_scale_pitch_m: float = _f(0.2, lo=0.0, hi=10.0, doc="s_theta (N·m per N)", src=APPX_B)
    force_scale_yaw_m: float = _f(
        0.2, lo=0.0, hi=10.0,
        doc="s_psi (N·m per N). Printed 1; with 1, the 5 N·m foot limit would saturate at 5 N of "
        "grasp force, far below the 30 N task force, so we take the lab code's 0.2 (30 N -> 6 N·m, "
        "clipped at 5 N·m)", src=LAB)
    feedback_alpha_u: float = _f(1.0, lo=0.0, hi=5.0, doc="alpha of Upsilon_F^U in U", src=APPX_B)
    feedback_alpha_uf: float = _f(
        0.7, lo=0.0, hi=5.0,
        doc="alpha of Upsilon_F^U in U+F (printed 'Upsilon_p^U ... alpha = 0.7': alpha lives in "
        "Upsilon_F^U)", src=APPX_B)
    feedback_alpha_c_individual: float = _f(
        1.0, lo=0.0, hi=5.0, doc="alpha of Upsilon_F^U in C before the grasp (as U)", src=APPX_B)
    feedback_alpha_cf_individual: float = _f(
        0.7, lo=0.0, hi=5.0, doc="alpha of Upsilon_F^U in C+F before the grasp", src=APPX_B)
    feedback_alpha_c: float = _f(1.0, lo=0.0, hi=5.0, doc="alpha of Upsilon_F^C in C", src=APPX_B)
    feedback_alpha_cf: float = _f(0.7, lo=0.0, hi=5.0, doc="alpha of Upsilon_F^C in C+F",
                                  src=APPX_B)
    fetch_gain_n_per_m: float = _f(200.0, lo=0.0, hi=5000.0, doc="k of Omega_F^C (eq. 23)",
                                   src=APPX_B)
    fetch_cue_limit_n: float = _f(15.0, lo=0.0, hi=100.0, doc="bound on each cue entry", src=LAB)


@dataclass(frozen=True)
class GraspParams:
    """Grasp detection (eq. 12) and force assistance (eqs. 10-11, 17-20, Appendix B)."""

    threshold_n: float = _f(5.0, lo=0.0, hi=100.0, doc="epsilon_F of eq. 12", src=APPX_B)
    window_ticks: int = _f(10, lo=1, hi=1000, doc="n of eq. 12 (control ticks)", src=APPX_B)
    target_force_uncoordinated_n: float = _f(30.0, lo=0.0, hi=200.0, doc="F_T^U,i", src=APPX_B)
    target_force_coordinated_n: float = _f(30.0, lo=0.0, hi=200.0, doc="F_T of C+F", src=APPX_B)
    modulation_a_n: float = _f(10.0, lo=-100.0, hi=200.0, doc="a of eq. 31", src=APPX_B)
    modulation_b_n: float = _f(15.0, lo=-100.0, hi=200.0, doc="b of eq. 31", src=APPX_B)
    min_palm_separation_m: float = _f(
        0.03, lo=0.0, hi=1.0,
        doc="force only applied / squeeze only allowed while the palms are farther apart", src=LAB)


@dataclass(frozen=True)
class CoordinationParams:
    """Coordinated control (eqs. 14-25) and the switching of Figure 4."""

    center_gain_per_s: tuple = _f((3.0, 3.0, 3.0), lo=0.0, hi=50.0, length=3, doc="A_C",
                                  src=APPX_B)
    distance_gain_per_s: tuple = _f((2.0, 2.0, 2.0), lo=0.0, hi=50.0, length=3, doc="A_D",
                                    src=APPX_B)
    distance_projection: tuple = _f(
        (0.0, 1.0, 0.0), lo=0.0, hi=1.0, length=3, doc="diagonal of P (eq. 19)", src=APPX_B)
    squeeze_speed_limit_m_s: float = _f(0.3, lo=0.0, hi=2.0, doc="xdot_h,lim", src=APPX_B)
    self_rotation_limit_rad_s: float = _f(1.5, lo=0.0, hi=10.0, doc="omega_h,lim", src=APPX_B)
    dominant_foot: str = _f("right", choices=SIDES, doc="j of eq. 21-22", src=APPX_B)
    release_margin_m: float = _f(0.2, lo=0.0, hi=2.0, doc="epsilon_D = ||x_0^D|| + this",
                                 src=APPX_B)
    fetch_tolerance_m: float = _f(0.07, lo=0.0, hi=1.0, doc="epsilon_x", src=APPX_B)
    distance_latch: str = _f(
        "projected", choices=("projected", "measured"),
        doc="x_0^D of eq. 19 latched at the grasp: 'projected' = P x^D (lab code; the grasp "
        "axis stays along P's direction, where the palm normals of eq. 18 point), 'measured' "
        "= x^D as measured (the paper's words: keeps any offset of the palms across the grasp "
        "axis)", src=LAB + "; reading in docs/readings.md")
    latch_center_offset: bool = _f(
        True, doc="latch x^C - x_d^C at grasp onset so the centre does not jump (reading 8)",
        src=LAB)


@dataclass(frozen=True)
class PlatformParams:
    """Foot platform (eq. 6) and its firmware limits (reference-data §2)."""

    stiffness_printed: tuple = _f(
        (0.0, 0.0, 0.0, 3500.0, 1000.0), lo=0.0, hi=1e5, length=5,
        doc="K_M as printed (x, y, pitch, roll, yaw)", src=APPX_B)
    damping_printed: tuple = _f(
        (3.0, 5.0, 20.0, 60.0, 30.0), lo=0.0, hi=1e5, length=5,
        doc="D_M as printed", src=APPX_B)
    angular_gain_unit_n_m: float = _f(
        1e-3, lo=0.0, hi=1.0,
        doc="our reading of the printed angular gains: mN·m/rad and mN·m·s/rad, so roll/yaw "
        "springs are 3.5 / 1.0 N·m/rad (SI would exceed the 7 N·m motors within 0.12 deg). "
        "Linear gains are read as SI (N/m, N·s/m)", src="reading (reference-data §2)")
    joint_limit: tuple = _f(
        (0.0975, 0.090, math.radians(27.5), math.radians(20.5), math.radians(25.0)),
        lo=0.0, hi=2.0, length=5, doc="symmetric joint limits (m, rad)", src="authors' URDF")
    effort_limit: tuple = _f(
        (30.0, 23.5, 7.0, 7.0, 7.0), lo=0.0, hi=500.0, length=5,
        doc="motor effort limits (N, N·m)", src="authors' URDF")
    haptic_limit: tuple = _f(
        (25.0, 25.0, 5.0, 5.0, 5.0), lo=0.0, hi=500.0, length=5,
        doc="bound on the reflected torques tau_d", src=LAB)
    wall_stiffness: tuple = _f(
        (2000.0, 2000.0, 0.34 * 180 / math.pi, 0.34 * 180 / math.pi, 0.34 * 180 / math.pi),
        lo=0.0, hi=1e6, length=5, doc="virtual walls near the limits (N/m, N·m/rad)",
        src="firmware (reference-data §2)")
    wall_margin: tuple = _f(
        (0.01, 0.01, math.radians(2.0), math.radians(2.0), math.radians(2.0)),
        lo=0.0, hi=1.0, length=5, doc="walls start this far inside the limits (ours)", src="ours")

    def stiffness_si(self) -> tuple:
        """K_M in SI: N/m on x, y; N·m/rad on pitch, roll, yaw."""
        s = self.angular_gain_unit_n_m
        k = self.stiffness_printed
        return (k[0], k[1], k[2] * s, k[3] * s, k[4] * s)

    def damping_si(self) -> tuple:
        """D_M in SI: N·s/m on x, y; N·m·s/rad on the angles."""
        s = self.angular_gain_unit_n_m
        d = self.damping_printed
        return (d[0], d[1], d[2] * s, d[3] * s, d[4] * s)


@dataclass(frozen=True)
class SafetyParams:
    """What the strategy trusts and where the robots must stay (ours; the paper has no safety
    layer). A reading beyond a physical bound is not a measurement: the tick holds
    (``fourarm.strategies.safety``); a run of them, or measured motion beyond a limit, latches a
    safe stop that needs an explicit reset (libfranka's reflexes work this way)."""

    force_command_limit_n: float = _f(
        140.0, lo=0.0, hi=1000.0,
        doc="bound on ||F_R,c||: ISO/TS 15066 Table A.2, quasi-static contact with the hand and "
        "palm (the person's hands are on the object); the task needs ~30 N",
        src="ISO/TS 15066:2016 Annex A")
    torque_command_limit_nm: float = _f(
        20.0, lo=0.0, hi=200.0,
        doc="bound on ||T_R,c||: below the LWR's 38 N·m wrist joints (reference-data §3), ~7x "
        "eq. 4's torque at the 0.2 rad clip (3 N·m)", src="ours")
    palm_speed_bound_m_s: float = _f(
        3.0, lo=0.0, hi=100.0,
        doc="a measured palm speed above this is not a measurement (the LWR's joint velocity "
        "limits allow ~2 m/s at the palm)", src="ours (reference-data §3)")
    palm_angvel_bound_rad_s: float = _f(
        20.0, lo=0.0, hi=1000.0,
        doc="a measured palm angular speed above this is not a measurement (sum of the joint "
        "velocity limits: 18.6 rad/s)", src="ours (reference-data §3)")
    force_sensor_range_n: float = _f(
        600.0, lo=0.0, hi=1e5,
        doc="a processed F/T force above this is not a measurement (a typical flange F/T "
        "sensor's range, e.g. ±580 N in x, y for an ATI Mini45; the lab's sensor is not named)",
        src="ours")
    platform_speed_bound: tuple = _f(
        (5.0, 5.0, 100.0, 100.0, 100.0), lo=0.0, hi=1e4, length=5,
        doc="a platform speed above this is not a measurement (m/s, rad/s; a foot moves "
        "< 0.5 m/s, < 5 rad/s; the twin's light foot plate bounces off its end stops at up to "
        "~30 rad/s)", src="ours")
    platform_range_margin: float = _f(
        1.0, lo=0.0, hi=10.0,
        doc="a platform coordinate beyond (1 + this) x its joint limit is not a measurement "
        "(the twin's soft roll and yaw end stops give way by up to 60 % under the feet)",
        src="ours")
    workspace_min_m: tuple = _f(
        (-1.0, -0.35, 0.08), lo=-10.0, hi=10.0, length=3,
        doc="lower corner of the box the palms must stay in (world frame); z: 2 cm under the "
        "table top. The 4A demo trials stay in [-0.73, -0.46] x [0.02, 0.84] x [0.15, 0.39]",
        src="ours")
    workspace_max_m: tuple = _f(
        (-0.1, 1.25, 0.9), lo=-10.0, hi=10.0, length=3,
        doc="upper corner of the palms' box (world frame)", src="ours")
    palm_speed_fault_m_s: float = _f(
        0.6, lo=0.0, hi=10.0,
        doc="measured palm speed that, held for palm_speed_fault_ticks, stops the robots "
        "(1.5 x the 0.4 m/s coordinated speed limit; demo trials peak at 0.32 m/s)", src="ours")
    palm_speed_fault_ticks: int = _f(
        20, lo=1, hi=100000,
        doc="ticks in a row over palm_speed_fault_m_s, or chattering, that stop the robots "
        "(0.1 s)", src="ours")
    palm_chatter_m_s: float = _f(
        0.05, lo=0.0, hi=100.0,
        doc="a palm chatters when its measured velocity changes by more than this from one tick "
        "to the next, each change against the last (a sampled loop beyond its stability bound "
        "with the wrench saturated: 0.35 m/s per tick; the default loop's RMS: 0.004)",
        src="ours (measured on the twin)")
    joint_limit_margin_deg: float = _f(
        3.0, lo=0.0, hi=90.0,
        doc="a joint closer than this to its position limit stops the robots (demo trials keep "
        ">= 15 deg; a palm driven to x = -0.37 m brings the left elbow to 115 deg of 120)",
        src="ours (limits: reference-data §3)")
    joint_speed_fraction: float = _f(
        0.9, lo=0.0, hi=10.0,
        doc="a joint faster than this fraction of its velocity limit (VELOCITY_LIMITS_DEG_S) "
        "stops the robots (demo trials reach 0.65)", src="ours (limits: reference-data §3)")
    invalid_ticks_to_stop: int = _f(
        20, lo=1, hi=100000,
        doc="this many unusable samples in a row latch a safe stop (0.1 s at 200 Hz); fewer only "
        "hold", src="ours (libfranka-like reflex)")
    future_tolerance_s: float = _f(
        0.001, lo=0.0, hi=1.0,
        doc="a sample time stamped later than the tick's time by more than this is invalid",
        src="ours")


@dataclass(frozen=True)
class DelayParams:
    """A network between the feet and the robots (issue 16; none by default: then a trial is
    bit for bit the one without this layer). The strategy sees the platforms' states late,
    the platforms receive the rendered torques late; the feet feel their platforms at once."""

    platform_to_robot_s: float = _f(0.0, lo=0.0, hi=0.5,
                                    doc="delay of the platform states to the strategy",
                                    src="issue 16")
    robot_to_platform_s: float = _f(0.0, lo=0.0, hi=0.5,
                                    doc="delay of the rendered torques to the platforms",
                                    src="issue 16")
    jitter_s: float = _f(0.0, lo=0.0, hi=0.1,
                         doc="each message's extra delay, uniform in [0, jitter] (messages keep "
                         "their order, as on one TCP/DDS-reliable stream)", src="ours")
    loss_probability: float = _f(0.0, lo=0.0, hi=0.5,
                                 doc="each message is lost with this probability (the receiver "
                                 "keeps the last one)", src="ours")


TANKS = "Franken et al. 2011; Ferraguti et al. 2015b (values ours, measured on the twin)"


@dataclass(frozen=True)
class PassivityParams:
    """The passivity layer of Franken et al. (2011): four energy tanks (robot L, robot R,
    platform L, platform R), each port's command scaled so that its tank never goes below
    ``min_energy_j``; tanks share energy with their partner across the (delayed) channel
    (``fourarm.strategies.passivity``)."""

    energy_tanks: bool = _f(False, doc="apply the four tanks (off: the paper's strategies as "
                            "published)", src="paper §5 (future work)")
    robot_initial_energy_j: float = _f(
        10.0, lo=0.0, hi=1000.0,
        doc="each robot tank's energy at the start (J). Moving and lifting the object costs the "
        "arms ~8 J net in a U+F trial without delay (the left arm delivers 19 J, the right one "
        "takes in 11 J): the store lets them work", src=TANKS)
    platform_initial_energy_j: float = _f(
        3.0, lo=0.0, hi=1000.0,
        doc="each platform tank's energy at the start (J): without delay the platforms take in "
        "more than they deliver (-2.5 J net per platform over a U+F trial), so this small "
        "store bounds what a delayed rendering can give the feet beyond what they put in",
        src=TANKS)
    min_energy_j: float = _f(0.05, lo=0.0, hi=100.0,
                             doc="the level a port may not draw a tank below (J)", src=TANKS)
    max_energy_j: float = _f(
        40.0, lo=0.01, hi=10000.0,
        doc="upper bound: energy harvested above it is dissipated, so a full tank cannot let a "
        "port inject a burst later (Ferraguti 2015b)", src=TANKS)
    share_to_robots_per_s: float = _f(
        2.0, lo=0.0, hi=100.0,
        doc="each platform tank sends this fraction per second of its energy above "
        "share_level_j to robot tank i over the delayed channel (Franken 2011): what the feet "
        "put in can drive the robots", src=TANKS)
    share_to_platforms_per_s: float = _f(
        0.0, lo=0.0, hi=100.0,
        doc="the same from the robots to the platforms; 0 (ours): the robots' store is for the "
        "task, and a platform can render to the feet only what they gave it plus its own "
        "small store", src="ours")
    share_level_j: float = _f(
        3.0, lo=0.0, hi=1000.0,
        doc="a tank keeps this much before it shares (= the platforms' initial store: a "
        "platform sends the robots only what the feet put in beyond it)", src=TANKS)
    pool_rate_per_s: float = _f(
        5.0, lo=0.0, hi=1000.0,
        doc="the two tanks on one side of the network (the robots', the platforms') even out "
        "their levels at this rate, without delay (one arm harvests while the other spends: "
        "in a U+F trial the left arm delivers 19 J net, the right one takes in 11 J)",
        src="ours (measured on the twin)")


@dataclass(frozen=True)
class Params:
    """The effective parameter set of the control layer."""

    strategy: str = _f("U+F", choices=STRATEGIES, doc="U, U+F, C or C+F", src="§2.3")
    timing: TimingParams = field(default_factory=TimingParams)
    arm: ArmParams = field(default_factory=ArmParams)
    mapping: MappingParams = field(default_factory=MappingParams)
    grasp: GraspParams = field(default_factory=GraspParams)
    coordination: CoordinationParams = field(default_factory=CoordinationParams)
    platform: PlatformParams = field(default_factory=PlatformParams)
    safety: SafetyParams = field(default_factory=SafetyParams)
    delay: DelayParams = field(default_factory=DelayParams)
    passivity: PassivityParams = field(default_factory=PassivityParams)
    sim: SimParams = field(default_factory=SimParams)

    @property
    def force_assistance(self) -> bool:
        return self.strategy in ("U+F", "C+F")

    @property
    def coordination_assistance(self) -> bool:
        return self.strategy in ("C", "C+F")

    def feedback_alpha_individual(self) -> float:
        """alpha of Upsilon_F^U for this strategy (Appendix B)."""
        m = self.mapping
        return {"U": m.feedback_alpha_u, "U+F": m.feedback_alpha_uf,
                "C": m.feedback_alpha_c_individual,
                "C+F": m.feedback_alpha_cf_individual}[self.strategy]

    def feedback_alpha_coordinated(self) -> float:
        """alpha of Upsilon_F^C for this strategy (Appendix B)."""
        m = self.mapping
        return m.feedback_alpha_cf if self.strategy == "C+F" else m.feedback_alpha_c
