"""Named parameters of a virtual participant, a seeded population, and TOML files.

Every range is taken from the literature collected in reference-data §5/§5b (sources in each
field's ``src``); where no figure exists we say so and give our choice.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fourarm.errors import ConfigError
from fourarm.params.fields import _f
from fourarm.params.io import _build

MODEL_NAME = "fourarm-vp"
MODEL_VERSION = "1.1"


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


def participant_from_dict(data: dict, base: ParticipantParams | None = None):
    return _build(ParticipantParams, data, "participant.", base or ParticipantParams())


def load_participant(spec: str) -> ParticipantParams:
    """``default`` or a TOML file describing one participant (any subset of the fields)."""
    if spec == "default":
        return ParticipantParams()
    path = Path(spec)
    if not path.exists():
        raise ConfigError(f"--participant {spec!r}: expected 'default', 'scripted' or a TOML "
                          "file of participant parameters")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"--participant {spec}: not valid TOML ({exc})") from None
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
