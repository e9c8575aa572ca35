"""Filament's IBL folder, as `cmgen -x DIR -f ktx` writes it and `gltf_viewer --ibl DIR` loads it:
`DIR/<name>_ibl.ktx` (the GGX mip chain, a KTX 1.1 cube map), `DIR/<name>_skybox.ktx` (the
environment, one level) and `DIR/sh.txt`, where <name> is the folder's name. The SH also
travels in the IBL file's KTX key "sh" (9 lines "r g b", read by Ktx1Bundle::getSphericalHarmonics).

Conventions (checked against cmgen 1.9.25 by the tests): faces in GPU order and orientation at
texel centers (pbrtool.ibl.gpu_cube); level k of L at perceptual roughness r with
lod / (L - 1) = r (2 - r), as cmgen prefilters and Filament's shader reads; SH "irradiance,
pre-scaled base" (pbrtool.shading.sh.to_shader), what IndirectLight::Builder::irradiance(3, sh)
takes. pbrtool adds the key "pbrtool:mirror" ("1": the faces hold the environment in its own
frame, as cmgen's default mirroring gives; "0": flipped in x, as cmgen --no-mirror).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pbrtool import __version__
from pbrtool.errors import InputError, OutputError
from pbrtool.io.files import write_text_atomic
from pbrtool.io.ktx import read_ktx1, text_value, write_ktx1
from pbrtool.shading.sh import SHADER_NAMES

__all__ = ["FilamentIbl", "folder_files", "write_filament_ibl", "read_filament_ibl", "sh_text", "sh_key"]


@dataclass
class FilamentIbl:
    levels: list[np.ndarray]  # GPU faces [6, S >> k, S >> k, 3] per level
    sh: np.ndarray | None  # [9, 3] pre-scaled for the shader, or None
    mirror: bool  # True: the faces are in the environment's own frame


def folder_files(folder: Path) -> tuple[Path, Path, Path]:
    """(<name>_ibl.ktx, <name>_skybox.ktx, sh.txt) of a folder, named as cmgen names them."""
    folder = Path(folder)
    name = folder.resolve().name
    return folder / f"{name}_ibl.ktx", folder / f"{name}_skybox.ktx", folder / "sh.txt"


def sh_key(prescaled: np.ndarray) -> bytes:
    """The KTX "sh" value: 9 lines "r g b" with 6 significant digits, NUL-terminated."""
    return "".join(f"{r:g} {g:g} {b:g}\n" for r, g, b in np.asarray(prescaled)).encode("ascii") + b"\0"


def sh_text(prescaled: np.ndarray) -> str:
    """sh.txt as cmgen writes it: one "(r, g, b); // Lxx, irradiance, pre-scaled base" line each."""
    return "".join(f"({r: .15f}, {g: .15f}, {b: .15f}); // {name}, irradiance, pre-scaled base\n"
                   for (r, g, b), name in zip(np.asarray(prescaled), SHADER_NAMES))


def write_filament_ibl(folder: Path, levels: Sequence[np.ndarray], prescaled_sh: np.ndarray, *, mirror: bool,
                       pixel_format: str = "r11f_g11f_b10f", keys: Mapping[str, bytes] | None = None) -> list[Path]:
    """Write the three files (the skybox is level 0); return their paths. `keys`: more KTX
    key/values for both files (provenance)."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"{folder}: cannot create the folder: {error.strerror or error}") from None
    ibl, skybox, sh_path = folder_files(folder)
    common = {"pbrtool:version": text_value(__version__), **(keys or {}),
              "pbrtool:mirror": text_value(str(int(mirror)))}
    write_ktx1(ibl, levels, pixel_format, {"sh": sh_key(prescaled_sh), **common})
    write_ktx1(skybox, levels[:1], pixel_format, common)
    try:
        write_text_atomic(sh_path, sh_text(prescaled_sh))
    except OSError as error:
        raise OutputError(f"{sh_path}: cannot write: {error.strerror or error}") from None
    return [ibl, skybox, sh_path]


def _parse_sh(value: bytes, where: Path) -> np.ndarray:
    try:
        numbers = [float(v) for v in value.rstrip(b"\0").decode("ascii").split()]
    except (UnicodeDecodeError, ValueError):
        raise InputError(f"{where}: its \"sh\" key is not 27 numbers") from None
    if len(numbers) != 27:
        raise InputError(f"{where}: its \"sh\" key holds {len(numbers)} numbers, not 27")
    sh = np.asarray(numbers, np.float64).reshape(9, 3)
    if not np.isfinite(sh).all():
        raise InputError(f"{where}: its \"sh\" key is not 27 finite numbers")
    return sh


def read_filament_ibl(path: Path) -> FilamentIbl:
    """A Filament IBL folder (or its *_ibl.ktx file): the levels, the SH of its "sh" key."""
    path = Path(path)
    ibl = folder_files(path)[0] if path.is_dir() else path
    if not ibl.is_file():
        raise InputError(f"{path}: no {ibl.name} in it; make one with pbrtool prefilter ENV --format ktx -o {path}")
    cube = read_ktx1(ibl)
    sh = _parse_sh(cube.key_values["sh"], ibl) if "sh" in cube.key_values else None
    mirror = cube.key_values.get("pbrtool:mirror", b"1").rstrip(b"\0") != b"0"
    return FilamentIbl(cube.levels, sh, mirror)
