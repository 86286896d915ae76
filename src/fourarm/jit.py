"""One switch for compiled code: ``@jit`` is ``numba.njit(cache=True)``.

Every hot function of the package (control laws, strategy tick, the participant, the closed
loop) is written once, in a style that numba compiles and Python runs. With the environment
variable ``NUMBA_DISABLE_JIT=1`` numba returns each function unchanged, so the code that
trials run can be stepped through in a debugger, as plain Python (robosuite's
``jit_decorator`` does the same). The machine code is cached on disk next to the sources.
"""

from __future__ import annotations

from numba import njit

jit = njit(cache=True)
