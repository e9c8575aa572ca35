"""Write sky.exr for the reference scene: the procedural sky-plus-sun map (512 x 256: a sun of
5e4 about 1.5 degrees across, a sky near 1, a checkered ground), in OpenEXR's lat-long layout.

Run: python examples/reference_scene/make_sky.py   (or: pbrtool env sky --width 512 -o sky.exr)
"""

from pathlib import Path

from pbrtool.ibl import procedural
from pbrtool.io.images import write_exr

if __name__ == "__main__":
    target = Path(__file__).with_name("sky.exr")
    write_exr(target, procedural.sky_with_sun(512), channels=["R", "G", "B"],
              attributes={"textureformat": "LatLong Environment"})
    print(f"wrote {target}")
