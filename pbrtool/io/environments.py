"""Reading environment maps (lat-long or cube, EXR or Radiance HDR) with checks, and writing
mip-mapped OpenEXR environments. OpenImageIO does the file work.

Reading checks, before and after allocating: the file opens as an image; it has 3 or 4
channels (alpha is ignored) or 1 (grey); its pixels fit in the memory limit; its shape is a
2:1 lat-long or a 1:6 cube strip (or what its `envmap` attribute says); all pixels are finite
and the map is radiance (or, with `sanitize`, what is not is replaced by 0 and counted).

Negative texels are the ringing of a sharp resize or a lossy codec (a Lanczos resize before a
DWAA encode leaves them around every bright source, down to -15 % of the source's value) when they
hold little of the map's energy: in every channel, the sum of the negative texels times their
solid angle is at most RINGING_SHARE of the positive sum (the web's lossy maps hold up to 16 %).
Such a map is kept as it is, signed: every step that uses it (convolution, SH projection,
irradiance, lookups) is linear, so the ringing's zero-mean error averages out there, where
clamping it first would add the energy it took away. Whoever writes a value a renderer shows
clamps it at 0 then. A map whose negatives hold more (a flipped sign, a difference image, an
offset black level), NaN and infinity are an error unless `sanitize`, which sets those texels to
0. 8-bit files (PNG, JPEG, ...) are display images, not radiance: they are refused unless `ldr`,
which decodes their sRGB encoding to linear (colour-science) and records that the dynamic range
is clipped to [0, 1].
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from pbrtool.errors import InputError, OutputError
from pbrtool.ibl.envmap import cube_solid_angles, latlong_solid_angles
from pbrtool.io.files import atomic_path, ensure_room
from pbrtool.io.images import HEADER_ROOM, ImageWriteError, _set_attribute, check_finite, oiio_error
from pbrtool.io.limits import HALF_MAX
from pbrtool.material.color import srgb_to_linear

__all__ = [
    "EnvironmentFileError",
    "EnvironmentFile",
    "read_environment",
    "write_environment_levels",
    "read_environment_levels",
    "DEFAULT_MEMORY_LIMIT",
    "RINGING_SHARE",
    "energy_shares",
]

RINGING_SHARE = 0.25  # negative texels holding up to this share of a channel's energy are ringing
DEFAULT_MEMORY_LIMIT = 3 << 30  # bytes of float32 RGB pixels an input may take (an 8K map is 0.4 GB)
TEXTUREFORMAT = {"latlong": "LatLong Environment", "cube": "CubeFace Environment"}


class EnvironmentFileError(InputError):
    """An environment file that cannot be used; the message says why and what to do."""


@dataclass
class EnvironmentFile:
    layout: str  # "latlong" or "cube"
    image: np.ndarray  # float32 [H, W, 3] in the file's own layout (cube: the 1:6 strip)
    replaced: int = 0  # pixels replaced by 0 with sanitize
    negative: int = 0  # texels with a negative channel, kept signed (ringing)
    most_negative: float = 0.0  # the deepest negative value
    negative_share: float = 0.0  # the largest channel's negative energy over its positive energy
    ldr: bool = False  # decoded from an 8-bit sRGB file (dynamic range clipped to [0, 1])

    def note(self, path: Path | str) -> str | None:
        """The line a reader prints about what was changed, or None."""
        notes = []
        if self.ldr:
            notes.append(f"{path}: decoded from 8-bit sRGB to linear with --ldr; its dynamic range is clipped to "
                         "[0, 1], so lights and the sun are far too dim")
        if self.negative:
            notes.append(f"{path}: {self.negative} negative texels (down to {self.most_negative:.3g}, "
                         f"{100 * self.negative_share:.2g} % of a channel's energy: ringing of a resize or a lossy "
                         "codec) used as they are")
        return "\n".join(notes) or None


def _first(mask: np.ndarray) -> str:
    y, x = np.unravel_index(int(np.flatnonzero(mask)[0]), mask.shape)
    return f"x={x}, y={y}"


def _layout(path: Path, spec, width: int, height: int) -> str:
    """The map's layout from its textureformat tag (or its shape), checked against its shape."""
    tag = spec.get_string_attribute("textureformat")
    if tag == TEXTUREFORMAT["cube"] or (not tag and height == 6 * width):
        layout = "cube"
    elif tag == TEXTUREFORMAT["latlong"] or not tag:
        layout = "latlong"
    else:
        raise EnvironmentFileError(f"{path}: textureformat {tag!r} is not an environment map")
    if layout == "latlong" and width != 2 * height:
        raise EnvironmentFileError(
            f"{path}: {width}x{height} is not a 2:1 lat-long map (nor a 1:6 cube strip); "
            "pbrtool reads OpenEXR's lat-long and cube layouts")
    if layout == "cube" and height != 6 * width:
        raise EnvironmentFileError(f"{path}: a cube map is W wide and 6 W high, not {width}x{height}")
    if width < 2 or height < 1:
        raise EnvironmentFileError(f"{path}: {width}x{height} is too small for an environment map")
    return layout


def _check_size(path: Path, spec, memory_limit: int) -> None:
    if spec.deep:
        raise EnvironmentFileError(f"{path}: a deep image (several samples per pixel) is not an environment map; "
                                   "flatten it first (oiiotool IN --flatten -o OUT)")
    width, height, channels = spec.width, spec.height, spec.nchannels
    needed = width * height * 3 * 4
    if needed > memory_limit:
        raise EnvironmentFileError(
            f"{path}: {width}x{height} needs {needed / 2**30:.1f} GiB as float RGB, more than the "
            f"{memory_limit / 2**30:.1f} GiB limit; downsample the map first (for example with oiiotool --resize)")
    if channels not in (1, 3, 4):
        raise EnvironmentFileError(f"{path}: {channels} channels; an environment is RGB, RGBA or grey")


def _is_display_image(spec) -> bool:
    """8- and 16-bit integer pixels: an encoded display image (PNG, JPEG, TIFF), not radiance."""
    return spec.format.basetype in (oiio.UINT8, oiio.INT8, oiio.UINT16, oiio.INT16)


def _read_pixels(path: Path, memory_limit: int, ldr: bool = False) -> tuple[str, np.ndarray, bool]:
    """(layout, float32 RGB pixels, decoded from sRGB) of a checked environment file."""
    image_input = oiio.ImageInput.open(str(path))
    if image_input is None:
        message = oiio_error() or "unknown format"
        raise EnvironmentFileError(f"{path}: not a readable image ({message}); use an OpenEXR or Radiance .hdr map")
    try:
        spec = image_input.spec()
        _check_size(path, spec, memory_limit)
        display = _is_display_image(spec)
        if display and not ldr:
            raise EnvironmentFileError(
                f"{path}: {8 if spec.format.basetype in (oiio.UINT8, oiio.INT8) else 16}-bit pixels "
                f"({image_input.format_name()}) are a display image, not radiance: they stop at white, so the sky, "
                "lights and sun are clipped. Use an HDR capture (OpenEXR or Radiance .hdr), or pass --ldr to "
                "decode its sRGB encoding to linear anyway")
        layout = _layout(path, spec, spec.width, spec.height)
        last = min(spec.nchannels, 3)
        pixels = image_input.read_image(0, 0, 0, last, oiio.FLOAT)
        if pixels is None:
            raise EnvironmentFileError(f"{path}: cannot read its pixels ({oiio_error(image_input)}); "
                                       "the file may be truncated")
    finally:
        image_input.close()
    image = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, last)
    if display:
        image = np.asarray(srgb_to_linear(image), dtype=np.float32)
    return layout, (np.repeat(image, 3, axis=-1) if last == 1 else image), display


def _solid_angles(layout: str, width: int, height: int, rows: slice) -> np.ndarray:
    """Solid angle of each texel of image rows `rows` (a cube strip's faces share one pattern,
    symmetric under the flips and turns that place them in the strip)."""
    if layout == "latlong":
        return latlong_solid_angles(width, height, rows)
    return np.tile(cube_solid_angles(width), (6, 1))[rows]


def energy_shares(image: np.ndarray, layout: str) -> np.ndarray:
    """Per channel, the sum of negative values times solid angle over the sum of positive ones
    (inf where a channel has negative energy and no positive), in row chunks of about 2^20 values."""
    height, width = image.shape[:2]
    positive, negative = np.zeros(image.shape[-1]), np.zeros(image.shape[-1])
    step = max(1, (1 << 20) // max(width * image.shape[-1], 1))
    for start in range(0, height, step):
        rows = slice(start, min(start + step, height))
        part = image[rows].astype(np.float64)
        omega = _solid_angles(layout, width, height, rows)[..., None]
        positive += (np.maximum(part, 0.0) * omega).sum(axis=(0, 1))
        negative -= (np.minimum(part, 0.0) * omega).sum(axis=(0, 1))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(negative > 0, negative / positive, 0.0)


def _check_pixels(path: Path, image: np.ndarray, sanitize: bool, result: EnvironmentFile) -> None:
    """Ringing kept signed; NaN, infinity and negatives that hold more than RINGING_SHARE of a
    channel's energy an error, or with `sanitize` set to 0 and counted (see the module docstring)."""
    # the common case in two passes without temporaries: finite float32 values cannot overflow a
    # float64 sum, so the sum is finite exactly when every value is
    if np.isfinite(np.sum(image, dtype=np.float64)) and (image.size == 0 or image.min() >= 0):
        return
    bad = ~np.isfinite(image).all(axis=-1)
    finite = np.where(bad[..., None], np.float32(0), image) if bad.any() else image
    negative = (finite < 0).any(axis=-1)
    shares = energy_shares(finite, result.layout) if negative.any() else np.zeros(3)
    share = float(shares.max())
    deepest = float(finite[negative].min()) if negative.any() else 0.0
    ringing = share <= RINGING_SHARE
    if not sanitize and (bad.any() or not ringing):
        problems = []
        if bad.any():
            problems.append(f"{int(bad.sum())} NaN or infinite pixels (first at {_first(bad)})")
        if not ringing:
            channel = "RGB"[int(np.argmax(shares))]
            held = "all the" if not np.isfinite(share) else f"{100 * share:.3g} % of the positive"
            problems.append(f"{int(negative.sum())} negative pixels down to {deepest:.3g} "
                            f"(first at {_first(negative)}) that hold {held} energy of channel {channel}, "
                            f"more than the {100 * RINGING_SHARE:g} % ringing can, so the map is not radiance "
                            "(a flipped sign, an offset or a difference image?)")
        raise EnvironmentFileError(f"{path}: {' and '.join(problems)}; pass --sanitize to replace them with 0")
    image[bad] = 0.0
    result.replaced = int(bad.sum())
    if ringing:
        result.negative, result.most_negative, result.negative_share = int(negative.sum()), deepest, share
    else:
        image[negative] = 0.0
        result.replaced += int(negative.sum())


def read_environment(path: Path, *, sanitize: bool = False, ldr: bool = False,
                     memory_limit: int = DEFAULT_MEMORY_LIMIT) -> EnvironmentFile:
    """Read and check one environment map; raise EnvironmentFileError with a useful message."""
    path = Path(path)
    if not path.is_file():
        raise EnvironmentFileError(f"{path}: " + ("not a regular file (a folder, device or FIFO); name an environment "
                                                 "map" if path.exists() else "no such file"))
    layout, image, ldr_file = _read_pixels(path, memory_limit, ldr)
    result = EnvironmentFile(layout, image, ldr=ldr_file)
    _check_pixels(path, image, sanitize, result)
    return result


def read_environment_levels(path: Path, wanted: set[int], count: int) -> list[np.ndarray | None]:
    """Mip levels 0 .. count-1 of a mip-mapped environment file as float32 RGB file-layout
    images; levels not in `wanted` are not read (None)."""
    image_input = oiio.ImageInput.open(str(path))
    if image_input is None:
        raise EnvironmentFileError(f"{path}: not a readable image ({oiio_error()})")
    levels = []
    try:
        for level in range(count):
            if level not in wanted:
                levels.append(None)
                continue
            if not image_input.seek_subimage(0, level):
                raise EnvironmentFileError(f"{path}: has no mip level {level}, though its header lists {count}")
            spec = image_input.spec()
            if spec.deep:
                raise EnvironmentFileError(f"{path}: a deep image is not a prefiltered environment")
            pixels = image_input.read_image(0, level, 0, 3, oiio.FLOAT)
            if pixels is None:
                raise EnvironmentFileError(f"{path}: cannot read mip level {level} ({oiio_error(image_input)})")
            levels.append(np.asarray(pixels).reshape(spec.height, spec.width, 3))
    finally:
        image_input.close()
    return levels


def _box_down(image: np.ndarray) -> np.ndarray:
    """Next OpenEXR mip level (sizes rounded down): 2 x 2 box filter, 2 x 1 where a side is 1."""
    height, width = image.shape[:2]
    fy, fx = (2 if height > 1 else 1), (2 if width > 1 else 1)
    h, w = height // fy, width // fx
    return image[: h * fy, : w * fx].reshape(h, fy, w, fx, -1).mean(axis=(1, 3))


def full_chain(levels: Sequence[np.ndarray]) -> list[np.ndarray]:
    """The given levels (file layout) followed by box-filtered copies of the last, down to 1 x 1."""
    chain = [np.asarray(level, np.float32) for level in levels]
    while chain[-1].shape[0] > 1 or chain[-1].shape[1] > 1:
        chain.append(_box_down(chain[-1]).astype(np.float32))
    return chain


def write_environment_levels(
    path: Path,
    levels: Sequence[np.ndarray],
    layout: str,
    *,
    attributes: Mapping[str, object] | None = None,
    half: bool = False,
    clamp: bool = False,
    tile: int = 64,
) -> list[np.ndarray]:
    """Write a tiled, mip-mapped OpenEXR environment (every level, down to 1 x 1), atomically.

    `levels` are file-layout images (cube: 1:6 strips); returns the whole chain written. With
    `half`, values above 65504 are an error unless `clamp`.
    """
    path = Path(path)
    chain = full_chain(levels)
    for level in chain:
        check_finite(path, level)
    if half:
        peak = max(float(level.max()) for level in chain)
        if peak > HALF_MAX:
            if not clamp:
                over = sum(int((level > HALF_MAX).any(axis=-1).sum()) for level in chain)
                raise ImageWriteError(
                    f"{path}: {over} texels exceed the half-float maximum 65504 (peak {peak:.4g}); "
                    "pass --clamp to clamp them, or drop --half: float32 output holds a sun"
                )
            chain = [np.minimum(level, HALF_MAX) for level in chain]
    # the largest the file can be (OpenEXR file layout: pixels a tile does not shrink are stored
    # raw): each tile's pixels, its 20-byte chunk header (tile x, y, level x, y, data size) and
    # its 8-byte entry in the offset table, plus room for the header
    bytes_per_value = 2 if half else 4
    tiles = sum(-(-level.shape[0] // tile) * -(-level.shape[1] // tile) for level in chain)
    ensure_room(path, sum(level.size for level in chain) * bytes_per_value + 28 * tiles + HEADER_ROOM)
    try:
        with atomic_path(path) as temporary:
            # by format, not by the name's extension: an output named without ".exr" is OpenEXR too
            output = oiio.ImageOutput.create("openexr")
            if output is None:
                raise ImageWriteError(f"{path}: cannot create an OpenEXR writer ({oiio_error()})")
            for index, level in enumerate(chain):
                spec = oiio.ImageSpec(level.shape[1], level.shape[0], 3, oiio.HALF if half else oiio.FLOAT)
                spec.tile_width = tile
                spec.tile_height = tile
                spec.channelnames = ("R", "G", "B")
                spec.attribute("compression", "zip")
                spec.attribute("DateTime", "")
                spec.attribute("textureformat", TEXTUREFORMAT[layout])
                for name, value in (attributes or {}).items():
                    _set_attribute(spec, name, value)
                mode = "create" if index == 0 else "AppendMIPLevel"
                if not output.open(str(temporary), spec, mode) or not output.write_image(np.ascontiguousarray(level)):
                    message = oiio_error(output)
                    output.close()
                    raise ImageWriteError(f"{path}: cannot write: {message}")
            output.close()
            del output
    except OSError as error:
        if isinstance(error, OutputError):
            raise
        raise ImageWriteError(f"{path}: cannot write: {error.strerror or error}") from None
    return chain
