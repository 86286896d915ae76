"""Field helper carrying validation metadata (range, length, choices, doc, source)."""

from dataclasses import field


def _f(default, *, lo=None, hi=None, length=None, choices=None, doc="", src=""):
    return field(
        default=default,
        metadata={"lo": lo, "hi": hi, "length": length, "choices": choices, "doc": doc, "src": src},
    )
