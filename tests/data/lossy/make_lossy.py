"""How the lossy maps beside this file were made, and the truth the tests hold them to.

- `sky.exr`, `park.exr`, `studio.exr`: three of the environment presets of npm's
  `@pmndrs/assets` 1.7.0 (drei's `<Environment preset=...>`; Poly Haven maps, CC0), which ship as
  512 x 256 OpenEXR files with DWAB compression, base64 in JS modules (`hdri/NAME.exr.js`). The
  files here are those bytes decoded from base64, nothing re-encoded.
- `KernerEnvLatLong_dwaa.exr`, `StageEnvLatLong_dwaa.exr`, `StageEnvCube_dwaa.exr`: OpenEXR's
  sample maps (MultiResolution/, BSD-3-Clause, see ../openexr-images/LICENSE) made lossy the way
  web maps are made: resized with OpenImageIO's Lanczos-3 filter (to 256 x 128, and to a 64-pixel
  cube strip), then written in half floats with DWAA compression (level 45).
- `truth.npz`: the brute-force prefilter (GGX, the 5-level roughness ladder's levels 1-4) and
  E/pi of the lossless full-size originals at 1000 seeded random directions (float32), by the
  reference of tests/ibl/texel_reference.py (which imports no pbrtool code).

Run from the repository root, with the workplace's ../shared/data present and the npm package
unpacked (npm pack @pmndrs/assets@1.7.0 && tar xzf pmndrs-assets-1.7.0.tgz):
    python tests/data/lossy/make_lossy.py path/to/package
"""

import base64
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
sys.path.insert(0, str(ROOT))
from tests.ibl import texel_reference  # noqa: E402 - after the path

SOURCE = ROOT.parent / "shared" / "data" / "openexr-images" / "MultiResolution"
PRESETS = ["sky", "park", "studio"]
COPIES = {"KernerEnvLatLong": (256, 128), "StageEnvLatLong": (256, 128), "StageEnvCube": (64, 384)}
DIRECTIONS = 1000
LEVELS = 5


def decode_preset(package: Path, name: str) -> None:
    module = (package / "hdri" / f"{name}.exr.js").read_text()
    payload = module.split("base64,", 1)[1].split("'", 1)[0]
    (HERE / f"{name}.exr").write_bytes(base64.b64decode(payload))


def lossy_copy(name: str, width: int, height: int) -> None:
    source = oiio.ImageBufAlgo.channels(oiio.ImageBuf(str(SOURCE / f"{name}.exr")), (0, 1, 2))
    # OpenEXR's cube strips give one face as the display window, and resize maps that window:
    # the whole strip is the image
    source.set_full(0, source.spec().width, 0, source.spec().height, 0, 1)
    resized = oiio.ImageBufAlgo.resize(source, filtername="lanczos3", roi=oiio.ROI(0, width, 0, height, 0, 1, 0, 3))
    resized.set_write_format(oiio.HALF)
    resized.specmod().attribute("compression", "dwaa:45")
    resized.specmod().erase_attribute("textureformat")
    if not resized.write(str(HERE / f"{name}_dwaa.exr")):
        raise SystemExit(resized.geterror())


def truth() -> None:
    d = np.random.default_rng(7).normal(size=(DIRECTIONS, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    roughness = texel_reference.level_roughness(LEVELS)
    arrays = {"directions": d, "roughness": roughness[1:]}
    for name in COPIES:
        texels = texel_reference.texels_of(SOURCE / f"{name}.exr")
        levels = [texel_reference.reference(d, texels, r * r) for r in roughness[1:]]
        arrays[f"{name}_prefilter"] = np.stack(levels).astype(np.float32)
        arrays[f"{name}_irradiance"] = texel_reference.irradiance(d, texels).astype(np.float32)
    np.savez_compressed(HERE / "truth.npz", **arrays)


def main() -> None:
    for name in PRESETS:
        decode_preset(Path(sys.argv[1]), name)
    for name, (width, height) in COPIES.items():
        lossy_copy(name, width, height)
    if "--keep-truth" not in sys.argv:
        truth()


if __name__ == "__main__":
    main()
