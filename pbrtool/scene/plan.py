"""What a scene needs: the bakes and renders its materials require, each with its reason, and
what is skipped and why. Sample counts and the prefilter's quality come from quality presets or from an accuracy target
through error curves measured by the benchmarks (benchmarks/dfg_accuracy.py,
benchmarks/prefilter_accuracy.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pbrtool.ibl.levels import DEFAULT_LEVELS, levels_read
from pbrtool.material.derived import environment_lobes, shading_inputs, uses_cloth_dfg
from pbrtool.material.schema import Material

__all__ = ["Step", "Plan", "make_plan", "DFG_CURVE", "DFG_CLOTH_CURVE", "PREFILTER_CURVE", "LEVELS", "FACE"]

LEVELS = DEFAULT_LEVELS
FACE = 256
DFG_SIZE = 128

# measured max abs error of a 128^2 table by samples/texel (x, y worst), and of the cloth channel
DFG_CURVE = {64: 2.9e-3, 144: 3.6e-4, 256: 6.5e-5, 400: 2.4e-5, 576: 1.3e-5, 1024: 4.9e-6, 2304: 1.2e-6}
DFG_CLOTH_CURVE = {256: 7.1e-4, 400: 2.0e-4, 576: 6.9e-5, 1024: 1.3e-5, 2304: 4.8e-7}
# measured worst-level median relative error by prefilter quality, cheapest first: the worst of
# the captured OpenEXR maps (StageEnv, KernerEnv) at 200 directions, full size at 256-pixel faces
# (benchmarks/prefilter_accuracy.py: 0.40, 0.15, 0.08 %) and their 256x128 copies at 64-pixel faces
# (tests/ibl/test_real_maps.py, which checks these: 1.22, 0.08, 0.008 %)
PREFILTER_CURVE = {"draft": 1.5e-2, "default": 1.5e-3, "high": 8e-4}
QUALITY = {"draft": (64, "draft"), "default": (256, "default"), "high": (1024, "high")}


@dataclass
class Step:
    kind: str  # dfg, prefilter, sh, preview
    output: str  # file name in the output folder
    parameters: dict
    reason: str
    expected_error: float | None = None


@dataclass
class Plan:
    steps: list[Step]
    skipped: list[tuple[str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def step(self, kind: str) -> Step | None:
        return next((s for s in self.steps if s.kind == kind), None)


def _from_curve(curve: dict, target: float) -> tuple:
    """The cheapest setting (curves are listed cheapest first) whose measured error meets the
    target (else the best, and False)."""
    for setting, error in curve.items():
        if error <= target:
            return setting, error, True
    setting = list(curve)[-1]
    return setting, curve[setting], False


def _sample_counts(quality: str, accuracy: float | None, cloth: bool, notes: list[str]):
    """(DFG samples, its expected error, prefilter quality, its expected error)."""
    dfg_curve = DFG_CLOTH_CURVE if cloth else DFG_CURVE
    dfg_samples, prefilter_samples = QUALITY[quality]
    if quality == "default" and cloth:
        dfg_samples = 576  # the cloth channel needs it for 1e-4 (DFG_CLOTH_CURVE)
    dfg_error, prefilter_error = dfg_curve.get(dfg_samples), PREFILTER_CURVE.get(prefilter_samples)
    if accuracy is None:
        return dfg_samples, dfg_error, prefilter_samples, prefilter_error
    dfg_samples, dfg_error, ok = _from_curve(dfg_curve, accuracy)
    if not ok:
        notes.append(
            f"DFG: {accuracy:g} is below the best measured error; using {dfg_samples} samples ({dfg_error:.1e})"
        )
    prefilter_samples, prefilter_error, ok = _from_curve(PREFILTER_CURVE, accuracy)
    if not ok:
        notes.append(
            f"prefilter: {accuracy:g} is below the best measured median error; using "
            f"quality {prefilter_samples} ({prefilter_error:.1e})"
        )
    return dfg_samples, dfg_error, prefilter_samples, prefilter_error


def _levels_by_user(names: list[str], materials: list[Material]) -> dict[int, list[str]]:
    users: dict[int, list[str]] = {}
    for name, m in zip(names, materials):
        for what, r in environment_lobes(m):
            for level in levels_read(r, LEVELS):
                users.setdefault(level, []).append(f"{name} {what}")
    return users


def _prefilter_step(names, materials, quality: str, error, skipped: list) -> Step:
    users = _levels_by_user(names, materials)
    low, high = max(min(users) - 1, 0), min(max(users) + 1, LEVELS - 1)
    levels = list(range(low, high + 1))
    unused = [k for k in range(LEVELS) if k not in levels]
    if unused:
        skipped.append(
            (
                f"prefiltered levels {unused}",
                "no material's roughness reads them; the file holds "
                "resampled copies of the nearest computed level there",
            )
        )
    reason = (
        "levels read by "
        + "; ".join(f"{k}: {', '.join(sorted(set(users[k])))}" for k in sorted(users))
        + " (plus one level either side for interpolation)"
    )
    return Step(
        "prefilter",
        "environment_ibl.exr",
        {"face": FACE, "levels": LEVELS, "computed": levels, "quality": quality},
        reason,
        error,
    )


def _lit_steps(names, materials, inputs, quality, accuracy, skipped, notes) -> list[Step]:
    """The bakes of a scene with at least one lit material: DFG, prefilter, SH."""
    cloth_users = [n for n, m in zip(names, materials) if uses_cloth_dfg(m)]
    dfg_samples, dfg_error, prefilter_samples, prefilter_error = _sample_counts(
        quality, accuracy, bool(cloth_users), notes
    )
    reason = "specular image-based lighting (E = x + f0 (y - x), multiscatter 1 + f0 (1/y - 1))"
    if cloth_users:
        reason += f"; cloth channel for {', '.join(cloth_users)}"
    else:
        skipped.append(("DFG cloth channel", "no cloth or sheen material"))
    steps = [
        Step(
            "dfg", "dfg.exr", {"size": DFG_SIZE, "samples": dfg_samples, "cloth": bool(cloth_users)}, reason, dfg_error
        ),
        _prefilter_step(names, materials, prefilter_samples, prefilter_error, skipped),
    ]
    diffuse = [
        n
        for n, m in zip(names, inputs)
        if m.shading_model == "cloth" or (m.shading_model == "lit" and max(m.diffuse_color) > 0)
    ]
    if diffuse:
        steps.append(Step("sh", "environment_sh.json", {"bands": 3}, f"diffuse irradiance for {', '.join(diffuse)}"))
    else:
        skipped.append(("SH irradiance", "no material has a diffuse lobe (all metals)"))
    coat = [n for n, m in zip(names, inputs) if m.shading_model == "lit" and m.clear_coat > 0]
    aniso = [n for n, m in zip(names, inputs) if m.shading_model == "lit" and m.anisotropy != 0]
    notes.append(f"clear-coat lobe: {', '.join(coat) if coat else 'no material (not computed)'}")
    notes.append(f"anisotropic lobe: {', '.join(aniso) if aniso else 'no material (not computed)'}")
    return steps


def make_plan(
    names: list[str],
    materials: list[Material],
    *,
    quality: str = "default",
    accuracy: float | None = None,
    sun: bool = False,
) -> Plan:
    """The steps for these materials (names for messages)."""
    inputs = [shading_inputs(m) for m in materials]
    steps, skipped, notes = [], [], []
    if any(m.shading_model != "unlit" for m in inputs):
        steps = _lit_steps(names, materials, inputs, quality, accuracy, skipped, notes)
    else:
        skipped.append(("DFG table, prefiltered environment, SH", "every material is unlit"))
    steps.append(
        Step(
            "preview",
            "preview.exr",
            {"spheres": len(materials), "mode": "fast", "sun": sun},
            "preview spheres of every material with the scene's bakes (and preview.png)",
            None,
        )
    )
    return Plan(steps, skipped, notes)
