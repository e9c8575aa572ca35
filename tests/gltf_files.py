"""glTF test files written by hand: JSON text, PNG images through OpenImageIO, and the GLB
container laid out as the glTF 2.0 specification's section 4.4 says (nothing from pbrtool)."""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np
import OpenImageIO as oiio


def png_bytes(texels: np.ndarray, folder: Path, name: str = "texture.png") -> bytes:
    texels = np.ascontiguousarray(texels, np.uint8)
    path = folder / name
    output = oiio.ImageOutput.create(str(path))
    output.open(str(path), oiio.ImageSpec(texels.shape[1], texels.shape[0], texels.shape[2], oiio.UINT8))
    output.write_image(texels)
    output.close()
    return path.read_bytes()


def data_uri(data: bytes, mime: str = "image/png") -> str:
    return f"data:{mime};base64," + base64.b64encode(data).decode("ascii")


def glb_bytes(document: dict, binary: bytes = b"") -> bytes:
    """A GLB: 12-byte header, a JSON chunk padded with spaces, a BIN chunk padded with zeros."""
    text = json.dumps(document).encode("utf-8")
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<I4s", len(text), b"JSON") + text
    if binary:
        binary += b"\0" * (-len(binary) % 4)
        chunks += struct.pack("<I4s", len(binary), b"BIN\0") + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def embed_images_in_glb(document: dict, images: list[bytes]) -> tuple[dict, bytes]:
    """The same document with its images moved into bufferViews of the GLB's binary chunk."""
    document = json.loads(json.dumps(document))
    blob, views = b"", []
    for data in images:
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)})
        blob += data + b"\0" * (-len(data) % 4)
    document["buffers"] = [{"byteLength": len(blob)}]
    document["bufferViews"] = views
    document["images"] = [{"bufferView": i, "mimeType": "image/png"} for i in range(len(images))]
    return document, blob
