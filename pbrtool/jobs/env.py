"""Job: write a built-in procedural environment as an OpenEXR lat-long map."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pbrtool import __version__
from pbrtool.errors import UsageError
from pbrtool.ibl import procedural
from pbrtool.ibl.presets import PRESET_HELP, PRESET_NAMES
from pbrtool.io.images import write_exr

__all__ = ["write_preset", "PRESET_NAMES", "PRESET_HELP"]


def write_preset(preset: str, output: Path, width: int = 1024, command: str | None = None) -> np.ndarray:
    """Write the preset at `width` x `width`/2 (radiance in nits) and return the image."""
    if preset not in PRESET_NAMES:
        raise UsageError(f"unknown preset {preset!r}; choose one of {', '.join(PRESET_NAMES)}", option="PRESET")
    if width % 2 or width < 2:
        raise UsageError("the width must be even (lat-long maps are 2:1)", option="--width")
    image = procedural.PRESETS[preset](width)
    attributes = {"textureformat": "LatLong Environment", "pbrtool:version": __version__,
                  "pbrtool:command": command or f"pbrtool env {preset} --width {width}",
                  "pbrtool:units": "radiance, cd/m^2 (nits), linear Rec.709"}
    write_exr(Path(output), image, channels=["R", "G", "B"], attributes=attributes)
    return image
