"""Strategy variants, one module each; every module here registers itself
(:func:`fourarm.strategies.registry.register`) when a strategy is first looked up by name.

Example (``variants/u_stiff.py``)::

    from fourarm.strategies.registry import register

    def _doubled(k):
        return k._replace(attractor_gain_per_s=2.0 * k.attractor_gain_per_s)

    register("U-stiff", base="U", adapt=_doubled, doc="U with the attractor gain A doubled")
"""
