"""`pbrtool preview`: material spheres under an environment, split-sum or Monte Carlo."""

from __future__ import annotations

import math
import time
from pathlib import Path

import click

from pbrtool.cli.options import echo_json, finite, invocation, json_option, quiet_option
from pbrtool.cli.progress import progress_factory
from pbrtool.jobs.preview import GRID_PARAMETERS, PreviewOptions, PreviewResult
from pbrtool.jobs.preview import preview as preview_job
from pbrtool.jobs.process import usable_cores


def _grid(ctx, param, values):
    sweeps = []
    for value in values:
        name, sep, numbers = value.partition("=")
        if not sep or name not in GRID_PARAMETERS:
            raise click.BadParameter(f"{value!r}: write NAME=v1,v2,... with NAME one of {', '.join(GRID_PARAMETERS)}")
        try:
            values = tuple(float(v) for v in numbers.split(","))
            if not all(math.isfinite(v) for v in values):
                raise ValueError
            sweeps.append((name, values))
        except ValueError:
            raise click.BadParameter(f"{value!r}: the values must be numbers separated by commas") from None
    if len(sweeps) > 2:
        raise click.BadParameter("at most two --grid sweeps (columns, then rows)")
    return tuple(sweeps)


def _direction(ctx, param, value):
    if value is None:
        return None
    try:
        x, y, z = (float(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(f"{value!r}: write X,Y,Z towards the sun, e.g. 0.3,0.8,0.5") from None
    if not all(math.isfinite(c) for c in (x, y, z)):
        raise click.BadParameter(f"{value!r}: the components must be finite numbers")
    if x == y == z == 0:
        raise click.BadParameter("the sun direction cannot be zero")
    return (x, y, z)


def _camera(aperture, shutter, iso):
    camera = (aperture, shutter, iso)
    if all(v is None for v in camera):
        return None
    if any(v is None for v in camera):
        raise click.BadParameter("give --aperture, --shutter and --iso together", param_hint="--aperture")
    return camera


def _report(options: PreviewOptions, result: PreviewResult, seconds: float) -> None:
    image = result.image.radiance
    height, width = image.shape[:2]
    output = options.output
    spheres = f"{result.spheres} sphere{'s' if result.spheres != 1 else ''}"
    click.echo(f"wrote {output} ({width}x{height}, {spheres}, {options.mode} mode, {seconds:.1f} s)")
    if options.png_path is not None:
        click.echo(f"wrote {options.png_path} (EV100 {result.ev100:.2f}, ACES filmic, sRGB)")
    if options.mode == "reference":
        click.echo(f"wrote {output.with_name(output.stem + '_stderr.exr')} (per-pixel standard error)")
    if options.compare:
        metrics = result.metrics
        for path in result.files:
            if path.name.endswith(("_reference.exr", "_reference.png", "_error.exr", "_error.png")):
                click.echo(f"wrote {path}")
        noise = metrics["reference_noise"]
        if metrics["noise_below_a_third"]:
            quality = f"reference at {metrics['reference_spp']} spp, noise RMS {noise:.3g}, below a third of the error"
        else:
            quality = (f"reference at {metrics['reference_spp']} spp, noise RMS {noise:.3g}, NOT below a third of the "
                       f"error: corrected for noise, RMSE {metrics['rmse_noise_corrected']:.4g}")
        click.echo(f"fast vs reference: RMSE {metrics['rmse']:.4g} cd/m^2 ({100 * metrics['relative_rmse']:.3g} % of "
                   f"the spheres' mean radiance, {metrics['mean_radiance']:.4g} cd/m^2), max error "
                   f"{metrics['max_error']:.4g} cd/m^2, PSNR {metrics['psnr_db']:.1f} dB ({quality})")


def _samples_per_pixel(spp: int | None, samples: int | None) -> int:
    """--spp, or its older spelling --samples (not both with different counts)."""
    if spp is not None and samples is not None and spp != samples:
        raise click.BadParameter(f"--spp {spp} and --samples {samples} are one option; give --spp", param_hint="--spp")
    return spp or samples or 64


@click.command("preview")
@click.argument("materials", nargs=-1, type=click.Path(exists=True, dir_okay=False, allow_dash=True))
@click.option("--material", "gltf_materials", multiple=True, metavar="NAME",
              help="Of the glTF assets given, draw only this material (name or index); repeatable.")
@click.option("--env", "env", default=None,
              help="Environment: an EXR/HDR file, or a preset (studio, sky, white) [default: studio; "
                   "with --ibl, the --ibl file's own level 0].")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=Path("preview.exr"),
              show_default=True, help="Linear EXR output.")
@click.option("--png", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Tone-mapped PNG [default: the output name with .png].")
@click.option("--no-png", is_flag=True, help="Do not write the PNG.")
@click.option("--no-labels", is_flag=True, help="Do not name the spheres in the PNG (names and swept values).")
@click.option("--size", type=click.IntRange(16, 4096), default=256, show_default=True, help="Pixels per sphere.")
@click.option("--fov", type=finite(1.0, 120.0), default=None, help="Perspective field of view (degrees).")
@click.option("--alpha", is_flag=True, help="Transparent background (RGBA output).")
@click.option("--grid", multiple=True, callback=_grid, metavar="NAME=v1,v2,...",
              help="Sweep a parameter, one sphere a value (twice: columns, then rows).")
@click.option("--mode", type=click.Choice(["fast", "reference"]), default="fast", show_default=True,
              help="fast: split-sum IBL as a real-time renderer; reference: Monte Carlo ground truth.")
@click.option("--spp", "spp", type=click.IntRange(2, 1 << 16), default=None,
              help="Reference mode: samples per pixel [default: 64].")
@click.option("--samples", "samples", type=click.IntRange(2, 1 << 16), default=None, hidden=True,
              help="The older spelling of --spp.")
@click.option("--seed", type=click.IntRange(0, None), default=0, show_default=True,
              help="Reference mode: the same seed gives the same image.")
@click.option("--jobs", type=click.IntRange(1, 256), default=None, metavar="N",
              help="Reference mode: processes to shade with (1: this one alone, no second process for "
                   "colour conversions either) [default: every usable core]; the image is the same whatever N.")
@click.option("--compare", is_flag=True, help="Render both modes; write the error image and print RMSE, max, PSNR.")
@click.option("--ibl", type=click.Path(exists=True, path_type=Path), default=None,
              help="Prebaked light: a cube from pbrtool prefilter (OpenEXR, KTX2), or a Filament IBL folder "
                   "(pbrtool prefilter --format ktx, or cmgen -x): the fast mode's specular (its levels) and "
                   "diffuse (its SH) light; without --env also the background (its level 0).")
@click.option("--sun", callback=_direction, default=None, metavar="X,Y,Z", help="Add a directional sun from X,Y,Z.")
@click.option("--sun-lux", type=finite(0, None), default=100000.0, show_default=True,
              help="The sun's illuminance (lux) on a surface facing it.")
@click.option("--sun-kelvin", type=finite(1000, 40000), default=5800.0, show_default=True,
              help="The sun's colour temperature (K).")
@click.option("--env-scale", type=finite(0, None), default=1.0, show_default=True,
              help="Multiply the environment's radiance (nits).")
@click.option("--ev100", type=finite(-30, 40), default=None, help="Exposure for the PNG [default: automatic].")
@click.option("--aperture", type=finite(0.5, 64), default=None, help="f-stop (with --shutter, --iso).")
@click.option("--shutter", type=finite(1e-6, 60), default=None, help="Seconds.")
@click.option(
    "--iso", type=finite(25, 409600), default=None, help="Sensitivity (with --aperture, --shutter)."
)
@click.option("--no-energy-compensation", is_flag=True, help="Single-scattering specular only.")
@click.option(
    "--diffuse",
    type=click.Choice(["lambert", "burley"]),
    default="lambert",
    show_default=True,
    help="Diffuse model: Lambert, or Burley's (Disney) with retro-reflection.",
)
@click.option("--target", type=click.Choice(["desktop", "mobile"]), default="desktop", show_default=True,
              help="The renderer's roughness clamp: desktop 0.045, mobile 0.089 (Filament on Android, iOS, web).")
@quiet_option
@json_option
def preview(
    materials,
    gltf_materials,
    env,
    output,
    png,
    no_png,
    no_labels,
    size,
    fov,
    alpha,
    grid,
    mode,
    spp,
    samples,
    seed,
    jobs,
    compare,
    ibl,
    sun,
    sun_lux,
    sun_kelvin,
    env_scale,
    ev100,
    aperture,
    shutter,
    iso,
    no_energy_compensation,
    diffuse,
    target,
    quiet, as_json):
    """Render material spheres under an environment, to a linear EXR and a tone-mapped PNG.

    Materials are pbrtool files or glTF assets (.gltf, .glb: every material, or those named by
    --material), textures included. With no material, renders a neutral chart swept over
    roughness and metallic.

    \b
    Examples:
      pbrtool preview --env studio.exr
      pbrtool preview materials/gold.json --env studio.exr -o gold.exr --png gold.png
      pbrtool preview materials/gold.json --ibl studio_ibl.exr   (from pbrtool prefilter)
      pbrtool preview materials/plastic.json --grid roughness=0,0.25,0.5,0.75,1 --env sky
      pbrtool preview materials/copper.json --mode reference --spp 256 --compare
      pbrtool preview model.glb --material Brass --env sky
    """
    options = PreviewOptions(
        materials=materials,
        gltf_materials=gltf_materials,
        env=env,
        ibl=ibl,
        grid=grid,
        size=size,
        fov=fov,
        alpha=alpha,
        mode=mode,
        spp=_samples_per_pixel(spp, samples),
        seed=seed,
        compare=compare,
        sun=sun,
        sun_lux=sun_lux,
        sun_kelvin=sun_kelvin,
        env_scale=env_scale,
        ev100=ev100,
        camera=_camera(aperture, shutter, iso),
        energy_compensation=not no_energy_compensation,
        diffuse=diffuse,
        target=target,
        jobs=jobs or usable_cores(),
        output=output,
        png=png,
        write_png=not no_png,
        labels=not no_labels,
        command=invocation(),
    )
    start = time.perf_counter()
    result = preview_job(options, progress=progress_factory(quiet or as_json))
    if as_json:
        echo_json({"command": "preview", "files": result.files, "seconds": round(time.perf_counter() - start, 3),
                   "mode": mode, "spheres": result.spheres, "ev100": result.ev100, "compare": result.metrics,
                   "note": result.note})
        return
    if result.note:
        click.echo(result.note, err=True)
    if not quiet:
        _report(options, result, time.perf_counter() - start)
