"""`pbrtool prefilter`: a GGX-prefiltered environment mip chain, SH and irradiance."""

from __future__ import annotations

import time
from pathlib import Path

import click

from pbrtool.cli.options import echo_json, finite, invocation, json_option, quiet_option
from pbrtool.cli.progress import progress_factory
from pbrtool.jobs.prefilter import FORMATS, PIXEL_FORMATS, QUALITIES, PrefilterSettings, output_format_for
from pbrtool.jobs.prefilter import prefilter as prefilter_job
from pbrtool.jobs.process import usable_cores


def _power_of_two(ctx, param, value):
    if value is not None and (value < 4 or value > 2048 or value & (value - 1)):
        raise click.BadParameter(f"{value} is not a power of two between 4 and 2048")
    return value


@click.command("prefilter")
@click.argument("environment", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path), default=None,
              help="Output [default, in the current folder: <input name>_ibl.exr; with --format ktx the folder "
                   "<input name>/; with --format ktx2 <input name>_ibl.ktx2].")
@click.option("--format", "output_format", type=click.Choice(FORMATS), default=None,
              help="[default: from -o: .exr, .ktx2, an existing folder for ktx; else exr] "
                   "exr: a mip-mapped OpenEXR envmap (texels on the face edges, OpenEXR's convention); "
                   "ktx: the folder cmgen -x DIR -f ktx writes for Filament (DIR_ibl.ktx, DIR_skybox.ktx, sh.txt); "
                   "ktx2: a KTX2 cube map for glTF viewers. Both KTX formats hold GPU texels, each the "
                   "prefiltered radiance through its center.")
@click.option("--pixel-format", type=click.Choice(PIXEL_FORMATS), default=None,
              help="KTX texel format [default: r11f_g11f_b10f for ktx, as cmgen; rgba16f for ktx2]; ktx also "
                   "takes rgb16f, rgba16f, rgb32f, ktx2 rgba32f.")
@click.option("--no-mirror", is_flag=True, help="KTX: flip the faces in x, as cmgen --no-mirror does (for maps "
              "already mirrored).")
@click.option("--size", type=int, default=256, show_default=True, callback=_power_of_two, metavar="4..2048",
              help="Face size of level 0, a power of two (lat-long levels are 4 w x 2 w).")
@click.option("--levels", type=click.IntRange(1, 12), default=None,
              help="Prefiltered levels, level k at roughness 1 - sqrt(1 - k/(L-1)) [default: 5, down to size/16].")
@click.option("--quality", type=click.Choice(QUALITIES), default="default", show_default=True,
              help="Speed against accuracy, on captured and lossy maps: default median <= 0.5 %, 90th percentile "
                   "<= 2 %; high <= 0.1 % / 0.5 % in about 2.5x the time; draft <= 0.4 % / 1.2 % in about 0.6x "
                   "(docs/accuracy.md).")
@click.option("--layout", type=click.Choice(["cube", "latlong"]), default="cube", show_default=True,
              help="cube: six faces as a 1:6 strip; latlong: 4 w x 2 w levels (both in OpenEXR's envmap convention).")
@click.option("--rotate", type=finite(-1e6, 1e6), default=0.0, show_default=True, metavar="DEGREES",
              help="Turn the input environment about +Y first.")
@click.option("--sh", "sh_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write 9 RGB SH irradiance coefficients (JSON).")
@click.option("--sh-only", is_flag=True, help="Only project the SH to the --sh file: no prefiltering, no -o output "
              "(a diffuse-only light in a fraction of the time).")
@click.option("--irradiance", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the diffuse irradiance E/pi as a 32 x 32 cube map.")
@click.option("--sanitize", is_flag=True, help="Replace what cannot be radiance with 0: NaN, infinity, and negatives "
              "that hold over 25 % of a channel's energy. Not needed for lossy maps: their ringing is filtered "
              "signed and the outputs clamped at 0.")
@click.option("--ldr", is_flag=True, help="Accept an 8-bit image (PNG, JPEG), decoding sRGB to linear; its range "
              "is clipped, so lights come out far too dim.")
@click.option("--half", is_flag=True, help="Store half floats (values above 65504 are an error unless --clamp).")
@click.option("--clamp", is_flag=True, help="With --half, clamp values above 65504.")
@click.option("--jobs", type=click.IntRange(1, 256), default=None, metavar="N",
              help="Processes for the convolutions [default: every usable core]; the same output whatever N.")
@quiet_option
@json_option
def prefilter(environment, output, output_format, pixel_format, no_mirror, size, levels, quality, layout,
              rotate, sh_path, sh_only, irradiance, sanitize, ldr, half, clamp, jobs, quiet, as_json):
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
      pbrtool prefilter sky.exr --format ktx -o sky_ibl      (for Filament: gltf_viewer --ibl sky_ibl)
      pbrtool prefilter sky.exr --format ktx2 --irradiance sky_lambertian.ktx2
      pbrtool prefilter sky.exr --sh-only --sh sky_sh.json
    """
    output_format = output_format_for(output, output_format)
    default = {"exr": f"{environment.stem}_ibl.exr", "ktx": environment.stem, "ktx2": f"{environment.stem}_ibl.ktx2"}
    settings = PrefilterSettings(size=size, levels=levels, quality=quality, layout=layout,
                                 rotate=rotate, sanitize=sanitize, ldr=ldr, half=half, clamp=clamp,
                                 output=output or Path(default[output_format]), sh_path=sh_path,
                                 irradiance_path=irradiance, output_format=output_format, pixel_format=pixel_format,
                                 mirror=not no_mirror, command=invocation(), sh_only=sh_only,
                                 jobs=jobs or usable_cores())
    start = time.perf_counter()
    result = prefilter_job(environment, settings, progress=progress_factory(quiet or as_json))
    if as_json:
        echo_json({"command": "prefilter", "files": result.files, "seconds": round(time.perf_counter() - start, 3),
                   "format": output_format, "levels": settings.level_count,
                   "roughness": [float(r) for r in result.roughness], "quality": quality,
                   "clusters": result.clusters, "sanitized_pixels": result.replaced, "note": result.note,
                   "clamped_texels": result.clamped.texels,
                   "sh": [[float(v) for v in row] for row in result.sh]})
        return
    if result.note:
        click.echo(result.note, err=True)
    if quiet:
        return
    if result.replaced:
        click.echo(f"sanitized {result.replaced} pixels of {environment} (NaN, infinite or negative -> 0)", err=True)
    if sh_only:
        click.echo(f"wrote {result.files[0]} (9 RGB SH irradiance coefficients; {time.perf_counter() - start:.2f} s)")
        return
    shape = result.levels[0].shape
    if output_format == "exr":
        what = f"{layout}, level 0 {shape[1]}x{shape[1] * 6 if layout == 'cube' else shape[0]}"
    else:
        what = f"{output_format} {settings.texel_format} cube, level 0 faces {shape[1]}x{shape[1]}, texel centers"
    click.echo(f"wrote {result.files[0]} ({what}, {settings.level_count} levels, "
               f"roughness {', '.join(f'{r:.3f}' for r in result.roughness)}; {quality} quality; "
               f"{time.perf_counter() - start:.1f} s)")
    for extra in result.files[1:]:
        click.echo(f"wrote {extra}")
