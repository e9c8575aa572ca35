"""`pbrtool preview`: material spheres under an environment, split-sum or Monte Carlo."""

from __future__ import annotations

import itertools
import time
from pathlib import Path

import click

from pbrtool.cli.options import InputProblem
from pbrtool.cli.progress import progress_bar

GRID_PARAMETERS = ("roughness", "metallic", "reflectance", "clearCoat", "clearCoatRoughness", "anisotropy",
                   "sheenRoughness")
DEFAULT_CHART = (("roughness", (0.0, 0.25, 0.5, 0.75, 1.0)), ("metallic", (0.0, 1.0)))
NEUTRAL = {"name": "neutral", "baseColor": [0.8, 0.8, 0.8]}


def _grid(ctx, param, values):
    sweeps = []
    for value in values:
        name, sep, numbers = value.partition("=")
        if not sep or name not in GRID_PARAMETERS:
            raise click.BadParameter(f"{value!r}: write NAME=v1,v2,... with NAME one of {', '.join(GRID_PARAMETERS)}")
        try:
            sweeps.append((name, tuple(float(v) for v in numbers.split(","))))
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
    if x == y == z == 0:
        raise click.BadParameter("the sun direction cannot be zero")
    return (x, y, z)


@click.command("preview")
@click.argument("materials", nargs=-1, type=click.Path(exists=True, dir_okay=False, allow_dash=True))
@click.option("--env", "env", default=None,
              help="Environment: an EXR/HDR file, or a preset (studio, sky, white) [default: studio; "
                   "with --ibl, the --ibl file's own level 0].")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=Path("preview.exr"),
              show_default=True, help="Linear EXR output.")
@click.option("--png", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Tone-mapped PNG [default: the output name with .png].")
@click.option("--no-png", is_flag=True, help="Do not write the PNG.")
@click.option("--size", type=click.IntRange(16, 4096), default=256, show_default=True, help="Pixels per sphere.")
@click.option("--fov", type=click.FloatRange(1.0, 120.0), default=None, help="Perspective field of view (degrees).")
@click.option("--alpha", is_flag=True, help="Transparent background (RGBA output).")
@click.option("--grid", multiple=True, callback=_grid, metavar="NAME=v1,v2,...",
              help="Sweep a parameter, one sphere a value (twice: columns, then rows).")
@click.option("--mode", type=click.Choice(["fast", "reference"]), default="fast", show_default=True,
              help="fast: split-sum IBL as a real-time renderer; reference: Monte Carlo ground truth.")
@click.option("--spp", type=click.IntRange(2, 1 << 16), default=64, show_default=True,
              help="Reference mode: samples per pixel.")
@click.option("--seed", type=click.IntRange(0, None), default=0, show_default=True,
              help="Reference mode: the same seed gives the same image.")
@click.option("--compare", is_flag=True, help="Render both modes; write the error image and print RMSE, max, PSNR.")
@click.option("--ibl", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="A prefiltered cube from pbrtool prefilter: the fast mode's specular (its levels) and "
                   "diffuse (its SH) light; without --env also the background (its level 0).")
@click.option("--sun", callback=_direction, default=None, metavar="X,Y,Z", help="Add a directional sun from X,Y,Z.")
@click.option("--sun-lux", type=click.FloatRange(0, None), default=100000.0, show_default=True)
@click.option("--sun-kelvin", type=click.FloatRange(1000, 40000), default=5800.0, show_default=True)
@click.option("--env-scale", type=click.FloatRange(0, None), default=1.0, show_default=True,
              help="Multiply the environment's radiance (nits).")
@click.option("--ev100", type=float, default=None, help="Exposure for the PNG [default: automatic].")
@click.option("--aperture", type=click.FloatRange(0.5, 64), default=None, help="f-stop (with --shutter, --iso).")
@click.option("--shutter", type=click.FloatRange(1e-6, 60), default=None, help="Seconds.")
@click.option("--iso", type=click.FloatRange(25, 409600), default=None)
@click.option("--no-energy-compensation", is_flag=True, help="Single-scattering specular only.")
@click.option("--diffuse", type=click.Choice(["lambert", "burley"]), default="lambert", show_default=True)
@click.option("-q", "--quiet", is_flag=True)
def preview(materials, env, output, png, no_png, size, fov, alpha, grid, mode, spp, seed, compare, ibl, sun,
            sun_lux, sun_kelvin, env_scale, ev100, aperture, shutter, iso, no_energy_compensation, diffuse, quiet):
    """Render material spheres under an environment, to a linear EXR and a tone-mapped PNG.

    With no material, renders a neutral chart swept over roughness and metallic.

    \b
    Examples:
      pbrtool preview --env studio.exr
      pbrtool preview materials/gold.json --env studio.exr -o gold.exr --png gold.png
      pbrtool preview materials/gold.json --ibl studio_ibl.exr   (from pbrtool prefilter)
      pbrtool preview materials/plastic.json --grid roughness=0,0.25,0.5,0.75,1 --env sky
      pbrtool preview materials/copper.json --mode reference --spp 256 --compare
    """
    import numpy as np

    from pbrtool.cli.scene_inputs import load_environment, prefilter_ibl, read_ibl, sun_color
    from pbrtool.ibl.environment import Environment
    from pbrtool.colour_science import rec709_luminance_weights, start_import
    from pbrtool.ibl.dfg import DfgQuality
    from pbrtool.io.files import read_input
    from pbrtool.io.images import ImageWriteError, write_exr, write_png
    from pbrtool.material.derived import shading_inputs, uses_cloth_dfg
    from pbrtool.material.loading import MaterialError, load_material
    from pbrtool.material.schema import Material
    from pbrtool.render.model import DfgTable
    from pbrtool.render.preview import PreviewSettings, Sun, error_metrics, render_preview
    from pbrtool.render.tonemap import auto_ev100, ev100_from_camera, exposure_from_ev100, to_srgb8

    camera = (aperture, shutter, iso)
    if any(v is not None for v in camera) and not all(v is not None for v in camera):
        raise click.BadParameter("give --aperture, --shutter and --iso together", param_hint="--aperture")
    if ev100 is not None and aperture is not None:
        raise click.BadParameter("give --ev100 or --aperture/--shutter/--iso, not both", param_hint="--ev100")
    if ibl is not None and mode == "reference" and not compare:
        raise click.BadParameter("--ibl is for the fast mode", param_hint="--ibl")

    start = time.perf_counter()
    sources = []
    for path in materials:
        try:
            sources.append((Path(path).stem if path != "-" else "stdin", load_material(read_input(path)).material))
        except MaterialError as problem:
            details = "; ".join(f"{i.line}:{i.column} {i.message}" for i in problem.issues)
            raise InputProblem(f"{path}: not a usable material ({details}); run pbrtool lint {path}") from None
    sweeps = list(grid)
    if not sources:
        sources = [("neutral", Material.model_validate(NEUTRAL))]
        if not sweeps:
            sweeps = list(DEFAULT_CHART)
    spheres = []
    for _, material in sources:
        if not sweeps:
            spheres.append(material)
            continue
        for values in itertools.product(*[v for _, v in sweeps[::-1]]):
            changes = dict(zip([n for n, _ in sweeps[::-1]], values))
            try:
                spheres.append(material.with_changes(**changes))
            except ValueError as problem:  # a sweep value outside the parameter's domain
                raise click.BadParameter(f"{changes}: {problem}", param_hint="--grid") from None
    columns = len(sweeps[0][1]) if sweeps else len(spheres)
    # colour-science (material colors, PNG) imports on a thread meanwhile: this first part
    # (files, prefiltering, DFG rows) converts no color
    start_import()
    prebaked = read_ibl(ibl, spheres, env_scale) if ibl is not None else None
    if env is None and prebaked is not None:
        environment = Environment("cube", prebaked.levels[0])
    else:
        environment = Environment("latlong", load_environment(env or "studio", env_scale))
    modes = ["fast", "reference"] if compare else [mode]
    lighting = None
    if "fast" in modes:
        lighting = prebaked if prebaked is not None else prefilter_ibl(environment, size, spheres)
    dfg = DfgTable.on_demand(64, cloth=any(uses_cloth_dfg(m) for m in spheres), quality=DfgQuality("quadrature", 256))
    inputs = [shading_inputs(m) for m in spheres]
    sun_light = None
    if sun is not None:
        direction = np.asarray(sun, np.float64)
        sun_light = Sun(direction / np.linalg.norm(direction), sun_lux, sun_color(sun_kelvin))

    settings = PreviewSettings(cell=size, columns=columns, fov_deg=fov, mode=mode, spp=spp, seed=seed,
                               energy_compensation=not no_energy_compensation, diffuse_model=diffuse,
                               sun=sun_light, alpha=alpha)
    images = {}
    for current in modes:
        settings.mode = current
        with progress_bar(size, current, quiet) as advance:  # rows of the cells
            images[current] = render_preview(inputs, settings, environment, dfg,
                                             lighting if current == "fast" else None, progress=advance)
    main_image = images[mode]

    spheres_mask = main_image.sphere_mask
    if ev100 is None:
        if aperture is not None:
            ev100 = ev100_from_camera(aperture, shutter, iso)
        else:
            luminance = main_image.radiance[spheres_mask] @ rec709_luminance_weights()
            ev100 = auto_ev100(luminance)
    exposure = exposure_from_ev100(ev100)
    command = f"pbrtool preview --mode {mode} --size {size} --spp {spp} --seed {seed}"
    attributes = {"pbrtool:version": __import__("pbrtool").__version__, "pbrtool:command": command,
                  "pbrtool:mode": mode, "pbrtool:ev100": float(ev100), "pbrtool:spheres": len(inputs),
                  "pbrtool:units": "scene-referred radiance, cd/m^2 (nits), linear Rec.709"}
    rgb = main_image.radiance
    image = np.concatenate([rgb, main_image.alpha[..., None]], axis=-1) if alpha else rgb
    channels = ["R", "G", "B", "A"] if alpha else ["R", "G", "B"]
    png_path = None if no_png else (png or output.with_suffix(".png"))
    try:
        write_exr(output, image, channels=channels, attributes=attributes)
        if png_path is not None:
            write_png(png_path, to_srgb8(rgb, exposure, main_image.alpha if alpha else None))
        if mode == "reference" and main_image.standard_error is not None:
            write_exr(output.with_name(output.stem + "_stderr.exr"), main_image.standard_error,
                      channels=["R", "G", "B"], attributes=attributes)
        if compare:
            difference = np.abs(images["fast"].radiance - images["reference"].radiance)
            write_exr(output.with_name(output.stem + "_error.exr"), difference, channels=["R", "G", "B"],
                      attributes=attributes)
    except ImageWriteError as problem:
        raise InputProblem(str(problem)) from None
    if quiet:
        return
    seconds = time.perf_counter() - start
    height, width = rgb.shape[:2]
    click.echo(f"wrote {output} ({width}x{height}, {len(inputs)} spheres, {mode} mode, {seconds:.1f} s)")
    if png_path is not None:
        click.echo(f"wrote {png_path} (EV100 {ev100:.2f}, ACES filmic, sRGB)")
    if mode == "reference":
        click.echo(f"wrote {output.with_name(output.stem + '_stderr.exr')} (per-pixel standard error)")
    if compare:
        metrics = error_metrics(images["fast"].radiance, images["reference"].radiance, spheres_mask)
        stderr = float(np.sqrt(np.mean(images["reference"].standard_error[spheres_mask] ** 2)))
        click.echo(f"wrote {output.with_name(output.stem + '_error.exr')}")
        click.echo(f"fast vs reference: RMSE {metrics['rmse']:.4g}, max error {metrics['max_error']:.4g}, "
                   f"PSNR {metrics['psnr_db']:.1f} dB (reference noise RMS {stderr:.3g})")
