"""Names and size of the built-in procedural environments (the pictures are made by
`pbrtool.ibl.procedural`). Plain Python, so that commands which only check a name (lint of a
scene) need not load NumPy. One constant per fact: the preset width is part of scene cache keys.
"""

from __future__ import annotations

__all__ = ["PRESET_NAMES", "PRESET_WIDTH", "PRESET_HELP"]

PRESET_NAMES = ("studio", "sky", "white")
PRESET_WIDTH = 1024  # lat-long width of a preset used as an environment (the height is half)
PRESET_HELP = {
    "studio": "softboxes, a small hot key light, a rim strip, grey cyclorama and floor",
    "sky": "a sky near 1 with a sun of 5e4 about 1.5 degrees across, a checkered ground",
    "white": "uniform radiance 1 (for white-furnace checks)",
}
