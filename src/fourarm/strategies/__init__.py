"""The four shared-control strategies: pure, explicit-state, no simulator."""

from fourarm.strategies.shared_control import SharedControl
from fourarm.strategies.types import (
    LEFT,
    MODES,
    RIGHT,
    Command,
    Observation,
    StrategyState,
    Telemetry,
)

__all__ = ["LEFT", "MODES", "RIGHT", "Command", "Observation", "SharedControl",
           "StrategyState", "Telemetry"]
