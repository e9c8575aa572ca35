"""DFG table files other than EXR: an embeddable C/GLSL array and an 8-bit picture."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pbrtool.errors import InputError
from pbrtool.io.files import write_text_atomic
from pbrtool.io.images import read_image, write_exr, write_png

__all__ = ["write_dfg_exr", "read_dfg_exr", "write_dfg_header", "write_dfg_glsl", "write_dfg_png", "write_dfg_cmgen"]


def write_dfg_exr(path: Path, image: np.ndarray, attributes: Mapping[str, object], *, half: bool = False) -> None:
    """The table as OpenEXR: R, G (and B for the cloth channel), float32 or half, atomically."""
    write_exr(path, image, channels=["R", "G", "B"][: image.shape[-1]], attributes=attributes, half=half)


def read_dfg_exr(path: Path) -> np.ndarray:
    """A table written by write_dfg_exr, as float64 [N, N, C]; InputError otherwise."""
    try:
        image, spec = read_image(Path(path))
    except OSError as problem:
        raise InputError(str(problem)) from None
    if spec.get_string_attribute("pbrtool:table") != "dfg" or image.shape[0] != image.shape[1]:
        raise InputError(f"{path}: not a DFG table written by pbrtool bake-dfg")
    return image.astype(np.float64)


def write_dfg_header(path: Path, image: np.ndarray, attributes: Mapping[str, object], *, half: bool) -> None:
    """A C/C++ header: the table row by row from the
    top scanline, channels interleaved; with `half`, IEEE half bits as uint16 (as Filament embeds it)."""
    size, _, count = image.shape
    lines = [f"// {key}: {value}" for key, value in attributes.items()]
    lines += [
        "#pragma once",
        f"#define PBRTOOL_DFG_SIZE {size}",
        f"#define PBRTOOL_DFG_CHANNELS {count}",
    ]
    flat = image.astype(np.float32).ravel()
    if half:
        bits = flat.astype(np.float16).view(np.uint16)
        body = [", ".join(f"0x{b:04x}" for b in bits[i : i + 12]) for i in range(0, bits.size, 12)]
        lines.append(f"const unsigned short PBRTOOL_DFG_LUT[{flat.size}] = {{")
    else:
        body = [", ".join(f"{v:.9g}f" if not float(v).is_integer() else f"{v:.1f}f" for v in flat[i : i + 8])
                for i in range(0, flat.size, 8)]
        lines.append(f"const float PBRTOOL_DFG_LUT[{flat.size}] = {{")
    lines += ["    " + row + "," for row in body]
    lines.append("};")
    write_text_atomic(path, "\n".join(lines) + "\n")


def write_dfg_glsl(path: Path, image: np.ndarray, attributes: Mapping[str, object]) -> None:
    """A GLSL (ES 3.0 / 3.30+) include: the table as a const float array constructor, row by row
    from the top scanline, channels interleaved, with the texel layout in the comments."""
    size, _, count = image.shape
    flat = image.astype(np.float32).ravel()
    lines = [f"// {key}: {value}" for key, value in attributes.items()]
    lines += [f"const int PBRTOOL_DFG_SIZE = {size};", f"const int PBRTOOL_DFG_CHANNELS = {count};",
              f"const float PBRTOOL_DFG_LUT[{flat.size}] = float[{flat.size}]("]
    rows = [", ".join(f"{float(v):.9e}" for v in flat[i : i + 8]) for i in range(0, flat.size, 8)]
    lines += ["    " + row + ("," if k < len(rows) - 1 else "") for k, row in enumerate(rows)]
    lines.append(");")
    write_text_atomic(path, "\n".join(lines) + "\n")


def write_dfg_png(path: Path, image: np.ndarray) -> None:
    """8-bit RGB picture of the table: values x 255, clipped (a data picture, not sRGB-encoded)."""
    rgb = np.zeros(image.shape[:2] + (3,), np.float64)
    rgb[..., : image.shape[2]] = image
    write_png(path, np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8))


def write_dfg_cmgen(path: Path, image: np.ndarray, command: str) -> None:
    """The table as cmgen's `--ibl-dfg=FILE.inc` include (Filament's libs/ibl, DFG.inc): two
    comment lines, a blank line, then the half-float bits (IEEE binary16, as uint16 hex) of the
    texels row by row "in GL order" (the first row is the smallest roughness, as glTexImage2D
    uploads it to t = 0), channels interleaved (x, y[, cloth]), four texels a line."""
    size, _, count = image.shape
    bits = image.astype(np.float32).astype(np.float16).view(np.uint16).ravel()
    per_line = 4 * count
    lines = [f"// generated with: {command}", f"// DFG LUT stored as an RG16F texture, in GL order ({size}x{size}, "
             f"{'x, y, cloth' if count == 3 else 'x, y'}; pbrtool: texel centers)", ""]
    lines += ["    " + "".join(f"0x{b:04x}, " for b in bits[i : i + per_line]) for i in range(0, bits.size, per_line)]
    write_text_atomic(path, "\n".join(lines) + "\n")
