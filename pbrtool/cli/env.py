"""`pbrtool env`: write a built-in procedural environment as an OpenEXR lat-long map."""

from __future__ import annotations

from pathlib import Path

import click

from pbrtool.cli.options import invocation, quiet
from pbrtool.jobs.env import PRESET_NAMES, write_preset


@click.command("env")
@click.argument("preset", type=click.Choice(PRESET_NAMES))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Output EXR [default: <preset>.exr].")
@click.option("--width", type=click.IntRange(8, 16384), default=1024, show_default=True,
              help="Lat-long width (the height is half).")
@quiet("Do not print the file written.")
def env(preset, output, width, quiet):
    """Write a procedural HDR environment (linear radiance in nits, lat-long, OpenEXR envmap).

    \b
    Presets:
      studio  softboxes, a small hot key light, a rim strip, grey cyclorama and floor
      sky     a sky near 1 with a sun of 5e4 about 1.5 degrees across, a checkered ground
      white   uniform radiance 1 (for white-furnace checks)

    Example: pbrtool env studio -o studio.exr
    """
    output = output or Path(f"{preset}.exr")
    write_preset(preset, output, width, invocation())
    if not quiet:
        click.echo(f"wrote {output} ({width}x{width // 2} lat-long, preset {preset!r})")
