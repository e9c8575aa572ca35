"""`pbrtool env`: write a built-in procedural environment as an OpenEXR lat-long map."""

from __future__ import annotations

from pathlib import Path

import click

from pbrtool.cli.options import InputProblem

PRESET_NAMES = ("studio", "sky", "white")


@click.command("env")
@click.argument("preset", type=click.Choice(PRESET_NAMES))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Output EXR [default: <preset>.exr].")
@click.option("--width", type=click.IntRange(8, 16384), default=1024, show_default=True,
              help="Lat-long width (the height is half).")
def env(preset, output, width):
    """Write a procedural HDR environment (linear radiance in nits, lat-long, OpenEXR envmap).

    \b
    Presets:
      studio  softboxes, a small hot key light, a rim strip, grey cyclorama and floor
      sky     a sky near 1 with a sun of 5e4 about 1.5 degrees across, a checkered ground
      white   uniform radiance 1 (for white-furnace checks)

    Example: pbrtool env studio -o studio.exr
    """
    from pbrtool import __version__
    from pbrtool.ibl import procedural
    from pbrtool.io.images import ImageWriteError, write_exr

    if width % 2:
        raise click.BadParameter("the width must be even (lat-long maps are 2:1)", param_hint="--width")
    output = output or Path(f"{preset}.exr")
    image = procedural.PRESETS[preset](width)
    attributes = {"textureformat": "LatLong Environment", "pbrtool:version": __version__,
                  "pbrtool:command": f"pbrtool env {preset} --width {width}",
                  "pbrtool:units": "radiance, cd/m^2 (nits), linear Rec.709"}
    try:
        write_exr(output, image, channels=["R", "G", "B"], attributes=attributes)
    except ImageWriteError as problem:
        raise InputProblem(str(problem)) from None
    click.echo(f"wrote {output} ({width}x{width // 2} lat-long, preset {preset!r})")
