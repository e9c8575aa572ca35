"""An independent KTX reader for the tests: written from the KTX 1.1 and KTX 2.0 specifications
and the OpenGL 4.6 specification, importing nothing from pbrtool. It parses every header field,
the key/value data, the KTX2 data format descriptor and level index, and decodes every texel of
the formats pbrtool writes.

- GL_R11F_G11F_B10F (OpenGL 4.6 sections 8.25 and 2.3.4.3-2.3.4.4): one 32-bit word per texel,
  R in bits 0-10 and G in 11-21 (5-bit exponent, 6-bit mantissa), B in 22-31 (5-bit exponent,
  5-bit mantissa); value = 2^(e - 15) (1 + m / 2^M) for 0 < e < 31, 2^-14 m / 2^M for e = 0.
- Half floats: IEEE 754 binary16, decoded bit by bit here (not through NumPy's float16).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

KTX1_MAGIC = bytes([0xAB, 0x4B, 0x54, 0x58, 0x20, 0x31, 0x31, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A])
KTX2_MAGIC = bytes([0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A])
KTX1_FIELDS = ("endianness", "glType", "glTypeSize", "glFormat", "glInternalFormat", "glBaseInternalFormat",
               "pixelWidth", "pixelHeight", "pixelDepth", "numberOfArrayElements", "numberOfFaces",
               "numberOfMipmapLevels", "bytesOfKeyValueData")


def small_float(bits: np.ndarray, mantissa_bits: int) -> np.ndarray:
    bits = np.asarray(bits, np.int64)
    e = bits >> mantissa_bits
    m = bits & ((1 << mantissa_bits) - 1)
    value = np.where(e == 0, np.ldexp(m.astype(np.float64), -14 - mantissa_bits),
                     np.ldexp((m + (1 << mantissa_bits)).astype(np.float64), e - 15 - mantissa_bits))
    return np.where(e == 31, np.nan, value)


def decode_r11g11b10(words: np.ndarray) -> np.ndarray:
    w = np.asarray(words, np.int64)
    return np.stack([small_float(w & 2047, 6), small_float((w >> 11) & 2047, 6), small_float(w >> 22, 5)], -1)


def decode_half(bits: np.ndarray) -> np.ndarray:
    bits = np.asarray(bits, np.int64)
    sign = np.where(bits >> 15, -1.0, 1.0)
    e = (bits >> 10) & 31
    m = bits & 1023
    value = np.where(e == 0, np.ldexp(m.astype(np.float64), -24), np.ldexp((m + 1024).astype(np.float64), e - 25))
    return sign * np.where(e == 31, np.nan, value)


def key_values(data: bytes) -> dict[str, bytes]:
    out, offset = {}, 0
    while offset < len(data):
        (size,) = struct.unpack_from("<I", data, offset)
        pair = data[offset + 4 : offset + 4 + size]
        key, value = pair.split(b"\0", 1)
        out[key.decode()] = value
        offset += 4 + size + (3 - (size + 3) % 4)
    return out


@dataclass
class Ktx1:
    header: dict
    key_values: dict
    image_sizes: list = field(default_factory=list)
    levels: list = field(default_factory=list)  # [faces, h, w, channels] float64
    size: int = 0  # bytes in the file


GL_TEXEL = {0x8C3A: ("r11g11b10", 4, 3), 0x881B: ("half", 6, 3), 0x881A: ("half", 8, 4), 0x8815: ("float", 12, 3)}


def read_ktx1(path) -> Ktx1:
    data = open(path, "rb").read()
    assert data[:12] == KTX1_MAGIC, "KTX 1 identifier"
    header = dict(zip(KTX1_FIELDS, struct.unpack_from("<13I", data, 12)))
    kv_end = 64 + header["bytesOfKeyValueData"]
    ktx = Ktx1(header, key_values(data[64:kv_end]), size=len(data))
    kind, texel_bytes, channels = GL_TEXEL[header["glInternalFormat"]]
    offset = kv_end
    for level in range(header["numberOfMipmapLevels"]):
        (image_size,) = struct.unpack_from("<I", data, offset)
        ktx.image_sizes.append(image_size)
        offset += 4
        width = max(header["pixelWidth"] >> level, 1)
        height = max(header["pixelHeight"] >> level, 1)
        row = width * texel_bytes
        stride = (row + 3) // 4 * 4  # GL_UNPACK_ALIGNMENT 4
        faces = []
        for _ in range(header["numberOfFaces"]):
            face = np.frombuffer(data, np.uint8, stride * height, offset).reshape(height, stride)[:, :row]
            face = np.ascontiguousarray(face)
            if kind == "r11g11b10":
                faces.append(decode_r11g11b10(face.view("<u4").reshape(height, width)))
            elif kind == "half":
                faces.append(decode_half(face.view("<u2").reshape(height, width, channels)))
            else:
                faces.append(face.view("<f4").reshape(height, width, channels).astype(np.float64))
            offset += image_size + (3 - (image_size + 3) % 4)
        ktx.levels.append(np.stack(faces))
    assert offset == len(data), "every byte of the file accounted for"
    return ktx


@dataclass
class Ktx2:
    header: dict
    index: dict
    level_index: list
    dfd: list  # uint32 words
    key_values: dict
    levels: list = field(default_factory=list)


def read_ktx2(path) -> Ktx2:
    data = open(path, "rb").read()
    assert data[:12] == KTX2_MAGIC, "KTX 2 identifier"
    names = ("vkFormat", "typeSize", "pixelWidth", "pixelHeight", "pixelDepth", "layerCount", "faceCount",
             "levelCount", "supercompressionScheme")
    header = dict(zip(names, struct.unpack_from("<9I", data, 12)))
    index = dict(zip(("dfdByteOffset", "dfdByteLength", "kvdByteOffset", "kvdByteLength", "sgdByteOffset",
                      "sgdByteLength"), struct.unpack_from("<4I2Q", data, 48)))
    level_index = [struct.unpack_from("<3Q", data, 80 + 24 * k) for k in range(header["levelCount"])]
    dfd = list(struct.unpack_from(f"<{index['dfdByteLength'] // 4}I", data, index["dfdByteOffset"]))
    kv = key_values(data[index["kvdByteOffset"] : index["kvdByteOffset"] + index["kvdByteLength"]])
    ktx = Ktx2(header, index, level_index, dfd, kv)
    bytes_per_channel = header["typeSize"]
    for k, (offset, length, _) in enumerate(level_index):
        size = max(header["pixelWidth"] >> k, 1)
        raw = np.frombuffer(data, np.uint8, length, offset)
        if bytes_per_channel == 2:
            values = decode_half(raw.view("<u2"))
        else:
            values = raw.view("<f4").astype(np.float64)
        ktx.levels.append(values.reshape(header["faceCount"], size, size, 4))
    return ktx


def gl_direction(face: int, s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The direction of face coordinates (s, t) in [-1, 1]: OpenGL 4.6 table 8.19 inverted
    (major axis rx: sc = -rz, tc = -ry; -rx: sc = rz, tc = -ry; ry: sc = rx, tc = rz;
    -ry: sc = rx, tc = -rz; rz: sc = rx, tc = -ry; -rz: sc = -rx, tc = -ry)."""
    one = np.ones_like(s)
    vectors = {0: (one, -t, -s), 1: (-one, -t, s), 2: (s, one, t), 3: (s, -one, -t), 4: (s, -t, one),
               5: (-s, -t, -one)}[face]
    d = np.stack(vectors, axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def texel_center_directions(size: int) -> np.ndarray:
    """[6, S, S, 3]: texel (row j, column i) at s = 2 (i + 0.5)/S - 1, t = 2 (j + 0.5)/S - 1."""
    c = 2.0 * (np.arange(size) + 0.5) / size - 1.0
    s, t = np.meshgrid(c, c)
    return np.stack([gl_direction(f, s, t) for f in range(6)])


# Writing, for the tests of pbrtool's readers: files put together field by field from the same
# specifications, so that what pbrtool reads was not made by pbrtool.

def key_value_data(pairs: list[tuple[str, bytes]]) -> bytes:
    """Key/value data (KTX 1.1 section 2.15, KTX 2.0 section 3.13): for each pair, its byte size
    (uint32), the UTF-8 key, a NUL, the value, then NULs to the next multiple of 4."""
    out = b""
    for key, value in pairs:
        pair = key.encode() + b"\0" + value
        out += struct.pack("<I", len(pair)) + pair + bytes(3 - (len(pair) + 3) % 4)
    return out


def padded_rows(face: np.ndarray) -> bytes:
    """One face's texel bytes [S, S, bytes a texel] (uint8), each row padded to a multiple of 4
    bytes (GL_UNPACK_ALIGNMENT 4, KTX 1.1 section 2.19)."""
    rows = face.reshape(face.shape[0], -1)
    padding = np.zeros((rows.shape[0], 3 - (rows.shape[1] + 3) % 4), np.uint8)
    return np.concatenate([rows, padding], axis=1).tobytes()


def ktx1_file(words: dict, pairs: list[tuple[str, bytes]], levels: list[list[bytes]]) -> bytes:
    """A KTX 1.1 file: the header words by name (bytesOfKeyValueData is counted here), the
    key/value data, then each level's imageSize (one face's bytes, section 2.17) and its six
    faces (rows already padded: cubePadding adds nothing)."""
    kvd = key_value_data(pairs)
    header = [len(kvd) if name == "bytesOfKeyValueData" else words[name] for name in KTX1_FIELDS]
    data = KTX1_MAGIC + struct.pack("<13I", *header) + kvd
    for faces in levels:
        data += struct.pack("<I", len(faces[0])) + b"".join(faces)
    return data


def ktx2_file(words: dict, pairs: list[tuple[str, bytes]], levels: list[bytes], dfd: bytes) -> bytes:
    """A KTX 2.0 file: the header (section 3.1-3.9, words by name), the index (3.10), the level
    index (3.11), the data format descriptor and the key/value data, then the levels from the
    smallest to the largest, each at a multiple of lcm(texel block size, 4) (3.15-3.16; the
    block of RGBA16F is 8 bytes, of RGBA32F 16)."""
    kvd = key_value_data(pairs)
    block = 4 * words["typeSize"]
    alignment = block * 4 // np.gcd(block, 4)
    dfd_offset = 80 + 24 * len(levels)
    kvd_offset = dfd_offset + len(dfd)
    body, position, offsets = b"", kvd_offset + len(kvd), [0] * len(levels)
    for k in reversed(range(len(levels))):
        gap = -position % alignment
        body += bytes(gap)
        offsets[k] = position + gap
        body += levels[k]
        position += gap + len(levels[k])
    names = ("vkFormat", "typeSize", "pixelWidth", "pixelHeight", "pixelDepth", "layerCount", "faceCount",
             "levelCount", "supercompressionScheme")
    header = struct.pack("<9I", *(words[name] for name in names))
    index = struct.pack("<4I2Q", dfd_offset, len(dfd), kvd_offset if kvd else 0, len(kvd), 0, 0)
    level_index = b"".join(struct.pack("<3Q", offsets[k], len(levels[k]), len(levels[k])) for k in range(len(levels)))
    return KTX2_MAGIC + header + index + level_index + dfd + kvd + body


def basic_dfd(bits: int) -> bytes:
    """The data format descriptor of a linear BT.709 RGBA float format with `bits`-bit samples
    (Khronos Data Format 1.3, section 5): dfdTotalSize, then one basic block: vendorId 0 and
    descriptorType 0, versionNumber 2 (1.3) and its size, colorModel RGBSDA (1), primaries BT709
    (1), transfer LINEAR (1), flags 0; a 1x1x1x1 texel block of 4 * bits / 8 bytes in plane 0;
    then R, G, B and alpha (channel 15) samples with the FLOAT (0x80) and SIGNED (0x40)
    qualifiers, at bit offsets 0, bits, 2 bits, 3 bits, bounds -1.0 and 1.0 (float32 bits)."""
    samples = [((k * bits) | ((bits - 1) << 16) | ((channel | 0x80 | 0x40) << 24), 0, 0xBF800000, 0x3F800000)
               for k, channel in enumerate((0, 1, 2, 15))]
    block = [0, 2 | ((24 + 16 * len(samples)) << 16), 1 | (1 << 8) | (1 << 16), 0, 4 * bits // 8, 0]
    words = block + [w for sample in samples for w in sample]
    return struct.pack(f"<{1 + len(words)}I", 4 + 4 * len(words), *words)
