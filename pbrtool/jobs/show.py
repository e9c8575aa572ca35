"""Job: the linear shading inputs a renderer derives from a material."""

from __future__ import annotations

from pathlib import Path

from pbrtool.errors import InputError
from pbrtool.io.files import read_input
from pbrtool.material.derived import ROUGHNESS_CLAMP, shading_inputs
from pbrtool.material.loading import MaterialError, load_material

__all__ = ["show", "TARGETS"]

TARGETS = tuple(ROUGHNESS_CLAMP)


def show(path: str | Path, target: str = "desktop") -> dict:
    """The derived inputs (diffuse color, f0, alpha, IOR, ...) by name; InputError if unusable."""
    path = str(path)
    try:
        loaded = load_material(read_input(path))
    except MaterialError as error:
        lines = [f"{path}:{i.line}:{i.column}: {i.message} (fix: {i.fix})" for i in error.issues]
        raise InputError("cannot load the material:\n" + "\n".join(lines)) from None
    except OSError as error:
        raise InputError(f"{path}: cannot read it: {error.strerror or error}") from None
    inputs = shading_inputs(loaded.material, ROUGHNESS_CLAMP[target]).to_dict()
    if loaded.material.metallic == 1:  # a pure metal: f0 is its base colour; no dielectric part, no IOR
        inputs["dielectric_f0"] = None
        inputs["ior"] = None
    return inputs
