"""The one compilation policy for per-tick kernels.

A 1 kHz lockstep leaves tens of microseconds per tick for all the maths; numpy's per-call overhead on
3- to 50-element arrays alone costs more than that, so every per-tick equation is a numba kernel.
``cache=True`` keeps the compiled code next to the sources, so only the first process compiles.
Strict IEEE semantics (no fastmath) keep the offline runner and the node graph bit-identical.
"""
from numba import njit

kernel = njit(cache=True, nogil=True)
