"""Job: prefilter an environment into GGX levels (OpenEXR), with SH and an irradiance cube."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pbrtool import __version__
from pbrtool.errors import InputError, UsageError
from pbrtool.ibl import envmap
from pbrtool.ibl.accuracy import LevelErrors, prefilter_errors, random_directions
from pbrtool.ibl.environment import Clamped, Environment
from pbrtool.ibl.irradiance import irradiance_cube, irradiance_faces, sh_irradiance
from pbrtool.ibl.levels import DEFAULT_LEVELS
from pbrtool.ibl.prefilter import QUALITIES as QUALITY_PRESETS
from pbrtool.ibl.prefilter import PrefilterQuality, prefilter_levels
from pbrtool.io.environments import EnvironmentFile, read_environment
from pbrtool.io.filament_ibl import write_filament_ibl
from pbrtool.io.files import check_output_folder, inputs_record, output_errors
from pbrtool.io.images import use_threads, write_exr
from pbrtool.io.ktx import KTX1_FORMATS, KTX2_FORMATS, format_limit, text_value, write_ktx1, write_ktx2
from pbrtool.io.prefiltered import write_prefiltered
from pbrtool.io.sh_json import write_sh_json
from pbrtool.jobs.progress import Progress, stage
from pbrtool.shading.sh import mirror_x, to_shader

__all__ = ["PrefilterSettings", "PrefilterResult", "prefilter", "prefilter_environment", "read_source",
           "output_format_for",
           "read_source_file", "measure",
           "METHOD", "QUALITIES"]

QUALITIES = tuple(QUALITY_PRESETS)
FORMATS = ("exr", "ktx", "ktx2")
DEFAULT_PIXEL_FORMAT = {"ktx": "r11f_g11f_b10f", "ktx2": "rgba16f"}
PIXEL_FORMATS = tuple(sorted(set(KTX1_FORMATS) | set(KTX2_FORMATS)))
IRRADIANCE_FACE = 32
METHOD = "convolution: GGX lobe summed over source texels and first-moment clusters, band by band in distance"


def output_format_for(output: Path | None, given: str | None) -> str:
    """The format of `pbrtool prefilter -o OUTPUT`: `given` (--format), else the one the name's
    extension says (.exr, .ktx2; Filament's folder for an existing folder; OpenEXR for a name
    without an extension). A `.ktx` name (Filament's format
    is a folder of three files), an extension no format writes, or one that contradicts --format
    is a UsageError."""
    suffix = Path(output).suffix.lower() if output is not None else ""
    implied = {".exr": "exr", ".ktx2": "ktx2", ".ktx": "ktx"}.get(suffix)
    folder = "--format ktx writes a Filament folder (NAME/NAME_ibl.ktx, NAME_skybox.ktx, sh.txt): give -o NAME"
    if given is None:
        if implied == "ktx":
            raise UsageError(f"{output}: {folder}, or --format ktx2 -o NAME.ktx2 for one KTX2 file", option="-o")
        if output is not None and Path(output).is_dir():
            return "ktx"  # a folder: Filament's
        if suffix and implied is None:
            raise UsageError(f"{output}: no prefilter format is written as {suffix}; name it .exr (OpenEXR) or "
                             ".ktx2, or give --format", option="-o")
        return implied or "exr"
    if given == "ktx" and implied is not None:
        raise UsageError(f"{output}: {folder}", option="-o")
    if implied is not None and implied != given:
        raise UsageError(f"{output} names {'a KTX2' if implied == 'ktx2' else 'an OpenEXR'} file, but --format {given} "
                         "was given; drop --format or rename the output", option="--format")
    return given


@dataclass
class PrefilterSettings:
    """How to prefilter and where to write. `output` None: compute only."""

    size: int = 256  # face size of level 0 (lat-long levels are 4 w x 2 w)
    levels: int | None = None  # None: 5, or fewer for small faces
    quality: str = "default"  # draft, default or high (pbrtool.ibl.prefilter.QUALITIES)
    layout: str = "cube"  # or "latlong"
    rotate: float = 0.0  # degrees about +Y
    sanitize: bool = False
    ldr: bool = False  # accept an 8-bit display image, decoded from sRGB (its range is clipped)
    half: bool = False
    clamp: bool = False
    output: Path | None = None
    sh_path: Path | None = None
    irradiance_path: Path | None = None
    computed: set[int] | None = None  # only these levels; the others are resampled from the nearest
    command: str | None = None  # recorded in the files; None: the equivalent pbrtool prefilter line
    output_format: str = "exr"  # exr (OpenEXR envmap), ktx (Filament's IBL folder), ktx2 (glTF viewers)
    pixel_format: str | None = None  # ktx: r11f_g11f_b10f (default), rgb16f, rgba16f, rgb32f; ktx2: rgba16f, rgba32f
    mirror: bool = True  # ktx/ktx2: False flips x, as cmgen --no-mirror
    sh_only: bool = False  # only project the SH (to sh_path): no level is computed or written
    jobs: int = 1  # processes for the convolutions (the same bytes for any count)

    @property
    def texel_format(self) -> str | None:
        """The engine pixel format (None for OpenEXR)."""
        if self.output_format == "exr":
            return None
        return self.pixel_format or DEFAULT_PIXEL_FORMAT[self.output_format]

    @property
    def level_count(self) -> int:
        return self.levels if self.levels is not None else min(DEFAULT_LEVELS, self.size.bit_length())

    def check(self, source: Path | None = None) -> None:
        """UsageError for settings that cannot work together."""
        if self.quality not in QUALITIES:
            raise UsageError(f"unknown quality {self.quality!r}; choose one of {', '.join(QUALITIES)}",
                             option="--quality")
        if self.size < 1 or self.size & (self.size - 1):
            raise UsageError(f"{self.size} is not a power of two", option="--size")
        if self.level_count > self.size.bit_length():
            raise UsageError(f"{self.level_count} levels need a face of at least {2 ** (self.level_count - 1)}",
                             option="--levels")
        self._check_format()
        if self.sh_only and (self.sh_path is None or self.irradiance_path is not None):
            raise UsageError("--sh-only writes only the SH: give --sh FILE, and no --irradiance", option="--sh-only")
        outputs = (self.sh_path,) if self.sh_only else (self.output, self.sh_path, self.irradiance_path)
        targets = [t for t in outputs if t is not None]
        for target in targets:
            if source is not None and Path(target).resolve() == Path(source).resolve():
                raise UsageError(f"{target} is the input; choose another output name")
        if len({Path(t).resolve() for t in targets}) < len(targets):
            raise UsageError("-o, --sh and --irradiance must be different files", option="--sh")
        for target, option in ((self.output, "-o"), (self.sh_path, "--sh"), (self.irradiance_path, "--irradiance")):
            if target is not None and not (option == "-o" and self.output_format == "ktx"):  # a folder it makes
                check_output_folder(target, option)

    def _check_format(self) -> None:
        if self.output_format not in FORMATS:
            raise UsageError(f"unknown format {self.output_format!r}; choose one of {', '.join(FORMATS)}",
                             option="--format")
        engine = self.output_format != "exr"
        if self.clamp and not (self.half or engine):
            raise UsageError("--clamp only applies with --half or an engine format", option="--clamp")
        if engine and (self.half or self.layout != "cube" or self.computed is not None):
            raise UsageError(f"--format {self.output_format} writes GPU cube maps: its pixel format comes from "
                             "--pixel-format, and --half and --layout latlong do not apply", option="--format")
        if not engine and (self.pixel_format is not None or not self.mirror):
            raise UsageError("--pixel-format and --no-mirror apply to --format ktx and ktx2", option="--pixel-format")
        allowed = KTX1_FORMATS if self.output_format == "ktx" else KTX2_FORMATS
        if engine and self.texel_format not in allowed:
            raise UsageError(f"--format {self.output_format} takes the pixel formats {', '.join(allowed)}",
                             option="--pixel-format")

    def command_line(self, source_name: str) -> str:
        return self.command or (
            f"pbrtool prefilter {source_name} --size {self.size} --levels {self.level_count} "
            f"--quality {self.quality} --layout {self.layout} --rotate {self.rotate:g}"
            + (" --sanitize" if self.sanitize else "") + (" --ldr" if self.ldr else "")
            + (" --half" if self.half else "")
            + (" --clamp" if self.clamp else "")
            + (f" --format {self.output_format} --pixel-format {self.texel_format}" if self.texel_format else "")
            + ("" if self.mirror else " --no-mirror"))


@dataclass
class PrefilterResult:
    levels: list[np.ndarray]  # cube [6, w, w, 3] or lat-long [2w, 4w, 3] float32 per level
    roughness: np.ndarray  # perceptual roughness per level
    sh: np.ndarray  # [9, 3] SH irradiance coefficients (pbrtool.io.sh_json's convention)
    clusters: int  # clusters of the finest level the texels were merged into (about the source's texels)
    computed: list[int]  # levels computed (the others are resampled copies)
    replaced: int = 0  # input pixels sanitized
    files: list[Path] = field(default_factory=list)
    note: str | None = None  # what the reader found (ringing kept signed, --ldr decoding) and the outputs' clamping
    clamped: Clamped = field(default_factory=Clamped)  # written values clamped at 0 (from a signed source)


def read_source(path: Path, rotate: float = 0.0, sanitize: bool = False) -> tuple[Environment, int]:
    """An environment file as an Environment, and how many pixels `sanitize` replaced."""
    environment, source = read_source_file(path, rotate, sanitize)
    return environment, source.replaced


def read_source_file(path: Path, rotate: float = 0.0, sanitize: bool = False,
                     ldr: bool = False) -> tuple[Environment, EnvironmentFile]:
    """An environment file as an Environment, and what reading it found (pbrtool.io.environments)."""
    source = read_environment(Path(path), sanitize=sanitize, ldr=ldr)
    image = source.image if source.layout == "latlong" else envmap.image_to_cube(source.image)
    return Environment(source.layout, image, rotation=rotate), source


def _fill_levels(result, computed: set[int], face: int) -> list[np.ndarray]:
    """Levels nobody reads: the nearest computed one, resampled to the level's face size."""
    levels = list(result.levels)
    for k, level in enumerate(levels):
        if level is None:
            nearest = min(computed, key=lambda c: abs(c - k))
            w = max(face >> k, 1)
            resampled = envmap.cube_lookup(result.levels[nearest], envmap.unit_cube_directions(w))
            levels[k] = resampled.reshape(6, w, w, 3).astype(np.float32)
    return levels


def _within_limit(levels: list[np.ndarray], settings: PrefilterSettings, where: str,
                  pixel_format: str | None = None) -> list[np.ndarray]:
    """The levels, checked against the pixel format's largest value (clamped with --clamp)."""
    pixel_format = pixel_format or settings.texel_format
    limit = format_limit(pixel_format)
    peak = max(float(level.max()) for level in levels)
    if peak <= limit:
        return levels
    if not settings.clamp:
        over = sum(int((level > limit).any(axis=-1).sum()) for level in levels)
        raise InputError(f"{where}: {over} texels exceed the {pixel_format} maximum {limit:g} (peak "
                         f"{peak:.4g}); pass --clamp to clamp them, or --pixel-format rgb32f / rgba32f")
    return [np.minimum(level, np.float32(limit)) for level in levels]


def _engine_keys(settings: PrefilterSettings, attributes: dict) -> dict[str, bytes]:
    """KTX key/values: the writer, and the provenance the OpenEXR attributes carry."""
    keys = {"KTXwriter": text_value(f"pbrtool {__version__}"),
            "pbrtool:command": text_value(attributes["pbrtool:command"]),
            "pbrtool:mirror": text_value(str(int(settings.mirror)))}
    if "pbrtool:inputs" in attributes:
        keys["pbrtool:inputs"] = text_value(attributes["pbrtool:inputs"])
    return keys


def _write_irradiance(settings: PrefilterSettings, env: Environment, attributes: dict, result) -> None:
    """--irradiance: E/pi as a GPU cube (.ktx, .ktx2) or an OpenEXR envmap cube (any other name)."""
    path = settings.irradiance_path
    suffix = path.suffix.lower()
    if suffix in (".ktx", ".ktx2"):
        kind = suffix[1:]
        pixel_format = settings.texel_format if settings.output_format == kind else DEFAULT_PIXEL_FORMAT[kind]
        faces = _within_limit([result.clamped.clamp(irradiance_faces(env, IRRADIANCE_FACE, mirror=settings.mirror))],
                              settings, str(path), pixel_format)
        (write_ktx2 if kind == "ktx2" else write_ktx1)(path, faces, pixel_format, _engine_keys(settings, attributes))
    else:
        cube = envmap.cube_to_image(result.clamped.clamp(irradiance_cube(env)))
        write_exr(path, cube, channels=["R", "G", "B"], half=settings.half,
                  attributes={**attributes, "pbrtool:levels": settings.level_count, "pbrtool:layout": settings.layout,
                              "pbrtool:roughness": [1.0], "pbrtool:sh": result.sh.ravel(),
                              "textureformat": "CubeFace Environment", "pbrtool:content": "diffuse irradiance E/pi"})
    result.files.append(path)


def _write_levels(settings: PrefilterSettings, result: PrefilterResult, attributes: dict) -> None:
    """The prefiltered levels: an OpenEXR envmap, a Filament IBL folder or a KTX2 cube."""
    output = settings.output
    if output is None:
        return
    if settings.output_format == "exr":
        write_prefiltered(output, result.levels, settings.layout, roughness=result.roughness, sh=result.sh,
                          attributes=attributes, half=settings.half, clamp=settings.clamp)
        result.files.append(output)
        return
    result.levels = _within_limit(result.levels, settings, str(output))
    keys = _engine_keys(settings, attributes)
    if settings.output_format == "ktx":
        frame = result.sh if settings.mirror else mirror_x(result.sh)
        keys.pop("pbrtool:mirror")  # the folder's writer records it
        result.files += write_filament_ibl(output, result.levels, to_shader(frame), mirror=settings.mirror,
                                           pixel_format=settings.texel_format, keys=keys)
    else:
        write_ktx2(output, result.levels, settings.texel_format, keys)
        result.files.append(output)


def prefilter_environment(env: Environment, settings: PrefilterSettings, source_name: str = "environment",
                          progress: Progress | None = None, sh: np.ndarray | None = None,
                          replaced: int = 0, inputs: str | None = None) -> PrefilterResult:
    """Prefilter an Environment and write the settings' outputs (SH projected unless given).
    OpenEXR levels are OpenEXR envmaps; KTX and KTX2 levels GPU faces at texel centers."""
    settings.check()
    count = settings.level_count
    if settings.computed is not None and settings.layout != "cube":
        raise UsageError("computing only some levels needs the cube layout")
    layout = settings.layout if settings.output_format == "exr" else "gpu"
    with stage(progress, "prefilter", count) as advance:
        raw = prefilter_levels(env, settings.size, count, layout=layout, needed=settings.computed,
                               mirror=settings.mirror, quality=PrefilterQuality(settings.quality),
                               progress=advance, jobs=settings.jobs, sh=sh is None)
    computed = sorted(settings.computed) if settings.computed is not None else list(range(count))
    levels = _fill_levels(raw, set(computed), settings.size) if settings.computed is not None else raw.levels
    coefficients = sh if sh is not None else raw.sh  # every source texel
    clamped = Clamped()  # the SH stay signed, as Filament's
    result = PrefilterResult([clamped.clamp(level) for level in levels], raw.roughness, coefficients, raw.clusters,
                             computed, replaced, clamped=clamped)
    attributes = {"pbrtool:version": __version__, "pbrtool:command": settings.command_line(source_name),
                  "pbrtool:source": source_name, "pbrtool:method": METHOD,
                  "pbrtool:quality": settings.quality}
    if inputs is not None:
        attributes["pbrtool:inputs"] = inputs
    if settings.computed is not None:
        attributes["pbrtool:computedLevels"] = computed
    with output_errors():
        _write_levels(settings, result, attributes)
        if settings.sh_path is not None:
            write_sh_json(settings.sh_path, result.sh, attributes["pbrtool:command"])
            result.files.append(settings.sh_path)
        if settings.irradiance_path is not None:
            _write_irradiance(settings, env, attributes, result)
    return result


def project_sh(env: Environment, settings: PrefilterSettings, source_name: str, replaced: int = 0) -> PrefilterResult:
    """The SH path: the irradiance SH of every source texel, written to settings.sh_path; no level
    is computed (the same coefficients the full path writes)."""
    coefficients = sh_irradiance(env)
    result = PrefilterResult([], np.zeros(0), coefficients, 0, [], replaced)
    with output_errors():
        write_sh_json(settings.sh_path, coefficients, settings.command_line(source_name) + " --sh-only")
    result.files.append(settings.sh_path)
    return result


def prefilter(source: Path, settings: PrefilterSettings,
              progress: Progress | None = None) -> PrefilterResult:
    """Read an environment file (lat-long or cube, EXR or HDR) and prefilter it (with
    settings.sh_only, only project its SH)."""
    source = Path(source)
    settings.check(source)
    use_threads(settings.jobs)  # the file's decompression too
    if not source.is_file():
        raise InputError(f"{source}: " + ("not a regular file (a folder, device or FIFO); name an environment map"
                                           if source.exists() else "no such file"))
    env, found = read_source_file(source, settings.rotate, settings.sanitize, settings.ldr)
    if settings.sh_only:
        result = project_sh(env, settings, source.name, found.replaced)
    else:
        result = prefilter_environment(env, settings, source.name, progress, replaced=found.replaced,
                                       inputs=inputs_record([("environment", source)]))
    result.note = found.note(source)
    if found.negative and not settings.sh_only:
        result.note += "; " + result.clamped.phrase()
    return result


def measure(environment: Environment, result: PrefilterResult, directions: int = 200, seed: int = 0) -> LevelErrors:
    """The cube levels' relative error against brute force (every source texel) at random
    directions, as benchmarks/prefilter_accuracy.py defines it. Costs directions x texels."""
    if any(level.ndim != 4 for level in result.levels):
        raise UsageError("measuring needs the cube layout")
    return prefilter_errors(environment, result.levels, result.roughness, random_directions(directions, seed))
