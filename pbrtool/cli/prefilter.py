"""`pbrtool prefilter`: a GGX-prefiltered environment mip chain, SH and irradiance."""

from __future__ import annotations

import json
import time
from pathlib import Path

import click

from pbrtool.cli.options import InputProblem
from pbrtool.cli.progress import progress_bar

QUALITIES = ("draft", "default", "high")


def _power_of_two(ctx, param, value):
    if value is not None and (value < 4 or value > 2048 or value & (value - 1)):
        raise click.BadParameter(f"{value} is not a power of two between 4 and 2048")
    return value


@click.command("prefilter")
@click.argument("environment", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Output EXR [default: <input name>_ibl.exr in the current folder].")
@click.option("--size", type=int, default=256, show_default=True, callback=_power_of_two,
              help="Face size of level 0 (lat-long levels are 4 w x 2 w).")
@click.option("--levels", type=click.IntRange(1, 12), default=None,
              help="Prefiltered levels, level k at roughness 1 - sqrt(1 - k/(L-1)) [default: 5, down to size/16].")
@click.option("--quality", type=click.Choice(QUALITIES), default="default", show_default=True,
              help="Quadrature nodes per texel: draft 24, default 64, high 256.")
@click.option("--samples", type=click.IntRange(4, 4096), default=None,
              help="Quadrature nodes per texel (overrides --quality).")
@click.option("--layout", type=click.Choice(["cube", "latlong"]), default="cube", show_default=True)
@click.option("--rotate", type=float, default=0.0, show_default=True, metavar="DEGREES",
              help="Turn the input environment about +Y first.")
@click.option("--sh", "sh_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write 9 RGB SH irradiance coefficients (JSON).")
@click.option("--irradiance", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the diffuse irradiance E/pi as a 32 x 32 cube map.")
@click.option("--sanitize", is_flag=True, help="Replace NaN, infinite and negative input pixels with 0.")
@click.option("--half", is_flag=True, help="Store half floats (values above 65504 are an error unless --clamp).")
@click.option("--clamp", is_flag=True, help="With --half, clamp values above 65504.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar, no summary.")
def prefilter(environment, output, size, levels, quality, samples, layout, rotate, sh_path, irradiance,
              sanitize, half, clamp, quiet):
    """Prefilter an HDR environment for split-sum image-based lighting.

    Reads a lat-long (2:1, OpenEXR convention) or cube (1:6 strip) EXR or Radiance .hdr map and
    writes a tiled, mip-mapped OpenEXR environment: level k is GGX-filtered at perceptual
    roughness r_k = 1 - sqrt(1 - k/(L-1)) (level 0 is the mirror, level L-1 roughness 1; levels
    below are box-filtered copies, so the chain is complete).

    \b
    Examples:
      pbrtool prefilter studio.exr -o studio_ibl.exr
      pbrtool prefilter sky.hdr --quality high --sh sky_sh.json --irradiance sky_irr.exr
      pbrtool prefilter sky.exr --layout latlong --rotate 90 -o sky_ll.exr
    """
    from pbrtool import __version__
    from pbrtool.ibl import envmap
    from pbrtool.ibl.environment import Environment
    from pbrtool.ibl.irradiance import irradiance_cube, sh_irradiance
    from pbrtool.ibl.prefilter import QUALITY_SAMPLES, PrefilterQuality, prefilter_levels
    from pbrtool.io.environments import EnvironmentFileError, read_environment, write_environment_levels
    from pbrtool.io.files import write_text_atomic
    from pbrtool.io.images import ImageWriteError, write_exr
    from pbrtool.shading.sh import BASIS

    max_levels = size.bit_length()  # down to a 1 x 1 face
    if levels is None:
        levels = min(5, max_levels)
    if levels > max_levels:
        raise click.BadParameter(f"{levels} levels need a face of at least {2 ** (levels - 1)}", param_hint="--levels")
    if clamp and not half:
        raise click.BadParameter("--clamp only applies with --half", param_hint="--clamp")
    output = output or Path(f"{environment.stem}_ibl.exr")
    for target in (output, sh_path, irradiance):
        if target is not None and target.resolve() == environment.resolve():
            raise click.BadParameter(f"{target} is the input; choose another output name")
    samples = samples or QUALITY_SAMPLES[quality]

    start = time.perf_counter()
    try:
        source = read_environment(environment, sanitize=sanitize)
    except EnvironmentFileError as problem:
        raise InputProblem(str(problem)) from None
    if source.replaced and not quiet:
        click.echo(f"sanitized {source.replaced} pixels of {environment} (NaN, infinite or negative -> 0)", err=True)
    image = source.image if source.layout == "latlong" else envmap.image_to_cube(source.image)
    env = Environment(source.layout, image, rotation=rotate)

    with progress_bar(levels, "prefilter", quiet) as advance:
        result = prefilter_levels(env, size, levels, layout=layout, quality=PrefilterQuality(samples=samples),
                                  progress=advance)
    files = [envmap.cube_to_image(level) if layout == "cube" else level for level in result.levels]
    command = (f"pbrtool prefilter {environment.name} --size {size} --levels {levels} --samples {samples} "
               f"--layout {layout} --rotate {rotate:g}" + (" --sanitize" if sanitize else "")
               + (" --half" if half else "") + (" --clamp" if clamp else ""))
    roughness = [float(r) for r in result.roughness]
    coefficients = sh_irradiance(env)  # every source texel (lat-long: 0.6 s for an 8K map)
    chain_length = max(files[0].shape[:2]).bit_length()
    attributes = {
        "pbrtool:version": __version__,
        "pbrtool:command": command,
        "pbrtool:source": environment.name,
        "pbrtool:method": "hybrid: exact light list + GGX-importance quadrature over a filtered pyramid",
        "pbrtool:samples": samples,
        "pbrtool:levels": levels,
        "pbrtool:lights": result.lights,
        "pbrtool:layout": layout,
        "pbrtool:roughness": roughness + [1.0] * (chain_length - levels),
        # the diffuse light that goes with the specular levels, as Filament's KTX files carry it:
        # the 9 x RGB SH irradiance coefficients of --sh, row-major
        "pbrtool:sh": coefficients.ravel(),
    }
    try:
        write_environment_levels(output, files, layout, attributes=attributes, half=half, clamp=clamp)
        if sh_path is not None:
            document = {
                "pbrtool": {"version": __version__, "command": command},
                "convention": "diffuse = diffuseColor * sum_i c_i Y_i(n); c_i = (A_l/pi) L_i with "
                              "A = (pi, 2pi/3, pi/4) (Ramamoorthi and Hanrahan 2001): E(n)/pi, linear Rec.709",
                "frame": "right-handed, +Y up; lat-long center is +Z (OpenEXR envmap)",
                "basis": [{"index": i, "l": l, "m": m, "Y": formula} for i, (l, m, formula) in enumerate(BASIS)],
                "coefficients": [[round(float(v), 9) for v in row] for row in coefficients],
            }
            write_text_atomic(sh_path, json.dumps(document, indent=2) + "\n")
        if irradiance is not None:
            cube = envmap.cube_to_image(irradiance_cube(env))
            write_exr(irradiance, cube, channels=["R", "G", "B"], half=half,
                      attributes={**attributes, "pbrtool:roughness": [1.0], "textureformat": "CubeFace Environment",
                                  "pbrtool:content": "diffuse irradiance E/pi"})
    except ImageWriteError as problem:
        raise InputProblem(str(problem)) from None
    except OSError as problem:
        raise InputProblem(f"cannot write: {problem}") from None
    if not quiet:
        seconds = time.perf_counter() - start
        shape = files[0].shape
        click.echo(f"wrote {output} ({layout}, level 0 {shape[1]}x{shape[0]}, {levels} levels, "
                   f"roughness {', '.join(f'{r:.3f}' for r in roughness)}; {result.lights} texels as exact lights; "
                   f"{samples} nodes/texel; {seconds:.1f} s)")
        for extra in (sh_path, irradiance):
            if extra is not None:
                click.echo(f"wrote {extra}")
