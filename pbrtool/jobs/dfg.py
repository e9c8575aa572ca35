"""Job: bake the split-sum DFG table, measure its error, write it (EXR, C header, GLSL, PNG)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pbrtool import __version__
from pbrtool.errors import UsageError
from pbrtool.ibl.dfg import (
    DfgQuality,
    bake,
    default_samples,
    error_texels,
    estimate_error,
    from_layout,
    reference_at,
    to_layout,
)
from pbrtool.io.dfg_files import write_dfg_cmgen, write_dfg_exr, write_dfg_glsl, write_dfg_header, write_dfg_png
from pbrtool.io.files import output_errors
from pbrtool.jobs.progress import Progress, stage
from pbrtool.workers import fork_pool

__all__ = ["DfgSettings", "DfgResult", "bake_dfg", "DFG_FORMATS", "default_output"]

DFG_FORMATS = ("exr", "header", "glsl", "cmgen")
_DEFAULT_NAMES = {"exr": "dfg.exr", "header": "dfg.h", "glsl": "dfg.glsl", "cmgen": "dfg.inc"}
_CHANNELS = {"filament": "R=x G=y", "split-sum": "R=y-x G=x"}
TEXELS = "column i: NoV=(i+0.5)/size; scanline j from top: perceptual roughness=(j+0.5)/size"


def default_output(output_format: str) -> Path:
    return Path(_DEFAULT_NAMES[output_format])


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
    jobs: int = 1  # processes: the error estimate's reference is computed beside the bake

    @property
    def sample_count(self) -> int:
        return self.samples or default_samples(self.method, self.cloth)

    def check(self) -> None:
        if self.output_format == "cmgen" and self.layout != "filament":
            raise UsageError("--format cmgen holds Filament's multiscatter layout (x, y); drop --layout split-sum",
                             option="--layout")

    def command_line(self) -> str:
        return self.command or (
            f"pbrtool bake-dfg --size {self.size} --layout {self.layout} --method {self.method} "
            f"--samples {self.sample_count}" + (" --cloth" if self.cloth else "") + (" --half" if self.half else ""))


@dataclass
class DfgResult:
    table: np.ndarray  # [N, N, 2 or 3] float64: x, y (and cloth), Filament's layout
    image: np.ndarray  # the table in the requested layout
    estimated_error: np.ndarray  # max abs error per channel, against a 16x finer quadrature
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
    if settings.output is not None:
        if settings.output_format == "header":
            write_dfg_header(settings.output, image, attributes, half=settings.half)
        elif settings.output_format == "glsl":
            write_dfg_glsl(settings.output, image, attributes)
        elif settings.output_format == "cmgen":
            write_dfg_cmgen(settings.output, image, attributes["pbrtool:command"])
        else:
            write_dfg_exr(settings.output, image, attributes, half=settings.half)
        written.append(settings.output)
    if settings.png is not None:
        write_dfg_png(settings.png, image)
        written.append(settings.png)
    return written


def _reference_part(arguments: tuple) -> np.ndarray:
    size, rows, columns, cloth, quality = arguments
    return reference_at(size, rows, columns, cloth=cloth, quality=quality)


def _reference(settings: DfgSettings, quality: DfgQuality, bake_table):
    """(table, reference values for the error estimate): with jobs > 1 the reference quadrature
    runs in workers, in pieces, while this process bakes (each texel's value is its own, so the
    pieces are the values of one call)."""
    rows, columns = error_texels(settings.size)
    if settings.jobs <= 1:
        table = bake_table()
        return table, reference_at(settings.size, rows, columns, cloth=settings.cloth, quality=quality)
    pieces = np.array_split(np.arange(len(rows)), settings.jobs)
    with fork_pool(settings.jobs) as pool:
        pending = pool.map_async(_reference_part, [(settings.size, rows[p], columns[p], settings.cloth, quality)
                                                   for p in pieces])
        table = bake_table()
        reference = np.concatenate(pending.get())
    return table, reference


def bake_dfg(settings: DfgSettings, progress: Progress | None = None) -> DfgResult:
    """Bake the table (progress in rows), measure its error, write the outputs."""
    settings.check()
    quality = DfgQuality(settings.method, settings.sample_count)
    with stage(progress, "DFG", settings.size) as advance:
        table, reference = _reference(settings, quality, lambda: bake(settings.size, cloth=settings.cloth,
                                                                      quality=quality, progress=advance))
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
