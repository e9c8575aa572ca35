"""Image files through OpenImageIO: the only module that imports it.

EXR output is linear, scene-referred float32 (or half); PNG output is 8-bit, already encoded
by the caller. Every write goes to a temporary file beside the target and is renamed into place,
so a failed run leaves no half-written file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from pbrtool.errors import OutputError
from pbrtool.io.files import atomic_path, ensure_room
from pbrtool.io.limits import HALF_MAX

__all__ = ["ImageWriteError", "use_threads", "write_exr", "write_png", "read_image", "read_texture", "read_attributes",
           "HALF_MAX", "draw_text"]

def oiio_error(source=None) -> str:
    """OpenImageIO's last error (of `source`, an ImageInput/ImageOutput, or global), as text even
    where a damaged file put bytes that are not UTF-8 into it (the binding would raise)."""
    try:
        message = (source.geterror() if source is not None else oiio.geterror()).strip()
    except UnicodeDecodeError:
        message = "OpenImageIO's message holds bytes from the file that are not text"
    return message or "no message"


def use_threads(count: int) -> None:
    """Let OpenImageIO, and OpenEXR's (de)compression under it, use `count` threads: a command's
    --jobs. Both default to every core, so a `--jobs 1` run would read and write on two."""
    count = max(int(count), 1)
    oiio.attribute("threads", count)
    oiio.attribute("exr_threads", count)


# room for an image's header and attributes beyond its pixels, in the space checked before writing
HEADER_ROOM = 256 << 10

class ImageWriteError(OutputError):
    """An image could not be written (the message says which file and why)."""


def _set_attribute(spec: oiio.ImageSpec, name: str, value) -> None:
    if isinstance(value, bool):
        spec.attribute(name, int(value))
    elif isinstance(value, (int, float, str)):
        spec.attribute(name, value)
    elif isinstance(value, (list, tuple, np.ndarray)):
        values = np.asarray(value)
        if values.dtype.kind in "iu":
            spec.attribute(name, oiio.TypeDesc(f"int[{values.size}]"), values.astype(np.int32).ravel().tolist())
        else:
            spec.attribute(name, oiio.TypeDesc(f"float[{values.size}]"), values.astype(np.float32).ravel().tolist())
    else:
        spec.attribute(name, str(value))


def write_exr(
    path: Path,
    image: np.ndarray,
    *,
    channels: Sequence[str] | None = None,
    attributes: Mapping[str, object] | None = None,
    half: bool = False,
) -> None:
    """Write an [H, W, C] linear image as OpenEXR (float32, or half with `half=True`), atomically;
    never one holding NaN or infinity (ImageWriteError: a value no renderer can use)."""
    image = np.ascontiguousarray(image, dtype=np.float32)
    check_finite(path, image)
    if image.ndim == 2:
        image = image[..., None]
    height, width, count = image.shape
    spec = oiio.ImageSpec(width, height, count, oiio.HALF if half else oiio.FLOAT)
    if channels is not None:
        spec.channelnames = tuple(channels)
    spec.attribute("compression", "zip")
    spec.attribute("DateTime", "")  # no capture date: same inputs give the same bytes
    for name, value in (attributes or {}).items():
        _set_attribute(spec, name, value)
    _write(Path(path), spec, image)


def check_finite(path: Path, image: np.ndarray) -> None:
    """ImageWriteError, before anything is written, if an output would hold NaN or infinity."""
    bad = int(np.count_nonzero(~np.isfinite(image)))
    if bad:
        raise ImageWriteError(f"{path}: not written: {bad} values are NaN or infinite (pbrtool's inputs were finite "
                              "or sanitized, so this is a bug: please report it with the command)")


def write_png(path: Path, image: np.ndarray) -> None:
    """Write an [H, W, C] uint8 image (already sRGB-encoded) as PNG, atomically."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    if image.ndim == 2:
        image = image[..., None]
    height, width, count = image.shape
    spec = oiio.ImageSpec(width, height, count, oiio.UINT8)
    _write(Path(path), spec, image)


def _write(path: Path, spec: oiio.ImageSpec, pixels: np.ndarray) -> None:
    ensure_room(path, pixels.nbytes + HEADER_ROOM + 16 * pixels.shape[0])
    try:
        with atomic_path(path) as temporary:
            output = oiio.ImageOutput.create(str(temporary))
            if output is None:
                raise ImageWriteError(f"{path}: no image format for this extension ({oiio_error()})")
            if not output.open(str(temporary), spec):
                message = oiio_error(output)
                raise ImageWriteError(f"{path}: cannot write: {message}")
            ok = output.write_image(pixels)
            message = oiio_error(output)
            output.close()
            del output  # release the file before it is renamed or read
            if not ok:
                raise ImageWriteError(f"{path}: cannot write: {message}")
    except OSError as error:
        if isinstance(error, OutputError):
            raise
        raise ImageWriteError(f"{path}: cannot write: {error.strerror or error}") from None


def read_image(path: Path) -> tuple[np.ndarray, oiio.ImageSpec]:
    """Read a whole image as float32 [H, W, C] and its spec (for tests and inputs)."""
    image_input = oiio.ImageInput.open(str(path))
    if image_input is None:
        raise OSError(f"{path}: cannot read it as an image: {oiio_error()}")
    try:
        spec = image_input.spec()
        pixels = image_input.read_image(oiio.FLOAT)
        if pixels is None:
            raise OSError(f"{path}: cannot read its pixels: {oiio_error(image_input)}")
        return np.asarray(pixels).reshape(spec.height, spec.width, spec.nchannels), spec
    finally:
        image_input.close()


def read_texture(path: Path) -> np.ndarray:
    """A texture's texels [H, W, C >= 3] in the file's own type: uint8 or uint16 for 8- and 16-bit
    files (so that sRGB decoding can be a table lookup), float32 otherwise; grey (and grey with
    alpha) files are spread to RGB (RGBA). OSError if unreadable."""
    image_input = oiio.ImageInput.open(str(path))
    if image_input is None:
        raise OSError(f"cannot read it as an image: {oiio_error()}")
    try:
        spec = image_input.spec()
        if spec.deep:
            raise OSError("it is a deep image; a texture is flat")
        kind = {oiio.UINT8: oiio.UINT8, oiio.UINT16: oiio.UINT16}.get(spec.format.basetype, oiio.FLOAT)
        pixels = image_input.read_image(kind)
        if pixels is None:
            raise OSError(f"cannot read its pixels: {oiio_error(image_input)}")
        texels = np.asarray(pixels).reshape(spec.height, spec.width, spec.nchannels)
    finally:
        image_input.close()
    if texels.shape[-1] < 3:
        grey = np.repeat(texels[..., :1], 3, axis=-1)
        texels = np.concatenate([grey, texels[..., 1:2]], axis=-1) if texels.shape[-1] == 2 else grey
    return texels


def read_attributes(path: Path) -> dict:
    """An image file's header attributes by name (the header only: no pixels are read)."""
    image_input = oiio.ImageInput.open(str(path))
    if image_input is None:
        raise OSError(f"{path}: cannot read it as an image: {oiio_error()}")
    try:
        return {attribute.name: attribute.value for attribute in image_input.spec().extra_attribs}
    finally:
        image_input.close()


def draw_text(image: np.ndarray, labels: Sequence[tuple[int, int, str]], size: int = 12,
              color: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0),
              outline: tuple[float, ...] | None = None) -> np.ndarray:
    """An 8-bit image [H, W, C] with text drawn at (x, y baseline) in OpenImageIO's built-in
    sans-serif font, over a one-pixel `outline` in another colour if given (so that it reads on
    any background); the pixels are otherwise unchanged."""
    pixels = np.ascontiguousarray(image, np.uint8)
    height, width, channels = pixels.shape
    buffer = oiio.ImageBuf(oiio.ImageSpec(width, height, channels, oiio.FLOAT))
    buffer.set_pixels(oiio.ROI(), pixels.astype(np.float32) / 255.0)
    offsets = [((dx, dy), outline) for dx, dy in ((1, 1), (-1, 1), (1, -1), (-1, -1))] if outline else []
    for (dx, dy), paint in [*offsets, ((0, 0), color)]:
        for x, y, text in labels:
            oiio.ImageBufAlgo.render_text(buffer, int(x) + dx, int(y) + dy, text, size, "DroidSans",
                                          tuple(paint)[:channels])
    out = np.asarray(buffer.get_pixels(oiio.FLOAT)).reshape(height, width, channels)
    return np.round(np.clip(out, 0.0, 1.0) * 255.0).astype(np.uint8)
