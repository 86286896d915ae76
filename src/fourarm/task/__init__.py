"""The 4A task: metrics of eqs. 26-28 as pure functions of a trial log (no simulator)."""
