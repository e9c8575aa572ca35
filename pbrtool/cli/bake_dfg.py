"""`pbrtool bake-dfg`: the split-sum DFG lookup table."""

from __future__ import annotations

import time
from pathlib import Path

import click

from pbrtool.cli.options import echo_json, invocation, json_option, quiet_option
from pbrtool.cli.progress import progress_factory
from pbrtool.jobs.dfg import DFG_FORMATS, DfgSettings, output_and_format
from pbrtool.jobs.dfg import bake_dfg as bake_dfg_job
from pbrtool.jobs.process import usable_cores

MAX_SIZE = 4096


@click.command("bake-dfg")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Output file [default: dfg.exr, or dfg.h with --format header]; its extension names the format.")
@click.option("--size", type=click.IntRange(2, MAX_SIZE), default=128, show_default=True,
              help="Table width and height in texels.")
@click.option("--cloth", is_flag=True, help="Add the cloth (Charlie) channel as B.")
@click.option("--layout", type=click.Choice(["filament", "split-sum"]), default="filament", show_default=True,
              help="filament: R = x, G = y (E = x + f0 (y - x)); split-sum: R = y - x (scale), G = x (bias).")
@click.option("--method", type=click.Choice(["quadrature", "mc"]), default="quadrature", show_default=True,
              help="quadrature: deterministic, horizon-split Gauss-Legendre; mc: cmgen's Hammersley estimator.")
@click.option("--samples", type=click.IntRange(1, 1 << 22), default=None,
              help="Integrand evaluations per texel [default: the least that meets 1e-4 at 128^2 for "
                   "quadrature, 256 (576 with --cloth); 1024 for mc, as cmgen].")
@click.option("--half", is_flag=True, help="Store half floats instead of float32.")
@click.option("--png", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write an 8-bit picture of the table (values x 255, clipped to [0, 1]).")
@click.option("--format", "output_format", type=click.Choice(DFG_FORMATS), default=None,
              help="[default: from the -o name's extension, .exr, .h, .glsl or .inc; else exr] "
              "exr: OpenEXR image; header: a C/C++ header with the table as an array; "
              "glsl: a GLSL const array, to embed in an engine or shader; cmgen: cmgen's --ibl-dfg=*.inc "
              "(RG16F half bits in GL order, for Filament's sources).")
@click.option("--jobs", type=click.IntRange(1, 256), default=None, metavar="N",
              help="Processes [default: every usable core]: the error estimate is computed beside the bake; the same "
                   "table and estimate whatever N.")
@quiet_option
@json_option
def bake_dfg(output, size, cloth, layout, method, samples, half, png, output_format, jobs, quiet, as_json):
    """Bake the split-sum DFG table (with the multiscatter term) for image-based lighting.

    Column i holds NoV = (i + 0.5)/size, scanline j (from the top) perceptual roughness
    (j + 0.5)/size. The default quadrature is accurate to 1e-4 on every channel at 128 x 128
    (measured max error 6.5e-5); the printed estimate is measured on each bake.

    \b
    Examples:
      pbrtool bake-dfg
      pbrtool bake-dfg -o dfg.exr --size 128 --cloth --png dfg.png
      pbrtool bake-dfg -o dfg.h --half           (the format from the extension)
      pbrtool bake-dfg -o dfg.glsl --size 32
      pbrtool bake-dfg -o dfg.inc                (cmgen's include)
    """
    output, output_format = output_and_format(output, output_format)
    settings = DfgSettings(size=size, cloth=cloth, layout=layout, method=method, samples=samples, half=half,
                           output=output, output_format=output_format, png=png,
                           command=invocation(), jobs=jobs or usable_cores())
    start = time.perf_counter()
    result = bake_dfg_job(settings, progress=progress_factory(quiet or as_json))
    if as_json:
        echo_json({"command": "bake-dfg", "files": result.files, "seconds": round(time.perf_counter() - start, 3),
                   "size": size, "layout": layout, "method": method, "samples": settings.sample_count,
                   "estimated_max_error": dict(zip(result.channel_names, map(float, result.estimated_error)))})
        return
    if quiet:
        return
    figures = ", ".join(f"{n} {e:.1e}" for n, e in zip(result.channel_names, result.estimated_error))
    click.echo(f"wrote {settings.output} ({size}x{size}, {layout}, {method}, {settings.sample_count} samples/texel)")
    if png is not None:
        click.echo(f"wrote {png}")
    click.echo(f"estimated max abs error: {figures} (measured against an 8x finer quadrature)")
