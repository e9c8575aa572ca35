"""SH irradiance coefficients as JSON: written by `pbrtool prefilter --sh` and scene bakes, read
by incremental scene bakes. This module is the format's one home.

Convention (Ramamoorthi and Hanrahan 2001): 3 bands, 9 real SH coefficients per channel
(pbrtool.shading.sh.BASIS gives order and normalization, and the file repeats it), of the
irradiance convolved with the clamped cosine and divided by pi, so that
diffuse = diffuseColor * sum_i c_i Y_i(n); linear Rec.709; OpenEXR's envmap frame.
Values are rounded to 9 decimals.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pbrtool import __version__
from pbrtool.errors import InputError
from pbrtool.io.files import write_text_atomic
from pbrtool.shading.sh import BASIS

__all__ = ["write_sh_json", "read_sh_json", "sh_document"]

CONVENTION = ("diffuse = diffuseColor * sum_i c_i Y_i(n); c_i = (A_l/pi) L_i with "
              "A = (pi, 2pi/3, pi/4) (Ramamoorthi and Hanrahan 2001): E(n)/pi, linear Rec.709")
FRAME = "right-handed, +Y up; lat-long center is +Z (OpenEXR envmap)"


def sh_document(coefficients: np.ndarray, command: str) -> dict:
    """The JSON document for 9 x RGB coefficients."""
    return {
        "pbrtool": {"version": __version__, "command": command},
        "convention": CONVENTION,
        "frame": FRAME,
        "basis": [{"index": i, "l": l, "m": m, "Y": formula} for i, (l, m, formula) in enumerate(BASIS)],
        "coefficients": [[round(float(v), 9) for v in row] for row in np.asarray(coefficients)],
    }


def write_sh_json(path: Path, coefficients: np.ndarray, command: str) -> None:
    """Write the coefficients [9, 3] atomically."""
    write_text_atomic(Path(path), json.dumps(sh_document(coefficients, command), indent=2) + "\n")


def read_sh_json(path: Path) -> np.ndarray:
    """The coefficients [9, 3] of a file written by write_sh_json; InputError otherwise."""
    try:
        values = np.asarray(json.loads(Path(path).read_text(encoding="utf-8"))["coefficients"], np.float64)
    except (OSError, ValueError, KeyError, TypeError) as problem:
        raise InputError(f"{path}: not an SH file written by pbrtool ({problem})") from None
    if values.shape != (9, 3):
        raise InputError(f"{path}: holds {values.shape} coefficients, not 9 x RGB")
    if not np.isfinite(values).all():
        raise InputError(f"{path}: holds coefficients that are not finite numbers (NaN or infinity)")
    return values
