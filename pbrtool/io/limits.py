"""The largest values that the floating-point texel formats pbrtool writes can hold (one
constant per fact; plain Python, so that `pbrtool lint` can check scenes against them without
NumPy). IEEE 754 binary16 and OpenGL 4.6 sections 2.3.4.3-2.3.4.4 (unsigned 11- and 10-bit floats).
"""

from __future__ import annotations

__all__ = ["HALF_MAX", "R11F_MAX", "B10F_MAX"]

HALF_MAX = 65504.0  # (2 - 2^-10) 2^15
R11F_MAX = 65024.0  # (2 - 2^-6) 2^15, the largest 11-bit unsigned float
B10F_MAX = 64512.0  # (2 - 2^-5) 2^15, the largest 10-bit unsigned float
