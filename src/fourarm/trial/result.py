"""What one trial produced: its parameters, log and metrics."""

from __future__ import annotations

from dataclasses import dataclass

from fourarm.params import Params


@dataclass
class TrialResult:
    params: Params
    seed: int
    participant: str
    log: dict
    metrics: dict
    wall_s: float
    recording: object = None  # fourarm.sim.replay.Recording: what replays the trial exactly
