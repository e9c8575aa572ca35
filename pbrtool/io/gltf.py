"""glTF 2.0 containers (.gltf and .glb): reading a document, its buffers and its images; writing
one material on a sphere (Khronos glTF 2.0 specification, sections 3.6 "Binary data storage",
4.4 "GLB file format specification").

pygltflib does the container: the .glb chunks, data URIs, the binary blob and writing. The
material JSON is read by pbrtool's own JSON parser as well, so that findings carry a line and
column for any JSON pointer: for a .glb those are positions in its JSON chunk.
"""

from __future__ import annotations

import base64
import binascii
import math
import struct
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from pbrtool.errors import InputError
from pbrtool.io.files import atomic_path, read_input
from pbrtool.io.images import read_texture
from pbrtool.material.jsonpos import JsonSyntaxError, ParsedJson, parse_json

__all__ = ["GltfAsset", "GltfError", "read_gltf", "texture_texels", "is_gltf_path", "write_sphere_gltf",
           "GLTF_SUFFIXES", "sphere_mesh"]

GLTF_SUFFIXES = (".gltf", ".glb")
GLB_MAGIC = b"glTF"
MAX_ASSET_BYTES = 1 << 30  # a .glb with its textures; far beyond a material library's assets


class GltfError(InputError):
    """A glTF file that cannot be read (the container, not its materials); `reason` is the
    message without the file's name, `line` and `column` where in the JSON (1, 1 if nowhere)."""

    def __init__(self, path, reason: str, line: int = 1, column: int = 1):
        where = f"{path}:{line}:{column}" if (line, column) != (1, 1) else f"{path}"
        super().__init__(f"{where}: {reason}")
        self.reason, self.line, self.column = reason, line, column


def _pygltflib():
    """pygltflib (with dataclasses-json and marshmallow, 90 ms): only for .glb containers and writing."""
    import pygltflib  # lazy: a preview of .json materials reads no glTF

    return pygltflib


def is_gltf_path(path: str | Path) -> bool:
    return Path(path).suffix.lower() in GLTF_SUFFIXES


@dataclass
class GltfAsset:
    """A glTF document: its JSON (`document.value`, with positions), where it lives, and its buffers."""

    path: Path
    document: ParsedJson
    binary: bytes | None = None  # a .glb's BIN chunk (buffer 0 without a uri)
    _buffers: dict = field(default_factory=dict)

    @property
    def json(self) -> dict:
        return self.document.value

    def _list(self, name: str) -> list:
        value = self.json.get(name, [])
        return value if isinstance(value, list) else []

    def _buffer(self, index: int) -> bytes:
        if index in self._buffers:
            return self._buffers[index]
        buffers = self._list("buffers")
        if not 0 <= index < len(buffers) or not isinstance(buffers[index], dict):
            raise GltfError(self.path, f"buffer {index} does not exist")
        uri = buffers[index].get("uri")
        if uri is None:
            if index != 0 or self.binary is None:
                raise GltfError(self.path, f"buffer {index} has no uri and there is no GLB binary chunk")
            data = self.binary
        else:
            data = self._uri_bytes(str(uri), f"buffer {index}")
        self._buffers[index] = data
        return data

    def _uri_bytes(self, uri: str, what: str) -> bytes:
        if uri.startswith("data:"):
            header, _, payload = uri.partition(",")
            if not header.endswith(";base64"):
                raise GltfError(self.path, f"{what}'s data URI is not base64 encoded")
            try:
                return base64.b64decode(payload, validate=True)
            except (binascii.Error, ValueError):
                raise GltfError(self.path, f"{what}'s data URI is not valid base64") from None
        target = self.path.parent / unquote(uri)
        try:
            return read_input(str(target), MAX_ASSET_BYTES)
        except OSError as error:
            reason = error.strerror or error
            raise GltfError(self.path, f"{what} is {target}, which cannot be read: {reason}") from None

    def image_bytes(self, index: int) -> tuple[bytes, str]:
        """The encoded bytes of image `index` and a file suffix for its format ('.png', '.jpg')."""
        images = self._list("images")
        if not 0 <= index < len(images) or not isinstance(images[index], dict):
            raise GltfError(self.path, f"image {index} does not exist")
        image = images[index]
        mime = str(image.get("mimeType", ""))
        if "uri" in image:
            uri = str(image["uri"])
            data = self._uri_bytes(uri, f"image {index}")
            if uri.startswith("data:"):
                mime = uri[5:].split(";", 1)[0]
            suffix = Path(uri).suffix.lower() if not uri.startswith("data:") else ""
        elif "bufferView" in image:
            data, suffix = self.buffer_view(image["bufferView"]), ""
        else:
            raise GltfError(self.path, f"image {index} has neither a uri nor a bufferView")
        suffix = suffix or {"image/png": ".png", "image/jpeg": ".jpg", "image/webp": ".webp",
                            "image/ktx2": ".ktx2"}.get(mime, ".png")
        return data, suffix

    def buffer_view(self, index) -> bytes:
        views = self._list("bufferViews")
        if not isinstance(index, int) or not 0 <= index < len(views) or not isinstance(views[index], dict):
            raise GltfError(self.path, f"bufferView {index} does not exist")
        view = views[index]
        data = self._buffer(int(view.get("buffer", -1)))
        start, length = int(view.get("byteOffset", 0)), int(view.get("byteLength", -1))
        if start < 0 or length < 0 or start + length > len(data):
            raise GltfError(self.path, f"bufferView {index} lies outside its buffer")
        return data[start:start + length]

    def texture_image(self, texture_index) -> int:
        """The image a texture samples (its `source`)."""
        textures = self._list("textures")
        if not isinstance(texture_index, int) or not 0 <= texture_index < len(textures):
            raise GltfError(self.path, f"texture {texture_index} does not exist")
        source = textures[texture_index].get("source") if isinstance(textures[texture_index], dict) else None
        if not isinstance(source, int):
            raise GltfError(self.path, f"texture {texture_index} has no image source pbrtool can read "
                            "(KHR_texture_basisu and EXT_texture_webp sources are not read)")
        return source


def texture_texels(asset: GltfAsset, texture_index) -> np.ndarray:
    """The texels of texture `texture_index` (pbrtool.io.images.read_texture's types); GltfError
    if it cannot be found or decoded."""
    image = asset.texture_image(texture_index)
    data, suffix = asset.image_bytes(image)
    with tempfile.TemporaryDirectory(prefix="pbrtool-texture-") as folder:
        target = Path(folder) / f"image{image}{suffix}"
        target.write_bytes(data)
        try:
            return read_texture(target)
        except OSError as error:
            raise GltfError(asset.path, f"image {image}: {error.strerror or error}") from None


def _glb_json_text(path: Path, data: bytes) -> str:
    """The JSON chunk of a .glb (spec 4.4.3: the first chunk, type 'JSON')."""
    if len(data) < 20:
        raise GltfError(path, f"not a GLB file: {len(data)} bytes, shorter than its 20-byte header")
    _, version, length = struct.unpack_from("<4sII", data)
    if version != 2:
        raise GltfError(path, f"GLB version {version}; pbrtool reads glTF 2.0")
    chunk_length, chunk_type = struct.unpack_from("<I4s", data, 12)
    if chunk_type != b"JSON" or 20 + chunk_length > len(data) or length > len(data):
        raise GltfError(path, "damaged GLB: its first chunk is not a complete JSON chunk")
    try:
        return data[20:20 + chunk_length].decode("utf-8")
    except UnicodeDecodeError:
        raise GltfError(path, "damaged GLB: its JSON chunk is not UTF-8") from None


def read_gltf(path: str | Path) -> GltfAsset:
    """Read a .gltf or .glb file (GltfError if the container cannot be read)."""
    path = Path(path)
    try:
        data = read_input(str(path), MAX_ASSET_BYTES)
    except OSError as error:
        raise GltfError(path, f"cannot read it: {error.strerror or error}") from None
    binary = None
    if data[:4] == GLB_MAGIC:
        text = _glb_json_text(path, data)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # unknown chunk types: pbrtool needs only JSON and BIN
                binary = _pygltflib().GLTF2.load_from_bytes(data).binary_blob()
        except Exception as error:  # noqa: BLE001 - pygltflib raises anything for damaged input
            raise GltfError(path, f"damaged GLB: {error}") from None
    else:
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise GltfError(path, "neither a GLB file nor UTF-8 glTF JSON") from None
    try:
        document = parse_json(text)
    except JsonSyntaxError as error:
        stripped = text.lstrip()
        if stripped.startswith("<"):
            raise GltfError(path, "it is an HTML or XML page, not glTF (a failed download?)") from None
        raise GltfError(path, f"not valid glTF JSON: {error.message}", error.line, error.column) from None
    if not isinstance(document.value, dict):
        raise GltfError(path, "a glTF document is a JSON object")
    version = document.value.get("asset", {}).get("version") if isinstance(document.value.get("asset"), dict) else None
    if not isinstance(version, str) or not version.startswith("2."):
        raise GltfError(path, f"asset.version is {version!r}; pbrtool reads glTF 2.0 (\"2.0\")")
    return GltfAsset(path, document, binary)


def _mime(file: Path) -> str:
    suffix = Path(file).suffix.lower()
    mime = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}.get(suffix)
    if mime is None:
        raise GltfError(file, "a glTF image is PNG or JPEG; convert the texture first")
    return mime


def sphere_mesh(rings: int = 96, segments: int = 192):
    """A UV sphere of radius 1: positions, normals, tangents (xyzw), uvs [n, ...] float32 and
    triangle indices uint32. u runs with longitude, v from the north pole (glTF's uv origin is the
    image's top left), tangents along increasing u. 96 x 192 quads: fine enough that an engine's
    interpolated normals show what the preview's analytic sphere does (tests/engine: a mirror under
    StageEnv's 256 x 128 copy differs by 0.35 % median in Filament, 0.51 % with 48 x 96)."""
    theta = np.linspace(0.0, math.pi, rings + 1)  # from +y
    phi = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    normals = np.stack([np.sin(t) * np.sin(p), np.cos(t), np.sin(t) * np.cos(p)], -1).reshape(-1, 3)
    tangents = np.stack([np.cos(p), np.zeros_like(p), -np.sin(p), np.ones_like(p)], -1).reshape(-1, 4)
    uvs = np.stack([p / (2.0 * math.pi), t / math.pi], -1).reshape(-1, 2)
    r, s = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a = r * (segments + 1) + s  # each quad's corner on ring r, and b below it on ring r + 1
    b = a + segments + 1
    triangles = np.stack([a, b, a + 1, a + 1, b, b + 1], axis=-1)
    return (normals.astype(np.float32), normals.astype(np.float32), tangents.astype(np.float32),
            uvs.astype(np.float32), triangles.astype(np.uint32).reshape(-1))


def write_sphere_gltf(target: Path, material: dict, images: list[tuple[Path, str]], extensions: list[str]) -> None:
    """Write a glTF (.gltf with the mesh in a data URI, or .glb) holding one sphere with
    `material` (a glTF material object), `images` ((file, uri) per texture: a .gltf links the uri,
    a .glb embeds the file's bytes) and `extensions` (extensionsUsed), atomically."""
    pygltflib = _pygltflib()
    positions, normals, tangents, uvs, indices = sphere_mesh()
    blobs = [positions.tobytes(), normals.tobytes(), tangents.tobytes(), uvs.tobytes(), indices.tobytes()]
    binary = target.suffix.lower() == ".glb"
    image_objects = []
    for file, uri in images:
        _mime(file)
        if binary:
            try:
                data = read_input(str(file), MAX_ASSET_BYTES)
            except OSError as error:
                raise GltfError(file, f"cannot read the texture: {error.strerror or error}") from None
            image_objects.append(pygltflib.Image(bufferView=len(blobs), mimeType=_mime(file)))
            blobs.append(data + b"\0" * (-len(data) % 4))
        else:
            image_objects.append(pygltflib.Image(uri=uri))
    offsets = np.cumsum([0] + [len(b) for b in blobs])
    blob = b"".join(blobs)
    views = [pygltflib.BufferView(buffer=0, byteOffset=int(offsets[i]), byteLength=len(blobs[i]),
                                  target=pygltflib.ARRAY_BUFFER if i < 4 else pygltflib.ELEMENT_ARRAY_BUFFER)
             for i in range(5)]
    views += [pygltflib.BufferView(buffer=0, byteOffset=int(offsets[i]), byteLength=len(blobs[i]))
              for i in range(5, len(blobs))]
    accessors = [
        pygltflib.Accessor(bufferView=0, componentType=pygltflib.FLOAT, count=len(positions), type=pygltflib.VEC3,
                           min=positions.min(0).tolist(), max=positions.max(0).tolist()),
        pygltflib.Accessor(bufferView=1, componentType=pygltflib.FLOAT, count=len(normals), type=pygltflib.VEC3),
        pygltflib.Accessor(bufferView=2, componentType=pygltflib.FLOAT, count=len(tangents), type=pygltflib.VEC4),
        pygltflib.Accessor(bufferView=3, componentType=pygltflib.FLOAT, count=len(uvs), type=pygltflib.VEC2),
        pygltflib.Accessor(bufferView=4, componentType=pygltflib.UNSIGNED_INT, count=len(indices),
                           type=pygltflib.SCALAR),
    ]
    attributes = pygltflib.Attributes(POSITION=0, NORMAL=1, TANGENT=2, TEXCOORD_0=3)
    gltf = pygltflib.GLTF2(
        asset=pygltflib.Asset(version="2.0", generator="pbrtool convert"),
        scene=0, scenes=[pygltflib.Scene(nodes=[0])], nodes=[pygltflib.Node(mesh=0, name="sphere")],
        meshes=[pygltflib.Mesh(name="sphere", primitives=[pygltflib.Primitive(attributes=attributes, indices=4,
                                                                              material=0)])],
        accessors=accessors, bufferViews=views, buffers=[pygltflib.Buffer(byteLength=len(blob))],
        textures=[pygltflib.Texture(source=i) for i in range(len(images))],
        images=image_objects,
        extensionsUsed=extensions or [],
    )
    # the material goes in as plain JSON, extensions and all
    gltf.materials = [pygltflib.Material.from_dict(material)]
    gltf.materials[0].extensions = material.get("extensions", {})
    if binary:
        gltf.set_binary_blob(blob)
        data = b"".join(gltf.save_to_bytes())
    else:
        gltf.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode("ascii")
        data = gltf.gltf_to_json().encode("utf-8")
    with atomic_path(target) as temporary:
        temporary.write_bytes(data)
