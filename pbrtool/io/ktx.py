"""KTX 1.1 and KTX 2.0 cube maps: writer and reader, for engine outputs (no maintained Python
library writes KTX; this is the container only, small on purpose).

KTX 1.1 (Khronos, "KTX File Format Specification", version 1.1): section 2 "File Structure":
a 12-byte identifier, the endianness word 0x04030201, glType, glTypeSize, glFormat,
glInternalFormat, glBaseInternalFormat, pixelWidth, pixelHeight, pixelDepth,
numberOfArrayElements, numberOfFaces, numberOfMipmapLevels, bytesOfKeyValueData (2.1-2.14);
key/value pairs, each `keyAndValueByteSize` then the NUL-terminated key and the value, padded to
4 bytes (2.15-2.16); then per mip level `imageSize` (the bytes of one face, for a cube map that is
not an array) and the six faces, each row padded to 4 bytes (GL_UNPACK_ALIGNMENT 4) and each face
padded to 4 bytes (cubePadding, 2.17-2.20). glFormat and glBaseInternalFormat are the unsized
format (GL_RGB, GL_RGBA).

One departure from the text, for the reader users run: KTX 1.1 (2.2-2.3) asks packed
GL_R11F_G11F_B10F to be written with glType GL_UNSIGNED_INT_10F_11F_11F_REV (0x8C3B) and
glTypeSize 4. Filament's reader (libs/ktxreader Ktx1Reader, toPixelDataType) knows that pixel
type only as 0x8C3A in glType, what cmgen writes, and a file with 0x8C3B aborts the engine when
the cube is uploaded (Texture::setImage: "internal format=29 and {format=4, type=15} is not
supported"). So glType is 0x8C3A and glTypeSize 1, as cmgen writes them; the texels are the same,
and readers that follow glInternalFormat (this module's, OpenGL's) read them as before.

KTX 2.0 (Khronos, "KTX File Format Specification", version 2.0): section 3 "File Structure":
identifier, vkFormat, typeSize, pixelWidth, pixelHeight, pixelDepth, layerCount, faceCount,
levelCount, supercompressionScheme (3.1-3.9); the index of the data format descriptor, the
key/value data and the supercompression data (3.10); the level index, one (byteOffset,
byteLength, uncompressedByteLength) per level (3.11); the data format descriptor (3.12, a
Khronos Basic Data Format Descriptor Block, Khronos Data Format Specification 1.3 section 5);
key/value data (3.13, `KTXwriter`); mip levels stored from the smallest to the largest, each
aligned to lcm(texel block size, 4) (3.15-3.16), faces in order within a level, no row padding.

Faces are in GPU order and orientation (pbrtool.ibl.gpu_cube): +X, -X, +Y, -Y, +Z, -Z, row 0 first.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pbrtool.errors import InputError, OutputError
from pbrtool.io.files import atomic_path
from pbrtool.io.limits import B10F_MAX, HALF_MAX

__all__ = ["KTX1_FORMATS", "KTX2_FORMATS", "KtxCube", "write_ktx1", "read_ktx1", "write_ktx2", "read_ktx2",
           "encode_r11g11b10f", "decode_r11g11b10f", "format_limit", "text_value"]

KTX1_IDENTIFIER = b"\xabKTX 11\xbb\r\n\x1a\n"
KTX2_IDENTIFIER = b"\xabKTX 20\xbb\r\n\x1a\n"

# OpenGL enums (glcorearb.h)
GL_RGB, GL_RGBA = 0x1907, 0x1908
GL_FLOAT, GL_HALF_FLOAT = 0x1406, 0x140B
GL_R11F_G11F_B10F, GL_RGB16F, GL_RGBA16F, GL_RGB32F, GL_RGBA32F = 0x8C3A, 0x881B, 0x881A, 0x8815, 0x8814


@dataclass(frozen=True)
class _Ktx1Format:
    gl_type: int
    type_size: int
    gl_format: int
    internal: int
    channels: int
    texel_bytes: int


KTX1_FORMATS = {
    # glType and glTypeSize as Filament's reader takes them (see above), not KTX 1.1's 0x8C3B and 4
    "r11f_g11f_b10f": _Ktx1Format(GL_R11F_G11F_B10F, 1, GL_RGB, GL_R11F_G11F_B10F, 3, 4),
    "rgb16f": _Ktx1Format(GL_HALF_FLOAT, 2, GL_RGB, GL_RGB16F, 3, 6),
    "rgba16f": _Ktx1Format(GL_HALF_FLOAT, 2, GL_RGBA, GL_RGBA16F, 4, 8),
    "rgb32f": _Ktx1Format(GL_FLOAT, 4, GL_RGB, GL_RGB32F, 3, 12),
}
# VkFormat values (vulkan_core.h): VK_FORMAT_R16G16B16A16_SFLOAT, VK_FORMAT_R32G32B32A32_SFLOAT
KTX2_FORMATS = {"rgba16f": (97, 2), "rgba32f": (109, 4)}



def format_limit(name: str) -> float:
    """The largest value a pixel format holds (float32: the float32 maximum)."""
    if name == "r11f_g11f_b10f":
        return B10F_MAX  # the blue channel's limit binds first
    return HALF_MAX if name.endswith("16f") else float(np.finfo(np.float32).max)


@dataclass
class KtxCube:
    """A cube map read from a KTX file: header fields, key/values and float32 levels [6, S, S, C]."""

    header: dict
    key_values: dict[str, bytes]
    levels: list[np.ndarray] = field(default_factory=list)


def _unsigned_float_bits(values: np.ndarray, mantissa_bits: int) -> np.ndarray:
    """Unsigned small floats (5-bit exponent, bias 15; OpenGL 4.6 sections 2.3.4.3-2.3.4.4), rounded
    to nearest even; negative values and NaN become 0, values above the maximum the maximum.

    Normal values are rounded on the float64 bits (IEEE 754 binary64: exponent bias 1023, 52
    mantissa bits): rebiased to 15, their mantissa shifted right by 52 - m with round-to-nearest-even;
    a carry out of the mantissa raises the exponent field, as the format needs. Below 2^-14 the
    value is a denormal, m / 2^m x 2^-14: its bits are rint(v 2^(14 + m)), which gives the
    smallest normal, 1 << m, where it rounds up to it."""
    shape = np.shape(values)
    v = np.nan_to_num(np.array(values, np.float64).reshape(-1), nan=0.0, posinf=np.inf, neginf=0.0)
    scale = float(1 << mantissa_bits)
    maximum = (2.0 - 1.0 / scale) * 2.0**15
    np.clip(v, 0.0, maximum, out=v)
    shift = 52 - mantissa_bits
    bits = v.view(np.uint64) - np.uint64((1023 - 15) << 52)  # wraps for denormals, which are replaced below
    bits += np.uint64((1 << (shift - 1)) - 1) + ((bits >> np.uint64(shift)) & np.uint64(1))
    bits >>= np.uint64(shift)
    denormal = v < 2.0**-14
    if denormal.any():
        bits[denormal] = np.rint(v[denormal] * 2.0 ** (14 + mantissa_bits)).astype(np.uint64)
    return bits.astype(np.uint32).reshape(shape)


def encode_r11g11b10f(rgb: np.ndarray) -> np.ndarray:
    """uint32 words of GL_R11F_G11F_B10F texels: R in bits 0-10, G in 11-21, B in 22-31."""
    rgb = np.asarray(rgb)
    r = _unsigned_float_bits(rgb[..., 0], 6)
    g = _unsigned_float_bits(rgb[..., 1], 6)
    b = _unsigned_float_bits(rgb[..., 2], 5)
    return (r | (g << 11) | (b << 22)).astype(np.uint32)


def _unsigned_float_values(bits: np.ndarray, mantissa_bits: int) -> np.ndarray:
    exponent = (bits >> mantissa_bits) & 0x1F
    mantissa = (bits & ((1 << mantissa_bits) - 1)).astype(np.float64) / (1 << mantissa_bits)
    return np.where(exponent == 0, mantissa * 2.0**-14, (1.0 + mantissa) * 2.0 ** (exponent.astype(np.float64) - 15))


def decode_r11g11b10f(words: np.ndarray) -> np.ndarray:
    """float32 RGB of GL_R11F_G11F_B10F words."""
    w = np.asarray(words, np.uint32)
    return np.stack([_unsigned_float_values(w & 0x7FF, 6), _unsigned_float_values((w >> 11) & 0x7FF, 6),
                     _unsigned_float_values((w >> 22) & 0x3FF, 5)], axis=-1).astype(np.float32)


def _face_bytes(face: np.ndarray, fmt: _Ktx1Format) -> bytes:
    """One face's texels, each row padded to 4 bytes (KTX 1.1 section 2.19)."""
    size = face.shape[0]
    if fmt.internal == GL_R11F_G11F_B10F:
        rows = encode_r11g11b10f(face[..., :3]).astype("<u4")
    else:
        pixels = face[..., :3]
        if fmt.channels == 4:
            pixels = np.concatenate([pixels, np.ones(face.shape[:2] + (1,), face.dtype)], axis=-1)
        rows = pixels.astype("<f2" if fmt.type_size == 2 else "<f4")
    data = rows.reshape(size, -1).view(np.uint8).reshape(size, -1)
    pad = (-data.shape[1]) % 4
    if pad:
        data = np.concatenate([data, np.zeros((size, pad), np.uint8)], axis=1)
    return data.tobytes()


def text_value(text: str) -> bytes:
    """A key/value string as the specifications recommend it: UTF-8, NUL-terminated."""
    return text.encode("utf-8") + b"\0"


def _key_value_bytes(key_values: Mapping[str, bytes]) -> bytes:
    """KTX 1.1 key/value data (section 2.15): size, NUL-terminated key, value, padding."""
    out = b""
    for key, value in key_values.items():
        pair = key.encode("utf-8") + b"\0" + value
        out += struct.pack("<I", len(pair)) + pair + b"\0" * ((-len(pair)) % 4)
    return out


def _check_levels(levels: Sequence[np.ndarray]) -> int:
    size = levels[0].shape[1]
    for k, level in enumerate(levels):
        if level.shape[:3] != (6, max(size >> k, 1), max(size >> k, 1)):
            raise ValueError(f"level {k} has shape {level.shape}, not 6 faces of {max(size >> k, 1)}")
    return size


def _write_bytes(path: Path, data: bytes) -> None:
    try:
        with atomic_path(Path(path)) as temporary:
            temporary.write_bytes(data)
    except OSError as error:
        raise OutputError(f"{path}: cannot write: {error.strerror or error}") from None


def write_ktx1(path: Path, levels: Sequence[np.ndarray], pixel_format: str = "r11f_g11f_b10f",
               key_values: Mapping[str, bytes] | None = None) -> None:
    """A KTX 1.1 cube map with these mip levels ([6, S >> k, S >> k, 3] float arrays), atomically."""
    fmt = KTX1_FORMATS[pixel_format]
    size = _check_levels(levels)
    key_value_data = _key_value_bytes(key_values or {})
    header = struct.pack("<13I", 0x04030201, fmt.gl_type, fmt.type_size, fmt.gl_format, fmt.internal,
                         fmt.gl_format, size, size, 0, 0, 6, len(levels), len(key_value_data))
    parts = [KTX1_IDENTIFIER, header, key_value_data]
    for level in levels:
        faces = [_face_bytes(level[f], fmt) for f in range(6)]
        parts.append(struct.pack("<I", len(faces[0])))
        for face in faces:  # each face is a multiple of 4 bytes already: no cubePadding needed
            parts.append(face)
    _write_bytes(path, b"".join(parts))


def _read(path: Path) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as error:
        raise InputError(f"{path}: cannot read it: {error.strerror or error}") from None


def _face_size(fmt: _Ktx1Format, size: int) -> int:
    """The bytes of one S x S face: rows padded to 4 bytes (KTX 1.1 section 2.19)."""
    row = size * fmt.texel_bytes
    return (row + (-row) % 4) * size


def _decode_face(data: bytes, offset: int, size: int, fmt: _Ktx1Format) -> np.ndarray:
    """The face of `size` texels a side at `offset` (its rows padded as _face_size says)."""
    stride = _face_size(fmt, size) // size
    rows = np.frombuffer(data, np.uint8, stride * size, offset).reshape(size, stride)[:, : size * fmt.texel_bytes]
    if fmt.internal == GL_R11F_G11F_B10F:
        return decode_r11g11b10f(np.ascontiguousarray(rows).view("<u4").reshape(size, size))
    dtype = "<f2" if fmt.type_size == 2 else "<f4"
    return np.ascontiguousarray(rows).view(dtype).reshape(size, size, fmt.channels).astype(np.float32)


def _parse_key_values(data: bytes) -> dict[str, bytes]:
    out, offset = {}, 0
    while offset + 4 <= len(data):
        (length,) = struct.unpack_from("<I", data, offset)
        pair = data[offset + 4 : offset + 4 + length]
        key, _, value = pair.partition(b"\0")
        out[key.decode("utf-8", "replace")] = value
        offset += 4 + length + (-length) % 4
    return out


def _check_cube(path: Path, width: int, height: int, depth: int, layers: int, levels: int, names: str) -> int:
    """The number of mip levels of a single, square cube map (0 in the file means 1), else InputError."""
    if width < 1 or height != width or depth or layers:
        raise InputError(f"{path}: not a single cube map of square faces ({names} {width}, {height}, {depth}, "
                         f"{layers}); pbrtool reads one cube map, not arrays or 3D textures")
    count = max(levels, 1)
    if count > width.bit_length():
        raise InputError(f"{path}: {count} mip levels, more than the {width.bit_length()} a {width}-texel face has")
    return count


def read_ktx1(path: Path) -> KtxCube:
    """A KTX 1.1 cube map written in one of KTX1_FORMATS (the internal format decides; cmgen's
    files, which give the sized format as glType too, read as well)."""
    data = _read(path)
    if data[:12] != KTX1_IDENTIFIER or len(data) < 64:
        raise InputError(f"{path}: not a KTX 1 file")
    fields = struct.unpack_from("<13I", data, 12)
    names = ("endianness", "glType", "glTypeSize", "glFormat", "glInternalFormat", "glBaseInternalFormat",
             "pixelWidth", "pixelHeight", "pixelDepth", "numberOfArrayElements", "numberOfFaces",
             "numberOfMipmapLevels", "bytesOfKeyValueData")
    header = dict(zip(names, fields, strict=True))
    if header["endianness"] != 0x04030201:
        raise InputError(f"{path}: a big-endian KTX file; pbrtool reads little-endian ones")
    fmt = next((f for f in KTX1_FORMATS.values() if f.internal == header["glInternalFormat"]), None)
    if fmt is None or header["numberOfFaces"] != 6:
        raise InputError(f"{path}: not a cube map in a format pbrtool reads "
                         f"(glInternalFormat 0x{header['glInternalFormat']:04x}, {header['numberOfFaces']} faces)")
    count = _check_cube(path, header["pixelWidth"], header["pixelHeight"], header["pixelDepth"],
                        header["numberOfArrayElements"], header["numberOfMipmapLevels"],
                        "pixelWidth, pixelHeight, pixelDepth, numberOfArrayElements")
    offset = 64 + header["bytesOfKeyValueData"]
    if offset > len(data):
        raise InputError(f"{path}: truncated KTX file (its key/value data ends past the file)")
    cube = KtxCube(header, _parse_key_values(data[64:offset]))
    for k in range(count):
        size = max(header["pixelWidth"] >> k, 1)
        face = _face_size(fmt, size)
        if offset + 4 + 6 * face > len(data):
            raise InputError(f"{path}: truncated KTX file (level {k} of {count} ends past the file)")
        (image_size,) = struct.unpack_from("<I", data, offset)
        if image_size != face:
            raise InputError(f"{path}: level {k}'s imageSize is {image_size} bytes, not the {face} of one "
                             f"{size}x{size} face (KTX 1.1 section 2.17)")
        offset += 4
        faces = []
        for _ in range(6):  # each face a multiple of 4 bytes already: no cubePadding
            faces.append(_decode_face(data, offset, size, fmt))
            offset += face
        cube.levels.append(np.stack(faces))
    return cube


def _dfd(vk_format: int) -> bytes:
    """The Basic Data Format Descriptor of RGBA16F / RGBA32F (Khronos Data Format 1.3 section 5):
    RGBSDA colour model, BT.709 primaries, linear transfer, four signed float samples R, G, B, A."""
    bits = 16 if vk_format == 97 else 32
    samples = b""
    for index, channel in enumerate((0, 1, 2, 15)):  # KHR_DF_CHANNEL_RGBSDA_R, G, B, ALPHA
        qualifiers = 0x80 | 0x40  # KHR_DF_SAMPLE_DATATYPE_FLOAT | KHR_DF_SAMPLE_DATATYPE_SIGNED
        samples += struct.pack("<IIII", (index * bits) | ((bits - 1) << 16) | ((channel | qualifiers) << 24), 0,
                               0xBF800000, 0x3F800000)  # sampleLower -1.0f, sampleUpper 1.0f
    block_size = 24 + len(samples)
    block = struct.pack("<IIIIII", 0, 2 | (block_size << 16), 1 | (1 << 8) | (1 << 16), 0, 4 * bits // 8, 0)
    return struct.pack("<I", 4 + block_size) + block + samples


def write_ktx2(path: Path, levels: Sequence[np.ndarray], pixel_format: str = "rgba16f",
               key_values: Mapping[str, bytes] | None = None) -> None:
    """A KTX 2.0 cube map (no supercompression) with these mip levels, atomically."""
    vk_format, type_size = KTX2_FORMATS[pixel_format]
    size = _check_levels(levels)
    texel = 4 * type_size
    alignment = math.lcm(texel, 4)
    level_data = []
    for level in levels:
        rgba = np.concatenate([level[..., :3], np.ones(level.shape[:3] + (1,), np.float32)], axis=-1)
        level_data.append(rgba.astype("<f2" if type_size == 2 else "<f4").tobytes())
    dfd = _dfd(vk_format)
    key_value_data = _key_value_bytes(dict(sorted((key_values or {}).items())))  # sorted by key (3.13)
    index_end = 80 + 24 * len(levels)
    dfd_offset = index_end
    kvd_offset = dfd_offset + len(dfd)
    position = kvd_offset + len(key_value_data)
    offsets = [0] * len(levels)
    body = b""
    for k in reversed(range(len(levels))):  # smallest level first (3.15)
        padding = (-position) % alignment
        body += b"\0" * padding
        position += padding
        offsets[k] = position
        body += level_data[k]
        position += len(level_data[k])
    header = struct.pack("<9I", vk_format, type_size, size, size, 0, 0, 6, len(levels), 0)
    index = struct.pack("<4I2Q", dfd_offset, len(dfd), kvd_offset if key_value_data else 0, len(key_value_data), 0, 0)
    level_index = b"".join(struct.pack("<3Q", offsets[k], len(level_data[k]), len(level_data[k]))
                           for k in range(len(levels)))
    _write_bytes(path, KTX2_IDENTIFIER + header + index + level_index + dfd + key_value_data + body)


def read_ktx2(path: Path) -> KtxCube:
    """A KTX 2.0 cube map in one of KTX2_FORMATS, uncompressed."""
    data = _read(path)
    if data[:12] != KTX2_IDENTIFIER or len(data) < 80:
        raise InputError(f"{path}: not a KTX 2 file")
    names = ("vkFormat", "typeSize", "pixelWidth", "pixelHeight", "pixelDepth", "layerCount", "faceCount",
             "levelCount", "supercompressionScheme")
    header = dict(zip(names, struct.unpack_from("<9I", data, 12), strict=True))
    header.update(zip(("dfdByteOffset", "dfdByteLength", "kvdByteOffset", "kvdByteLength", "sgdByteOffset",
                       "sgdByteLength"), struct.unpack_from("<4I2Q", data, 48), strict=True))
    formats = {v[0]: v[1] for v in KTX2_FORMATS.values()}
    if header["vkFormat"] not in formats or header["faceCount"] != 6 or header["supercompressionScheme"]:
        raise InputError(f"{path}: not an uncompressed RGBA16F/RGBA32F cube map (vkFormat {header['vkFormat']}, "
                         f"{header['faceCount']} faces, supercompressionScheme {header['supercompressionScheme']})")
    count = _check_cube(path, header["pixelWidth"], header["pixelHeight"], header["pixelDepth"],
                        header["layerCount"], header["levelCount"], "pixelWidth, pixelHeight, pixelDepth, layerCount")
    type_size = formats[header["vkFormat"]]
    kvd_end = header["kvdByteOffset"] + header["kvdByteLength"]
    if 80 + 24 * count > len(data) or kvd_end > len(data):
        raise InputError(f"{path}: truncated KTX 2 file (its level index or key/value data ends past the file)")
    cube = KtxCube(header, _parse_key_values(data[header["kvdByteOffset"] : kvd_end]))
    for k in range(count):
        offset, length, _ = struct.unpack_from("<3Q", data, 80 + 24 * k)
        size = max(header["pixelWidth"] >> k, 1)
        expected = 6 * size * size * 4 * type_size
        if length != expected:
            raise InputError(f"{path}: level {k} holds {length} bytes, not the {expected} of six {size}x{size} "
                             f"RGBA faces (KTX 2.0 section 3.11)")
        if offset + length > len(data):
            raise InputError(f"{path}: truncated KTX 2 file (level {k} of {count} ends past the file)")
        pixels = np.frombuffer(data, "<f2" if type_size == 2 else "<f4", 6 * size * size * 4, offset)
        cube.levels.append(pixels.reshape(6, size, size, 4).astype(np.float32))
    return cube
