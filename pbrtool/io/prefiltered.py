"""The prefiltered environment file: pbrtool's GGX mip chain as a tiled, mip-mapped OpenEXR
environment. Written by `pbrtool prefilter` and scene bakes, read by `pbrtool preview --ibl`
and incremental scene bakes: this module is the file's one home.

Convention (OpenEXR's envmap: texels on the face edges, DESIGN.md): mip level k of a file with
`pbrtool:levels` = L prefiltered levels holds perceptual roughness `pbrtool:roughness[k]`; levels
from L on are box-filtered copies of level L - 1 (OpenEXR needs a complete chain) and are listed
at level L - 1's roughness (1 when L > 1, 0 for a file of one level). `pbrtool:layout` is "cube"
(6 faces as a 1:6 strip) or "latlong";
`pbrtool:sh` holds the 9 x RGB SH irradiance coefficients of the source (pbrtool.io.sh_json's
convention), row-major.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pbrtool.errors import InputError
from pbrtool.ibl import envmap
from pbrtool.io.environments import read_environment_levels, write_environment_levels
from pbrtool.io.images import read_attributes

__all__ = ["PrefilteredHeader", "PrefilteredFile", "write_prefiltered", "read_prefiltered_header",
           "read_prefiltered"]


@dataclass
class PrefilteredHeader:
    levels: int  # prefiltered levels (the file's chain may be longer)
    roughness: list[float]  # perceptual roughness of each prefiltered level
    layout: str  # "cube" or "latlong"
    sh: np.ndarray | None  # [9, 3] SH irradiance coefficients, or None for files without them
    attributes: dict


@dataclass
class PrefilteredFile:
    header: PrefilteredHeader
    levels: list[np.ndarray | None]  # cube [6, w, w, 3] (or lat-long [H, W, 3]); None: not read


def write_prefiltered(path: Path, levels: Sequence[np.ndarray], layout: str, *, roughness: Sequence[float],
                      sh: np.ndarray, attributes: Mapping[str, object], half: bool = False,
                      clamp: bool = False) -> None:
    """Write prefiltered levels (cube [6, w, w, 3] or lat-long [2w, 4w, 3] arrays), atomically."""
    files = [envmap.cube_to_image(level) if layout == "cube" else level for level in levels]
    chain = max(files[0].shape[:2]).bit_length()
    roughness = [float(r) for r in roughness]
    header = {
        **attributes,
        "pbrtool:levels": len(files),
        "pbrtool:layout": layout,
        # levels below the last are box-filtered copies of it: its roughness
        "pbrtool:roughness": roughness + [roughness[-1]] * (chain - len(roughness)),
        "pbrtool:sh": np.asarray(sh, np.float64).ravel(),
    }
    write_environment_levels(path, files, layout, attributes=header, half=half, clamp=clamp)


def read_prefiltered_header(path: Path) -> PrefilteredHeader:
    """The header of a prefiltered file; InputError if it is not one."""
    path = Path(path)
    try:
        attributes = read_attributes(path)
    except OSError as problem:
        raise InputError(str(problem)) from None
    roughness = attributes.get("pbrtool:roughness")
    count = attributes.get("pbrtool:levels")
    if roughness is None or count is None:
        raise InputError(f"{path}: not written by pbrtool prefilter (no pbrtool:roughness); "
                         "make one with pbrtool prefilter ENV -o FILE")
    count = _level_count(path, count)
    roughness = _roughness(path, roughness, count)
    layout = attributes.get("pbrtool:layout", "cube")
    if layout not in ("cube", "latlong"):
        raise InputError(f"{path}: pbrtool:layout is {layout!r}, not 'cube' or 'latlong'; the file is damaged: "
                         "prefilter the environment again")
    return PrefilteredHeader(count, roughness, layout, _sh(path, attributes.get("pbrtool:sh")), attributes)


MAX_LEVELS = 32  # a 2^31 face has 32 mip levels


def _damaged(path: Path, what: str) -> InputError:
    return InputError(f"{path}: {what}; the header is damaged: prefilter the environment again")


def _level_count(path: Path, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value <= MAX_LEVELS:
        raise _damaged(path, f"pbrtool:levels is {value!r}, not a level count from 1 to {MAX_LEVELS}")
    return int(value)


def _numbers(value) -> np.ndarray:
    """An attribute's numbers as a flat float64 array; empty for a string or anything not numeric."""
    try:
        return np.asarray(value, np.float64).ravel()
    except (TypeError, ValueError):
        return np.zeros(0)


def _roughness(path: Path, value, count: int) -> list[float]:
    values = _numbers(value)
    ok = values.size >= count and np.all(np.isfinite(values[:count])) and np.all((values[:count] >= 0)
                                                                                  & (values[:count] <= 1))
    if not ok:
        raise _damaged(path, f"pbrtool:roughness should be {count} roughness values in [0, 1], not {value!r}")
    return [float(r) for r in values[:count]]


def _sh(path: Path, value) -> np.ndarray | None:
    """The 27 stored SH numbers, or None for a file from before pbrtool:sh (projected from level 0)."""
    if value is None:
        return None
    values = _numbers(value)
    if values.size != 27 or not np.all(np.isfinite(values)):
        raise _damaged(path, "pbrtool:sh should be 27 finite numbers (9 coefficients x RGB)")
    return values.reshape(9, 3)


def read_prefiltered(path: Path, wanted: set[int] | None = None,
                     header: PrefilteredHeader | None = None) -> PrefilteredFile:
    """The levels in `wanted` (every level with None) of a prefiltered file as internal cubes,
    float32 (lat-long levels 4w x 2w are resampled to cubes of face w)."""
    header = header or read_prefiltered_header(path)
    wanted = set(range(header.levels)) if wanted is None else wanted
    files = read_environment_levels(Path(path), wanted, header.levels)
    return PrefilteredFile(header, [None if f is None else _to_cube(path, f, header.layout) for f in files])


def _to_cube(path: Path, image: np.ndarray, layout: str) -> np.ndarray:
    height, width = image.shape[:2]
    if (layout == "cube" and height != 6 * width) or (layout == "latlong" and width != 2 * height):
        raise InputError(f"{path}: a {width}x{height} level is not a {layout} image, as the header says; the file is "
                         "damaged: prefilter the environment again")
    if layout == "cube":
        return envmap.image_to_cube(image)
    face = image.shape[1] // 4
    return envmap.latlong_lookup(image, envmap.unit_cube_directions(face)).reshape(6, face, face, 3).astype(np.float32)
