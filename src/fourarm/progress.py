"""One progress bar with an ETA for the command line (stderr)."""

from __future__ import annotations

import sys
import time


def progress_bar(label: str):
    """Return ``show(done, total, extra="")`` that redraws ``label [####  ] n% ETA`` on stderr."""
    t0 = time.monotonic()

    def show(done: int, total: int, extra: str = "") -> None:
        frac = done / max(total, 1)
        el = time.monotonic() - t0
        eta = el / frac - el if frac > 0 else float("nan")
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{label} [{bar:<30}] {100 * frac:5.1f}% {extra} "
                         f"elapsed {el:5.0f} s  ETA {eta:5.0f} s")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show
