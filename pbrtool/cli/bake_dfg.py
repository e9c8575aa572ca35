"""`pbrtool bake-dfg`: the split-sum DFG lookup table."""

from __future__ import annotations

from pathlib import Path

import click

from pbrtool.cli.options import InputProblem
from pbrtool.cli.progress import progress_bar

MAX_SIZE = 4096


@click.command("bake-dfg")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Output file [default: dfg.exr, or dfg.h with --format header].")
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
@click.option("--format", "output_format", type=click.Choice(["exr", "header", "glsl"]), default="exr",
              show_default=True, help="exr: OpenEXR image; header: a C/C++ header with the table as an array; "
              "glsl: a GLSL const array, to embed in an engine or shader.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar, no summary.")
def bake_dfg(output, size, cloth, layout, method, samples, half, png, output_format, quiet):
    """Bake the split-sum DFG table (with the multiscatter term) for image-based lighting.

    Column i holds NoV = (i + 0.5)/size, scanline j (from the top) perceptual roughness
    (j + 0.5)/size. The default quadrature is accurate to 1e-4 on every channel at 128 x 128
    (measured max error 6.5e-5); the printed estimate is measured on each bake.

    \b
    Examples:
      pbrtool bake-dfg
      pbrtool bake-dfg -o dfg.exr --size 128 --cloth --png dfg.png
      pbrtool bake-dfg --format header -o dfg.h --half
      pbrtool bake-dfg --format glsl -o dfg.glsl --size 32
    """
    from pbrtool import __version__
    from pbrtool.ibl.dfg import DfgQuality, bake, default_samples, estimate_error, to_layout
    from pbrtool.io.dfg_files import write_dfg_glsl, write_dfg_header, write_dfg_png
    from pbrtool.io.images import ImageWriteError, write_exr

    if output is None:
        output = Path({"header": "dfg.h", "glsl": "dfg.glsl"}.get(output_format, "dfg.exr"))
    if samples is None:
        samples = default_samples(method, cloth)
    quality = DfgQuality(method, samples)
    with progress_bar(size, "DFG", quiet) as advance:
        table = bake(size, cloth=cloth, quality=quality, progress=advance)
    error = estimate_error(size, table, cloth=cloth, quality=quality)
    image = to_layout(table, layout)
    channels = {"filament": ["R", "G"], "split-sum": ["R", "G"]}[layout] + (["B"] if cloth else [])
    command = (f"pbrtool bake-dfg --size {size} --layout {layout} --method {method} --samples {samples}"
               + (" --cloth" if cloth else "") + (" --half" if half else ""))
    meaning = {"filament": "R=x G=y", "split-sum": "R=y-x G=x"}[layout] + (" B=cloth" if cloth else "")
    attributes = {
        "pbrtool:version": __version__,
        "pbrtool:command": command,
        "pbrtool:table": "dfg",
        "pbrtool:size": size,
        "pbrtool:layout": layout,
        "pbrtool:channels": meaning,
        "pbrtool:method": method,
        "pbrtool:samples": samples,
        "pbrtool:texels": "column i: NoV=(i+0.5)/size; scanline j from top: perceptual roughness=(j+0.5)/size",
        "pbrtool:estimatedMaxError": [float(e) for e in error],
    }
    try:
        if output_format == "header":
            write_dfg_header(output, image, attributes, half=half)
        elif output_format == "glsl":
            write_dfg_glsl(output, image, attributes)
        else:
            write_exr(output, image, channels=channels, attributes=attributes, half=half)
        if png is not None:
            write_dfg_png(png, image)
    except ImageWriteError as problem:
        raise InputProblem(str(problem)) from None
    except OSError as problem:
        raise InputProblem(f"{output}: cannot write: {problem.strerror or problem}") from None
    if not quiet:
        names = ["x", "y", "cloth"] if layout == "filament" else ["scale", "bias", "cloth"]
        figures = ", ".join(f"{n} {e:.1e}" for n, e in zip(names, error))
        click.echo(f"wrote {output} ({size}x{size}, {layout}, {method}, {samples} samples/texel)")
        if png is not None:
            click.echo(f"wrote {png}")
        click.echo(f"estimated max abs error: {figures} (measured against a 16x finer quadrature)")
