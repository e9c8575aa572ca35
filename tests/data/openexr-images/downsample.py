"""How the maps beside this file were made: smaller copies of OpenEXR's sample environment maps
(MultiResolution/, BSD-3-Clause, see LICENSE), resampled in OpenEXR's own conventions so that
the two layouts of one scene still agree: each texel of a copy averages bilinear samples of the
original spread over its cell (8 x 8 for cubes, 4 x 4 for lat-long maps).

StageEnvDwabWindow.exr is real compression noise: StageEnvLatLong.exr written with OpenEXR's lossy
DWAB compression (level 45, as captured HDRIs are often shipped), read back, and the 256 x 128
window that holds all 87 of the negative pixels DWAB left, stored losslessly (a 2:1 image, so it
reads as a lat-long map).

Run from the repository root with the workplace's ../shared/data present:
    python tests/data/openexr-images/downsample.py
"""

import tempfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from pbrtool.ibl import envmap
from pbrtool.ibl.environment import Environment, _cube_cell_directions
from pbrtool.io.environments import read_environment, write_environment_levels

SOURCE = Path(__file__).resolve().parents[4] / "shared" / "data" / "openexr-images" / "MultiResolution"
COPIES = {  # name: lat-long width or cube face of the copy
    "KernerEnvLatLong": 256, "KernerEnvCube": 64, "StageEnvLatLong": 256, "StageEnvCube": 64,
    "OrientationLatLong": 128, "OrientationCube": 64,
}


def latlong_copy(environment: Environment, width: int, samples: int = 4) -> np.ndarray:
    height = width // 2
    x = np.arange(width)[None, :, None] + ((np.arange(samples) + 0.5) / samples - 0.5)[None, None, :]
    y = np.arange(height)[:, None, None] + np.zeros((1, 1, samples))
    total = np.zeros((height, width, 3))
    for dy in (np.arange(samples) + 0.5) / samples - 0.5:
        latitude = np.pi * (0.5 - np.clip(y + dy, 0, height - 1) / (height - 1))
        longitude = 2.0 * np.pi * (0.5 - x / (width - 1))
        latitude, longitude = np.broadcast_arrays(latitude, longitude)
        d = np.stack([np.sin(longitude) * np.cos(latitude), np.sin(latitude), np.cos(longitude) * np.cos(latitude)], -1)
        total += environment.lookup(d.reshape(-1, 3)).reshape(height, width, samples, 3).mean(axis=2)
    return (total / samples).astype(np.float32)


def dwab_window(name: str = "StageEnvLatLong") -> np.ndarray:
    image = read_environment(SOURCE / f"{name}.exr").image
    with tempfile.TemporaryDirectory() as folder:
        path = str(Path(folder) / "dwab.exr")
        spec = oiio.ImageSpec(image.shape[1], image.shape[0], 3, oiio.HALF)
        spec.attribute("compression", "dwab:45")
        output = oiio.ImageOutput.create(path)
        output.open(path, spec)
        output.write_image(image)
        output.close()
        reader = oiio.ImageInput.open(path)
        decoded = reader.read_image(0, 0, 0, 3, oiio.FLOAT)
        reader.close()
    return np.ascontiguousarray(decoded[16:144, 112:368])


def main() -> None:
    write_environment_levels(Path(__file__).parent / "StageEnvDwabWindow.exr", [dwab_window()], "latlong", half=True,
                             attributes={"pbrtool:source": "OpenEXR sample StageEnvLatLong.exr through DWAB, a window"})
    for name, size in COPIES.items():
        source = read_environment(SOURCE / f"{name}.exr")
        if source.layout == "cube":
            environment = Environment("cube", envmap.image_to_cube(source.image))
            faces = [environment.lookup(_cube_cell_directions(size, 8, f).reshape(-1, 3)).reshape(size, size, 64, 3)
                     for f in range(6)]
            image = envmap.cube_to_image(np.stack(faces).mean(axis=3).astype(np.float32))
        else:
            image = latlong_copy(Environment("latlong", source.image), size)
        write_environment_levels(Path(__file__).parent / f"{name}.exr", [image], source.layout, half=True,
                                 attributes={"pbrtool:source": f"OpenEXR sample {name}.exr, resampled to {size}"})


if __name__ == "__main__":
    main()
