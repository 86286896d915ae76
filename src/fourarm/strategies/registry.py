"""Strategies by name: the paper's four and any variant a researcher adds.

A variant is one module in ``fourarm/strategies/variants/`` that calls :func:`register` with a
name, the paper strategy it builds on (``U``, ``U+F``, ``C`` or ``C+F``: which assistances are
on, and their parameters) and a function that changes the strategy's constants
(:class:`~fourarm.strategies.state.StrategyConstants`: gains, limits, maps, the assistance
flags). It runs in the compiled loop unchanged, because the tick reads everything it does from
those constants (``tests/test_strategies.py`` adds a toy fifth strategy and runs a trial).
A variant with a new *equation* changes the stage function of that equation (one function in
``individual.py``, ``coordinated.py``, ``arm.py`` or ``haptics.py``) behind a new flag of the
constants: the compiled tick cannot take functions as arguments and still be cached.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from typing import NamedTuple

from fourarm.errors import ConfigError
from fourarm.params.model import STRATEGIES, Params
from fourarm.strategies.state import StrategyConstants, strategy_constants


class StrategyVariant(NamedTuple):
    name: str
    base: str  # the paper strategy it builds on
    adapt: Callable[[StrategyConstants], StrategyConstants]  # constants -> constants
    doc: str


def _same(k: StrategyConstants) -> StrategyConstants:
    return k


_REGISTRY: dict[str, StrategyVariant] = {
    s: StrategyVariant(s, s, _same, f"the paper's {s}") for s in STRATEGIES}
_loaded = False


def register(name: str, base: str, adapt: Callable[[StrategyConstants], StrategyConstants],
             doc: str = "") -> StrategyVariant:
    """Register the strategy ``name``: ``base``'s constants passed through ``adapt``."""
    if base not in STRATEGIES:
        raise ConfigError(f"strategy variant {name!r}: base {base!r} is not one of "
                          f"{', '.join(STRATEGIES)}")
    if name in STRATEGIES:
        raise ConfigError(f"strategy variant {name!r}: the paper's strategies cannot be "
                          "replaced")
    v = StrategyVariant(name, base, adapt, doc)
    _REGISTRY[name] = v
    return v


def _load_variants() -> None:
    """Import every module of ``fourarm.strategies.variants`` once (each registers itself)."""
    global _loaded
    if not _loaded:
        _loaded = True
        from fourarm.strategies import variants

        for info in pkgutil.iter_modules(variants.__path__):
            importlib.import_module(f"{variants.__name__}.{info.name}")


def names() -> tuple[str, ...]:
    """Every registered strategy name, the paper's four first."""
    _load_variants()
    return tuple(_REGISTRY)


def get(name: str) -> StrategyVariant:
    """The strategy called ``name``; a ConfigError lists the registered ones."""
    _load_variants()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ConfigError(f"unknown strategy {name!r}: expected one of "
                          f"{', '.join(_REGISTRY)}") from None


def constants_for(params: Params, name: str | None = None) -> StrategyConstants:
    """The constants of strategy ``name`` (default: ``params.strategy``). A variant's
    ``params.strategy`` must be its base (its parameters are the base's)."""
    v = get(name or params.strategy)
    if params.strategy != v.base:
        raise ConfigError(f"strategy {v.name!r} builds on {v.base!r}, but the parameters are "
                          f"those of {params.strategy!r}")
    return v.adapt(strategy_constants(params))
