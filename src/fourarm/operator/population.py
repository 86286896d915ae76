"""Named parameters of a virtual participant, a seeded population, and TOML files.

Every range is taken from the literature collected in reference-data §5/§5b (sources in each
field's ``src``); where no figure exists we say so and give our choice.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fourarm.errors import ConfigError
from fourarm.params.fields import _f
from fourarm.params.io import _build, read_toml

MODEL_NAME = "fourarm-vp"
MODEL_VERSION = "1.2"


OURS = "ours, chosen so that the default participant does the 4A task as a trained person " \
    "would (see docs/virtual-participant.md)"


@dataclass(frozen=True)
class ParticipantTuning:
    """The constants of the participant model's task plan, perception and legs: what the
    model's author chose where the literature gives no figure (units in the names; the
    defaults are those every trial so far ran with). Set any of them in a participant TOML
    under ``[tuning]``."""

    # grasp (approach, touch, squeeze until the grasp is felt or shown)
    grasp_clearance_m: float = _f(0.06, lo=0.0, hi=0.3,
                                  doc="pre-grasp pose: palms this far outside the faces", src=OURS)
    grasp_approach_x_max_m: float = _f(
        -0.35, lo=-1.0, hi=0.0, doc="the approach passes in front of the object: palm x at "
        "most this (world)", src=OURS)
    grasp_squeeze_start_m: float = _f(0.02, lo=0.0, hi=0.1,
                                      doc="how far inside the faces the palms aim at a new grasp",
                                      src=OURS)
    grasp_above_centre_m: float = _f(
        0.015, lo=0.0, hi=0.1, doc="palms a little above the object's centre: edges clear the "
        "supports", src=OURS)
    grasp_touch_gap_m: float = _f(0.01, lo=0.0, hi=0.1,
                                  doc="seen gap at which both palms count as touching", src=OURS)
    grasp_touch_timeout_s: float = _f(2.5, lo=0.1, hi=30.0,
                                      doc="squeeze anyway after touching this long", src=OURS)
    grasp_touch_aim_m: float = _f(0.003, lo=0.0, hi=0.05,
                                  doc="while touching, palms aim this far outside the faces",
                                  src=OURS)
    grasp_felt_threshold_n: float = _f(
        4.0, lo=0.0, hi=100.0, doc="outward push on each foot felt as 'grasped' (individual "
        "mapping)", src=OURS)
    grasp_felt_duration_s: float = _f(0.2, lo=0.0, hi=5.0,
                                      doc="how long the grasp must be felt", src=OURS)
    grasp_squeeze_wait_s: float = _f(1.5, lo=0.0, hi=30.0,
                                     doc="squeezing this long without a grasp: squeeze harder",
                                     src=OURS)
    grasp_squeeze_rate_m_s: float = _f(0.03, lo=0.0, hi=1.0,
                                       doc="how fast the squeeze target deepens then", src=OURS)
    squeeze_max_m: float = _f(0.12, lo=0.0, hi=0.5, doc="deepest squeeze target", src=OURS)
    squeeze_min_m: float = _f(0.015, lo=0.0, hi=0.1,
                              doc="shallowest squeeze target while relaxing a stable grasp",
                              src=OURS)
    squeeze_yaw_max_ranges: float = _f(
        1.5, lo=0.0, hi=5.0, doc="largest squeeze yaw, in multiples of the yaw range", src=OURS)
    released_close_rate_deg_s: float = _f(
        10.0, lo=0.0, hi=200.0, doc="closing with yaw while regrasping in released mode",
        src=OURS)
    released_alarm_rate_deg_s: float = _f(
        20.0, lo=0.0, hi=200.0, doc="closing with yaw when the display shows 'released' "
        "while holding", src=OURS)
    # seen slip (the object's height relative to the palms)
    slip_filter_s: float = _f(0.0975, lo=0.001, hi=5.0,
                              doc="time constant of the seen-slip low-pass", src=OURS)
    slip_window_s: float = _f(0.5, lo=0.01, hi=5.0, doc="window of the seen slip rate",
                              src=OURS)
    slip_rate_threshold_m_s: float = _f(0.01, lo=0.0, hi=1.0,
                                        doc="seen downward slip rate that means 'slipping'",
                                        src=OURS)
    slip_squeeze_rate_m_s: float = _f(0.04, lo=0.0, hi=1.0,
                                      doc="squeeze deepening while slipping", src=OURS)
    slip_yaw_rate_deg_s: float = _f(10.0, lo=0.0, hi=200.0,
                                    doc="squeeze yaw increase while slipping", src=OURS)
    relax_squeeze_rate_m_s: float = _f(0.002, lo=0.0, hi=1.0,
                                       doc="effort economy: squeeze relaxing while stable",
                                       src=OURS)
    relax_yaw_rate_deg_s: float = _f(0.3, lo=0.0, hi=100.0,
                                     doc="squeeze yaw relaxing while stable", src=OURS)
    # carrying and placing
    carry_lift_m: float = _f(0.08, lo=0.0, hi=0.5,
                             doc="lift from a support before moving across", src=OURS)
    carry_far_m: float = _f(0.05, lo=0.0, hi=1.0,
                            doc="horizontal distance beyond which a carry lifts first",
                            src=OURS)
    carry_support_margin_m: float = _f(0.03, lo=0.0, hi=0.5,
                                       doc="the object counts as on a support below the goal "
                                       "height plus this", src=OURS)
    move_extra_s: float = _f(0.5, lo=0.0, hi=10.0, doc="time added to each carry move",
                             src=OURS)
    carry_replan_tolerance_m: float = _f(0.03, lo=0.0, hi=0.5,
                                         doc="the object reached the first move's end", src=OURS)
    carry_arrival_tolerance_m: float = _f(0.02, lo=0.0, hi=0.5,
                                          doc="the object reached the goal", src=OURS)
    carry_settle_s: float = _f(0.3, lo=0.0, hi=10.0,
                               doc="at the goal this long: the sub-task is done", src=OURS)
    place_above_m: float = _f(0.04, lo=0.0, hi=0.5,
                              doc="the approach pose above the scale or the final zone", src=OURS)
    place_clearance_m: float = _f(0.002, lo=0.0, hi=0.05,
                                  doc="aim this high above the support when placing", src=OURS)
    # screwing
    screw_angle_tolerance_deg: float = _f(8.0, lo=0.0, hi=45.0,
                                          doc="roll error within which the hands screw",
                                          src=OURS)
    screw_roll_gain_per_s: float = _f(2.0, lo=0.0, hi=50.0,
                                      doc="roll rate commanded per rad of roll error", src=OURS)
    screw_roll_rate_max_rad_s: float = _f(1.2, lo=0.0, hi=10.0,
                                          doc="largest roll rate commanded", src=OURS)
    screw_anticipation_squeeze_m: float = _f(
        0.02, lo=0.0, hi=0.1, doc="anticipatory grip before a screw: squeeze deeper",
        src="people raise the grip force before a self-generated load (Flanagan & Wing 1993)")
    screw_anticipation_yaw_deg: float = _f(
        4.0, lo=0.0, hi=45.0, doc="... and add squeeze yaw",
        src="Flanagan & Wing 1993 (the amount is ours)")
    screw_key_frequency_hz: float = _f(1.0, lo=0.0, hi=10.0,
                                       doc="rate of the key's alternating torque", src=OURS)
    # releasing, losing, weighing, resting
    release_open_m: float = _f(0.09, lo=0.0, hi=0.5, doc="first opening beyond the faces",
                               src=OURS)
    release_open_rate_m_s: float = _f(0.05, lo=0.0, hi=1.0,
                                      doc="further opening while the palms do not come off",
                                      src=OURS)
    release_open_delay_s: float = _f(1.0, lo=0.0, hi=10.0, doc="... starting this late",
                                     src=OURS)
    release_open_max_m: float = _f(0.25, lo=0.0, hi=1.0, doc="widest opening", src=OURS)
    release_gap_m: float = _f(0.03, lo=0.0, hi=0.5,
                              doc="seen gap on both sides: the object is released", src=OURS)
    lost_gap_m: float = _f(0.03, lo=0.0, hi=0.5,
                           doc="seen gap on one side: the object is no longer held", src=OURS)
    lost_drop_m: float = _f(0.06, lo=0.0, hi=0.5,
                            doc="the object this far below the palms: no longer held", src=OURS)
    # noticing no progress (v1.2)
    stall_s: float = _f(
        8.0, lo=0.5, hi=300.0, doc="no progress this long (no step or screw done, no mode "
        "or grasp-stage change, the object seen to move less than stall_move_m): try another way",
        src="ours, chosen so that a person's patience outlasts a slow careful move (the "
        "longest Fitts move is ~3 s) but not a hopeless one")
    open_centre_margin_m: float = _f(
        0.16, lo=0.0, hi=0.5, doc="while opening with yaw after a lost grasp, the palms' "
        "centre is kept this far inside the feet's reach along y, so that both palms can be "
        "fetched (half the opening at which fetching shows, learned in training)", src=OURS)
    stall_move_m: float = _f(0.02, lo=0.0, hi=0.5,
                             doc="the seen object moving this far counts as progress", src=OURS)
    weigh_reading_kg: float = _f(0.1, lo=0.0, hi=10.0,
                                 doc="a scale reading above this counts as weighing", src=OURS)
    weigh_stable_s: float = _f(1.0, lo=0.0, hi=30.0, doc="reading the scale this long",
                               src=OURS)
    rest_tolerance_m: float = _f(0.03, lo=0.0, hi=0.5,
                                 doc="palms this close to the rest pose: the trial is done",
                                 src=OURS)
    # visual correction of the equilibrium command
    coordinated_gain_per_skill: float = _f(
        2.0, lo=0.0, hi=20.0, doc="coordinated: correction gain (1 + g skill) per second",
        src=OURS)
    lead_limit_m: float = _f(0.04, lo=0.0, hi=0.5,
                             doc="coordinated: no further push while the foot leads the palms "
                             "by this much", src=OURS)
    correction_gain_per_skill: float = _f(1.5, lo=0.0, hi=20.0,
                                          doc="individual: correction gain (g skill) per second",
                                          src=OURS)
    correction_max_m: float = _f(0.05, lo=0.0, hi=0.5, doc="largest visual correction",
                                 src=OURS)
    sideways_m: float = _f(0.03, lo=0.0, hi=0.5,
                           doc="the dominant palm this far from its goal along y: the other "
                           "foot lags (bipedal transport)", src=OURS)
    centre_limit_fraction: float = _f(0.9, lo=0.1, hi=1.0,
                                      doc="coordinated centre command within this fraction of "
                                      "the platform's joint limits", src=OURS)
    fitts_target_width_m: float = _f(0.02, lo=0.001, hi=0.5,
                                     doc="target width W of the moves' Fitts time", src=OURS)
    move_time_factor: float = _f(2.0, lo=0.1, hi=10.0,
                                 doc="a move lasts this many Fitts times (a slow, careful move)",
                                 src=OURS)
    visual_noise_m: float = _f(0.001, lo=0.0, hi=0.05,
                               doc="std of the seen positions' slowly varying error", src=OURS)
    visual_noise_correlation_s: float = _f(0.2, lo=0.001, hi=10.0,
                                           doc="its AR(1) correlation time", src=OURS)
    # legs
    leg_stiffness_cap: tuple = _f(
        (2500.0, 2500.0, 60.0, 40.0, 25.0), lo=0.0, hi=1e5, length=5,
        doc="stiffness cap at rest per joint group, times (1 + the gain at MVC)", src=OURS)
    leg_damping_time_s: tuple = _f((0.03, 0.03, 0.01, 0.01, 0.01), lo=0.0, hi=1.0, length=5,
                                   doc="leg damping D = c K per joint group", src=OURS)
    ankle_damping_cap: float = _f(0.8, lo=0.0, hi=100.0,
                                  doc="N·m·s/rad: keeps the 200 Hz foot loop well damped",
                                  src=OURS)
    yaw_command_beyond_deg: float = _f(10.0, lo=0.0, hi=90.0,
                                       doc="how far past its range the yaw command may aim",
                                       src=OURS)
    yaw_stiffening_scale_deg: float = _f(3.0, lo=0.1, hi=45.0,
                                         doc="e-folding angle of the passive stiffening beyond "
                                         "the anatomical yaw range", src=OURS)
    yaw_stiffening_nm: float = _f(0.5, lo=0.0, hi=100.0, doc="its torque scale", src=OURS)
    noise_floor_scale: tuple = _f((1.0, 1.0, 0.1, 0.1, 0.1), lo=0.0, hi=10.0, length=5,
                                  doc="force_noise_floor_n per joint group (N, N·m)", src=OURS)
    fatigue_recruitment_per_s: float = _f(10.0, lo=0.0, hi=1000.0,
                                          doc="L_D of the three-compartment model",
                                          src="Xia & Frey Law 2008")
    fatigue_relaxation_per_s: float = _f(10.0, lo=0.0, hi=1000.0,
                                         doc="L_R of the three-compartment model",
                                         src="Xia & Frey Law 2008")
    fatigue_rest_recovery_factor: float = _f(15.0, lo=1.0, hi=100.0,
                                             doc="recovery r times faster at rest",
                                             src="Looft et al. 2018")


@dataclass(frozen=True)
class ParticipantParams:
    name: str = _f("default", doc="label written to metrics.json")
    strength_scale: float = _f(1.0, lo=0.3, hi=2.0, doc="multiplies every MVC below",
                               src="women ~0.72 x men (knee MVC, ref-data §5b)")
    mvc_foot: tuple = _f(
        (150.0, 300.0, 48.0, 30.0, 15.0), lo=1.0, hi=2000.0, length=5,
        doc="maximal force at the platform joints x, y (N: hip ab/adduction, knee) and pitch, "
        "roll, yaw (N·m: ankle dorsiflexion, eversion, internal rotation)",
        src="ref-data §5b: adductor squeeze ~250 N, knee ~360-500 N fore-aft, dorsiflexion 48, "
        "eversion 30 N·m; tibial rotation 15-35 N·m (unverified; we take the low end)")
    fitts_a_s: float = _f(0.30, lo=0.0, hi=2.0, doc="Fitts intercept (foot)",
                          src="foot MT ~2.3x hand (Springer & Siebes 1996)")
    fitts_b_s_per_bit: float = _f(0.22, lo=0.01, hi=2.0, doc="Fitts slope (foot)",
                                  src="hand ~0.1 s/bit x 2.3 (Springer & Siebes 1996)")
    motor_noise_k: float = _f(0.03, lo=0.0, hi=0.2, doc="signal-dependent noise coefficient",
                              src="force CV 1-5 % (Slifkin & Newell 1999)")
    force_noise_floor_n: float = _f(0.3, lo=0.0, hi=10.0, doc="constant force noise (N, N·m/10)",
                                    src="ours")
    visual_delay_s: float = _f(0.12, lo=0.0, hi=0.5, doc="visual feedback delay",
                               src="90-150 ms (ref-data §5)")
    proprio_delay_s: float = _f(0.06, lo=0.0, hi=0.3, doc="proprioceptive delay",
                                src="~60 ms (Cross et al. 2019)")
    planning_period_s: float = _f(
        0.02, lo=0.005, hi=0.1,
        doc="period of the planning layer (vision, task plan, equilibrium command), rounded to "
        "whole control periods; the legs' impedance, noise and fatigue run every control tick",
        src="visuomotor corrections are intermittent at ~2-10 Hz (Miall, Weir & Stein 1993; "
        "Loram et al. 2011); 50 Hz is above that, so the layer is continuous in effect (ours)")
    reaction_time_s: float = _f(0.38, lo=0.1, hi=1.5, doc="decision to act on a seen event",
                                src="foot brake reaction 0.32-0.45 s")
    fatigue_scale: float = _f(1.0, lo=0.2, hi=5.0, doc="multiplies the F rates",
                              src="inter-subject spread (ours)")
    fatigue_ankle_per_s: tuple = _f((0.00589, 0.00058), lo=0.0, hi=1.0, length=2,
                                    doc="F, R of the ankle", src="Frey-Law et al. 2012, Table 1")
    fatigue_hip_knee_per_s: tuple = _f((0.0150, 0.00149), lo=0.0, hi=1.0, length=2,
                                       doc="F, R of the knee (used for x, y)",
                                       src="Frey-Law et al. 2012, Table 1")
    dominant_leg: str = _f("right", choices=("left", "right"), doc="leading leg",
                           src="~90 % right-footed")
    bipedal_lag_s: float = _f(0.25, lo=0.0, hi=1.5,
                              doc="non-dominant foot's lag in side-by-side transport",
                              src="paper §5.1 reports an important lag; no figure (ours)")
    persistence_s: float = _f(4.0, lo=0.0, hi=60.0,
                              doc="time constant of the non-dominant foot's motion after the "
                              "switch to one-foot control", src="paper §5.1 (ours)")
    yaw_range_deg: float = _f(16.0, lo=4.0, hi=40.0, doc="internal foot rotation range",
                              src="16 +- 4 deg (Siegler et al. 1988)")
    leg_stiffness: tuple = _f((2500.0, 2500.0, 30.0, 15.0, 8.0), lo=0.0, hi=1e5, length=5,
                              doc="relaxed leg/ankle stiffness at the platform joints",
                              src="ankle 20-50 N·m/rad, about half in inversion (Weiss 1988)")
    stiffness_gain_at_mvc: float = _f(10.0, lo=0.0, hi=50.0,
                                      doc="stiffness rises ~10x from rest to MVC",
                                      src="Weiss, Hunter & Kearney 1988")
    skill: float = _f(0.8, lo=0.1, hi=1.0, doc="visual-correction gain and accuracy (trained)",
                      src="ours")
    screw_time_s: tuple = _f((10.0, 20.0), lo=1.0, hi=120.0, length=2,
                             doc="range of time per screw", src="ref-data §5b")
    screw_torque_nm: float = _f(0.5, lo=0.0, hi=10.0,
                                doc="net reaction torque of the two hands on the object while "
                                "screwing (the hands cancel most of the key's 4.5-8 N·m)",
                                src="ours, from ref-data §5b")
    screw_push_n: float = _f(8.0, lo=0.0, hi=100.0, doc="net push along the screw axis",
                             src="ours")
    tuning: ParticipantTuning = field(default_factory=ParticipantTuning)


NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9 _.+-]{0,63}")


def participant_from_dict(data: dict, base: ParticipantParams | None = None):
    """A participant from a dict of fields (any subset); ConfigError names a bad key. The
    name labels files, plots and tables: letters, digits, space, ``_ . + -``, 64 at most."""
    pp = _build(ParticipantParams, data, "participant.", base or ParticipantParams())
    if not NAME_PATTERN.fullmatch(pp.name):
        raise ConfigError(f"participant.name = {pp.name!r}: use letters, digits, spaces and "
                          "_ . + - only (at most 64, starting with a letter or digit)")
    return pp


def load_participant(spec: str) -> ParticipantParams:
    """``default`` or a TOML file describing one participant (any subset of the fields)."""
    if spec == "default":
        return ParticipantParams()
    path = Path(spec)
    if not path.exists():
        raise ConfigError(f"--participant {spec!r}: expected 'default', 'scripted' or a TOML "
                          "file of participant parameters")
    data = read_toml(path, "--participant")
    data.setdefault("name", path.stem)
    return participant_from_dict(data)


def participant_label(index: int) -> str:
    """The label of the ``index``-th participant of a study (0-based): P01, P02, ..."""
    return f"P{index + 1:02d}"


def draw_population(n: int, seed: int) -> list[ParticipantParams]:
    """n participants drawn from seeded ranges around the typical adult (literature ranges)."""
    rng = np.random.default_rng([seed, 7919])
    base = ParticipantParams()
    out = []
    for k in range(n):
        u = rng.uniform
        out.append(dataclasses.replace(
            base,
            name=participant_label(k),
            strength_scale=float(u(0.75, 1.25)),
            fitts_a_s=float(u(0.2, 0.4)),
            fitts_b_s_per_bit=float(u(0.15, 0.3)),
            motor_noise_k=float(u(0.01, 0.05)),
            visual_delay_s=float(u(0.10, 0.15)),
            proprio_delay_s=float(u(0.05, 0.07)),
            reaction_time_s=float(u(0.32, 0.45)),
            fatigue_scale=float(u(0.7, 1.4)),
            dominant_leg="right" if rng.uniform() < 0.9 else "left",
            bipedal_lag_s=float(u(0.1, 0.4)),
            persistence_s=float(u(2.0, 8.0)),
            yaw_range_deg=float(np.clip(rng.normal(16.0, 4.0), 8.0, 24.0)),
            skill=float(u(0.6, 1.0)),
        ))
    return out
