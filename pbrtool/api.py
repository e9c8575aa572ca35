"""pbrtool's Python API: the jobs the command line runs, with typed settings and results.

    from pathlib import Path
    from pbrtool import api

    gold = api.read_material("materials/gold.json")
    dfg = api.bake_dfg(api.DfgSettings(size=64, output=Path("dfg.exr")))
    sky, _ = api.read_source(api.write_preset("sky", Path("sky.exr"), width=256))
    ibl = api.prefilter_environment(sky, api.PrefilterSettings(size=32, output=Path("sky_ibl.exr")))
    errors = api.measure(sky, ibl, directions=50).by_level()  # level -> (median, p90)
    shot = api.preview(api.PreviewSettings(materials=["materials/gold.json"], ibl=Path("sky_ibl.exr"),
                                           size=64, output=Path("gold.exr")))

Errors are pbrtool.errors' InputError (an input that cannot be used), UsageError (settings
that do not work together) and OutputError (an output that could not be written).
"""

from pathlib import Path as _Path

from pbrtool import _package_check  # noqa: F401 - first: a folder named pbrtool beside a script is named as the cause
from pbrtool.errors import InputError, OutputError, PbrtoolError, UsageError
from pbrtool.ibl.accuracy import LevelErrors
from pbrtool.ibl.environment import Environment
from pbrtool.jobs.convert import ConvertResult, convert
from pbrtool.jobs.dfg import DfgResult, DfgSettings, bake_dfg
from pbrtool.jobs.env import write_preset as _write_preset
from pbrtool.jobs.lighting import load_environment
from pbrtool.jobs.lint import LintResult, LintSettings, format_report, lint
from pbrtool.jobs.prefilter import (
    PrefilterResult,
    PrefilterSettings,
    measure,
    prefilter,
    prefilter_environment,
    read_source,
)
from pbrtool.jobs.preview import PreviewOptions, PreviewResult, preview
from pbrtool.jobs.preview import load_materials as _load_materials
from pbrtool.jobs.scene import BatchResult, PlannedScene, bake_one, bake_scenes, plan_scene
from pbrtool.jobs.show import show
from pbrtool.material.schema import Material

PreviewSettings = PreviewOptions  # named as the other jobs' settings (PreviewOptions: the older name)

__all__ = [
    "BatchResult", "ConvertResult", "DfgResult", "DfgSettings", "Environment", "InputError", "LevelErrors",
    "LintResult", "LintSettings", "Material", "OutputError", "PbrtoolError", "PlannedScene", "PrefilterResult",
    "PrefilterSettings", "PreviewResult", "PreviewSettings", "UsageError", "bake_dfg", "bake_one", "bake_scenes",
    "convert", "format_report", "lint", "load_environment", "measure", "plan_scene", "prefilter",
    "prefilter_environment", "preview", "read_material", "read_source", "show", "write_preset",
]


def read_material(path: str | _Path) -> Material:
    """A material file as a validated Material; InputError naming its problems otherwise."""
    return _load_materials([path])[0][1]


def write_preset(preset: str, output: _Path, width: int = 1024) -> _Path:
    """Write a built-in environment (studio, sky, white) as an OpenEXR lat-long map; return its path."""
    _write_preset(preset, _Path(output), width)
    return _Path(output)
