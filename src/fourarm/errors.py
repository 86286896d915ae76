"""One exception hierarchy for the whole package."""


class FourArmError(Exception):
    """Base class of every error fourarm raises on purpose."""


class ConfigError(FourArmError, ValueError):
    """A configuration file, key or value is invalid. The message names the key,
    the value and what is allowed."""


class SimulationError(FourArmError, RuntimeError):
    """The digital twin cannot be built or stepped as asked (e.g. a control period that is
    not a whole number of physics steps)."""
