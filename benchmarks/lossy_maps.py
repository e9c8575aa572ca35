"""Prefiltering lossy maps, as the web ships them: the error of every level against brute force on
the decoded, signed texels, on defaults and high, beside clamping the input first; and lossy copies
of OpenEXR's captured maps against their lossless originals.

1. Every OpenEXR file in --maps (for instance @pmndrs/assets' presets, decoded from base64 as
   tests/data/lossy/make_lossy.py does): its codec, its negative texels' share of a channel's
   energy, then per quality the worst level's median and 90th percentile relative error (the
   "method" metric of benchmarks/prefilter_accuracy.py), the same with the negatives set to 0
   before filtering, and SH and irradiance cube errors against brute-force E/pi.
2. OpenEXR's KernerEnv and StageEnv lat-long maps (../shared/data) resized with a Lanczos-3 filter
   to --copy-width, then written with DWAA: the errors against the brute force of the lossless
   original, of the copy's own brute force (the floor: what the copy itself lost), of pbrtool's
   prefilter of the copy, and of the prefilter of the copy clamped first.

Run by hand:
    python benchmarks/lossy_maps.py --maps DIR [--directions 200] [--copy-width 512,256]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from pbrtool.ibl import envmap, prefilter
from pbrtool.ibl.accuracy import random_directions, relative_error
from pbrtool.ibl.brute_force import irradiance_reference, prefiltered_reference
from pbrtool.ibl.convolution import ClusterPyramid
from pbrtool.ibl.irradiance import irradiance_cube, sh_irradiance
from pbrtool.io.environments import energy_shares
from pbrtool.jobs.prefilter import read_source
from pbrtool.shading import sh

FACE = 256
LEVELS = 5
SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "openexr-images" / "MultiResolution"
ROUGHNESS = prefilter.level_roughness(LEVELS)


def method_errors(environment, d, references, quality: str) -> dict[int, np.ndarray]:
    pyramid = ClusterPyramid.build(environment)
    return {k: relative_error(prefilter.prefilter_directions(d, ROUGHNESS[k] ** 2, pyramid,
                                                             prefilter.PrefilterQuality(quality),
                                                             prefilter.level_spacing("cube", FACE >> k)),
                              references[k]) for k in range(1, LEVELS)}


def worst(errors: dict[int, np.ndarray]) -> str:
    """The largest median and the largest 90th percentile over the levels, and their levels' roughness."""
    medians = {k: np.median(e) for k, e in errors.items()}
    p90s = {k: np.percentile(e, 90) for k, e in errors.items()}
    km, kp = max(medians, key=medians.get), max(p90s, key=p90s.get)
    return f"{100 * medians[km]:.2f} % (r {ROUGHNESS[km]:.2f}) / {100 * p90s[kp]:.2f} % (r {ROUGHNESS[kp]:.2f})"


def codec(path: Path) -> str:
    image = oiio.ImageInput.open(str(path))
    name = image.spec().get_string_attribute("compression")
    image.close()
    return name


def lossy_maps(folder: Path, d: np.ndarray) -> None:
    print("| map | codec | negative share | default | high | default, clamped first | SH / cube (median) |")
    print("|---|---|---|---|---|---|---|")
    for path in sorted(folder.glob("*.exr")):
        environment, _ = read_source(path)
        layout = "latlong" if environment.layout == "latlong" else "cube"
        share = energy_shares(environment.row_image(), layout).max() if environment.layout == "latlong" else 0.0
        references = {k: prefiltered_reference(d, environment, ROUGHNESS[k] ** 2) for k in range(1, LEVELS)}
        default = worst(method_errors(environment, d, references, "default"))
        high = worst(method_errors(environment, d, references, "high"))
        clamped = worst(method_errors(environment.with_image(np.maximum(environment.image, 0)), d, references,
                                      "default"))
        irradiance = irradiance_reference(d, environment)
        sh_error = np.median(relative_error(sh.evaluate(sh_irradiance(environment), d), irradiance))
        cube_error = np.median(relative_error(envmap.cube_lookup(irradiance_cube(environment), d), irradiance))
        print(f"| {path.name} | {codec(path)} | {100 * share:.2g} % | {default} | {high} | {clamped} | "
              f"{100 * sh_error:.2f} % / {100 * cube_error:.3f} % |", flush=True)


def lanczos_dwaa(source: Path, target: Path, width: int) -> None:
    image = oiio.ImageBufAlgo.channels(oiio.ImageBuf(str(source)), (0, 1, 2))
    resized = oiio.ImageBufAlgo.resize(image, filtername="lanczos3", roi=oiio.ROI(0, width, 0, width // 2, 0, 1, 0, 3))
    resized.set_write_format(oiio.HALF)
    resized.specmod().attribute("compression", "dwaa:45")
    if not resized.write(str(target)):
        raise SystemExit(resized.geterror())


def cells(errors: dict[int, np.ndarray]) -> str:
    return " | ".join(f"{100 * np.median(e):.2f} / {100 * np.percentile(e, 90):.2f} %"
                      for _, e in sorted(errors.items()))


def copies(widths: list[int], d: np.ndarray) -> None:
    header = " | ".join(f"r = {r:.2f}" for r in ROUGHNESS[1:])
    print(f"\n| copy | negative share | against the original | {header} |")
    print("|---|---|---|" + "---|" * (LEVELS - 1))
    work = Path(tempfile.mkdtemp(prefix="lossy_maps_"))
    for name in ("KernerEnvLatLong", "StageEnvLatLong"):
        original, _ = read_source(SHARED / f"{name}.exr")
        truth = {k: prefiltered_reference(d, original, ROUGHNESS[k] ** 2) for k in range(1, LEVELS)}
        for width in widths:
            path = work / f"{name}_{width}.exr"
            lanczos_dwaa(SHARED / f"{name}.exr", path, width)
            copy, _ = read_source(path)
            share = energy_shares(copy.image, "latlong").max()
            own = {k: relative_error(prefiltered_reference(d, copy, ROUGHNESS[k] ** 2), truth[k])
                   for k in range(1, LEVELS)}
            label = f"{name} {width} x {width // 2}, DWAA"
            print(f"| {label} | {100 * share:.2g} % | brute force of the copy | {cells(own)} |")
            for quality in ("default", "high"):
                print(f"| | | pbrtool {quality} | {cells(method_errors(copy, d, truth, quality))} |")
            clamped = copy.with_image(np.maximum(copy.image, 0))
            print(f"| | | pbrtool default, clamped first | {cells(method_errors(clamped, d, truth, 'default'))} |",
                  flush=True)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--maps", type=Path, default=None, help="a folder of lossy OpenEXR maps")
    parser.add_argument("--directions", type=int, default=200)
    parser.add_argument("--copy-width", default="512,256")
    args = parser.parse_args()
    d = random_directions(args.directions, seed=0)
    if args.maps is not None:
        lossy_maps(args.maps, d)
    if SHARED.is_dir():
        copies([int(w) for w in args.copy_width.split(",")], d)


if __name__ == "__main__":
    main()
