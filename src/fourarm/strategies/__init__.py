"""The four shared-control strategies: pure, explicit-state, no simulator."""

from fourarm.strategies.shared_control import SharedControl
from fourarm.strategies.state import (
    LEFT,
    MODE_CODES,
    MODE_NAMES,
    MODES,
    RIGHT,
    StrategyConstants,
    StrategyState,
)
from fourarm.strategies.types import Command, Observation, Telemetry

__all__ = ["LEFT", "MODES", "MODE_CODES", "MODE_NAMES", "RIGHT", "Command", "Observation",
           "SharedControl", "StrategyConstants", "StrategyState", "Telemetry"]
