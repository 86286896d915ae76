"""Parameters: frozen dataclasses with Appendix B defaults, TOML load/save and validation."""

from fourarm.params.io import (
    load_params,
    params_from_dict,
    params_to_dict,
    params_to_json,
    params_to_toml,
)
from fourarm.params.model import (
    SIDES,
    STRATEGIES,
    ArmParams,
    CoordinationParams,
    GraspParams,
    MappingParams,
    Params,
    PlatformParams,
    SafetyParams,
    TimingParams,
)
from fourarm.params.sim import SensorFaultParams, SimParams

__all__ = [
    "SIDES", "STRATEGIES", "ArmParams", "CoordinationParams", "GraspParams", "MappingParams",
    "Params", "PlatformParams", "SafetyParams", "SensorFaultParams", "SimParams",
    "TimingParams", "load_params", "params_from_dict",
    "params_to_dict", "params_to_json", "params_to_toml",
]
