"""`pbrtool convert`: a material between pbrtool's JSON and glTF 2.0."""

from __future__ import annotations

from pathlib import Path

import click

from pbrtool.cli.options import quiet
from pbrtool.jobs.convert import convert as convert_job


@click.command("convert")
@click.argument("source", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="The converted file: .gltf or .glb for a pbrtool material, .json for a glTF asset.")
@click.option("--material", default=None, metavar="NAME",
              help="Which of a glTF asset's materials (name or index); needed when it has several.")
@quiet("Do not print the files written (notes still print).")
def convert(source, output, material, quiet):
    """Convert a material between pbrtool's JSON and glTF 2.0 (one material on a sphere).

    \b
    Examples:
      pbrtool convert materials/gold.json -o gold.gltf
      pbrtool convert model.glb --material Brass -o brass.json

    What the target format cannot hold is listed on stderr.
    """
    result = convert_job(source, output, material)
    for note in result.notes:
        click.echo(f"note: {note}", err=True)
    if not quiet:
        for path in result.written:
            click.echo(f"wrote {path}")
