"""Job: bake the split-sum DFG table, measure its error, write it (EXR, C header, GLSL, PNG)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pbrtool import __version__
from pbrtool.errors import UsageError
from pbrtool.ibl.dfg import (
    DfgQuality,
    bake_rows,
    default_samples,
    error_texels,
    estimate_error,
    from_layout,
    reference_at,
    to_layout,
)
from pbrtool.io.files import check_output_folder, output_errors
from pbrtool.jobs.progress import Progress, stage
from pbrtool.workers import fork_pool

__all__ = ["DfgSettings", "DfgResult", "bake_dfg", "DFG_FORMATS", "default_output", "output_and_format"]

DFG_FORMATS = ("exr", "header", "glsl", "cmgen")
_DEFAULT_NAMES = {"exr": "dfg.exr", "header": "dfg.h", "glsl": "dfg.glsl", "cmgen": "dfg.inc"}
_CHANNELS = {"filament": "R=x G=y", "split-sum": "R=y-x G=x"}
TEXELS = "column i: NoV=(i+0.5)/size; scanline j from top: perceptual roughness=(j+0.5)/size"


def default_output(output_format: str) -> Path:
    return Path(_DEFAULT_NAMES[output_format])


EXTENSIONS = {".exr": "exr", ".h": "header", ".hpp": "header", ".glsl": "glsl", ".inc": "cmgen"}


def output_and_format(output: Path | None, given: str | None) -> tuple[Path, str]:
    """The output and its format: `given` (--format), else the one its extension names (OpenEXR for
    a name without one). A contradiction, or an extension no format writes, is a UsageError."""
    if output is None:
        return default_output(given or "exr"), given or "exr"
    suffix = Path(output).suffix.lower()
    implied = EXTENSIONS.get(suffix)
    names = ", ".join(f"{e} ({f})" for e, f in EXTENSIONS.items())
    if given is None:
        if suffix and implied is None:
            hint = "; for a picture of the table add --png FILE" if suffix == ".png" else ""
            raise UsageError(f"{output}: no DFG format is written as {suffix}; name it {names}, or give "
                             f"--format{hint}", option="-o")
        return Path(output), implied or "exr"
    if implied is not None and implied != given:
        kinds = {"exr": "an OpenEXR", "header": "a C/C++ header", "glsl": "a GLSL", "cmgen": "a cmgen include"}
        raise UsageError(f"{output} names {kinds[implied]} file, but --format {given} was given; drop --format or "
                         f"name the output {[e for e, f in EXTENSIONS.items() if f == given][0]}", option="--format")
    return Path(output), given


@dataclass
class DfgSettings:
    """What to bake and where. `output` None: compute only, write nothing."""

    size: int = 128
    cloth: bool = False
    layout: str = "filament"  # or "split-sum"
    method: str = "quadrature"  # or "mc"
    samples: int | None = None  # None: the method's default (ibl.dfg.default_samples)
    half: bool = False
    output: Path | None = None
    output_format: str = "exr"
    png: Path | None = None
    command: str | None = None  # recorded in the file; None: the equivalent pbrtool bake-dfg line
    jobs: int = 1  # processes for the table's rows and the error estimate's texels (the same bytes)

    @property
    def sample_count(self) -> int:
        return self.samples or default_samples(self.method, self.cloth)

    def check(self) -> None:
        if self.output_format == "cmgen" and self.layout != "filament":
            raise UsageError("--format cmgen holds Filament's multiscatter layout (x, y); drop --layout split-sum",
                             option="--layout")
        for path, option in ((self.output, "-o"), (self.png, "--png")):
            if path is not None:
                check_output_folder(path, option)

    def command_line(self) -> str:
        return self.command or (
            f"pbrtool bake-dfg --size {self.size} --layout {self.layout} --method {self.method} "
            f"--samples {self.sample_count}" + (" --cloth" if self.cloth else "") + (" --half" if self.half else ""))


@dataclass
class DfgResult:
    table: np.ndarray  # [N, N, 2 or 3] float64: x, y (and cloth), Filament's layout
    image: np.ndarray  # the table in the requested layout
    estimated_error: np.ndarray  # max abs error per channel, against an 8x finer quadrature
    attributes: dict
    files: list[Path] = field(default_factory=list)

    @property
    def channel_names(self) -> list[str]:
        names = ["x", "y", "cloth"] if self.attributes["pbrtool:layout"] == "filament" else ["scale", "bias", "cloth"]
        return names[: self.image.shape[-1]]


def _attributes(settings: DfgSettings, error: np.ndarray) -> dict:
    return {
        "pbrtool:version": __version__,
        "pbrtool:command": settings.command_line(),
        "pbrtool:table": "dfg",
        "pbrtool:size": settings.size,
        "pbrtool:layout": settings.layout,
        "pbrtool:channels": _CHANNELS[settings.layout] + (" B=cloth" if settings.cloth else ""),
        "pbrtool:method": settings.method,
        "pbrtool:samples": settings.sample_count,
        "pbrtool:texels": TEXELS,
        "pbrtool:estimatedMaxError": [float(e) for e in error],
    }


def _write(settings: DfgSettings, image: np.ndarray, attributes: dict) -> list[Path]:
    written = []
    files = _writers()
    if settings.output is not None:
        if settings.output_format == "header":
            files.write_dfg_header(settings.output, image, attributes, half=settings.half)
        elif settings.output_format == "glsl":
            files.write_dfg_glsl(settings.output, image, attributes)
        elif settings.output_format == "cmgen":
            files.write_dfg_cmgen(settings.output, image, attributes["pbrtool:command"])
        else:
            files.write_dfg_exr(settings.output, image, attributes, half=settings.half)
        written.append(settings.output)
    if settings.png is not None:
        files.write_dfg_png(settings.png, image)
        written.append(settings.png)
    return written


def _writers():
    """pbrtool.io.dfg_files: imported (with OpenImageIO) while the workers compute, or to write."""
    import pbrtool.io.dfg_files as dfg_files  # lazy: the 50 ms it takes overlap the bake

    return dfg_files


BAKE_ROWS = 8  # table rows a task
REFERENCE_TEXELS = 64  # error-estimate texels a task (each costs 8x a table texel or more)


def _task(arguments: tuple) -> tuple[str, np.ndarray, np.ndarray]:
    """One piece of the bake: ("table", rows, their texels) or ("reference", positions, their values)."""
    kind, size, where, cloth, quality = arguments
    if kind == "table":
        return kind, where, bake_rows(size, where, cloth=cloth, quality=quality)
    rows, columns, first = where
    return kind, np.arange(first, first + len(rows)), reference_at(size, rows, columns, cloth=cloth, quality=quality)


def _compute(settings: DfgSettings, quality: DfgQuality, advance) -> tuple[np.ndarray, np.ndarray]:
    """(table, reference values for the error estimate), in pieces of fixed size: the table's rows
    (BAKE_ROWS a piece) and the estimate's texels (REFERENCE_TEXELS), in this process or, with
    jobs > 1, in that many workers. A texel's value does not depend on which others it is computed
    with, so the result is the same to the byte whatever the count."""
    size, cloth = settings.size, settings.cloth
    rows, columns = error_texels(size)
    channels = 3 if cloth else 2
    table, reference = np.empty((size, size, channels)), np.empty((len(rows), channels))
    tasks = [("reference", size, (rows[i:i + REFERENCE_TEXELS], columns[i:i + REFERENCE_TEXELS], i), cloth, quality)
             for i in range(0, len(rows), REFERENCE_TEXELS)]
    tasks += [("table", size, np.arange(i, min(i + BAKE_ROWS, size)), cloth, quality)
              for i in range(0, size, BAKE_ROWS)]
    if settings.jobs > 1:
        pool = fork_pool(min(settings.jobs, len(tasks)))
        results = pool.imap_unordered(_task, tasks)  # the heavier reference pieces first
        _writers()  # while they compute
    else:
        pool, results = None, map(_task, tasks)
    try:
        for kind, where, values in results:
            if kind == "table":
                table[where] = values
                advance(len(where))
            else:
                reference[where] = values
    finally:
        if pool is not None:
            pool.terminate()
    return table, reference


def bake_dfg(settings: DfgSettings, progress: Progress | None = None) -> DfgResult:
    """Bake the table (progress in rows), measure its error, write the outputs."""
    settings.check()
    quality = DfgQuality(settings.method, settings.sample_count)
    with stage(progress, "DFG", settings.size) as advance:
        table, reference = _compute(settings, quality, advance)
    image = to_layout(table, settings.layout)
    stored = table
    if settings.half or settings.output_format == "cmgen":  # what the file holds: half floats
        image = image.astype(np.float16).astype(np.float64)
        stored = from_layout(image, settings.layout)
    error = estimate_error(settings.size, stored, cloth=settings.cloth, quality=quality, reference=reference)
    attributes = _attributes(settings, error)
    with output_errors():
        files = _write(settings, image, attributes)
    return DfgResult(table, image, error, attributes, files)
