"""Pydantic schema of a look-dev scene file (JSON). Paths are relative to the scene file.

    {
      "name": "sky-lookdev",
      "environment": {"path": "sky.exr", "rotation": 0},      # or a preset: "studio", "sky", "white"
      "materials": ["../materials/gold.json", {"name": "red", "baseColor": [0.8, 0.1, 0.1]}],
      "sun": {"direction": [0.3, 0.8, 0.5], "lux": 100000, "kelvin": 5800},
      "camera": {"size": 256, "ev100": null, "fov": null},
      "output": "out",
      "quality": "default",                                    # draft | default | high
      "accuracy": 1e-3,                                        # optional target (overrides quality)
      "half": false
    }
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator

from pbrtool.material.jsonpos import pointer_escape
from pbrtool.material.schema import COLOR_TAGS, Material

__all__ = ["Scene", "EnvironmentRef", "SunSpec", "CameraSpec", "error_pointer", "error_message"]

Finite = Annotated[float, Field(strict=True, allow_inf_nan=False)]


def _plain_path(value: str) -> str:
    """A path a file system can take: no NUL byte or other control character."""
    bad = next((c for c in value if ord(c) < 32), None)
    if bad is not None:
        raise ValueError(f"a path cannot contain the control character {bad!r}; remove it")
    return value


PathText = Annotated[str, Field(min_length=1), AfterValidator(_plain_path)]
# a material is a path (a JSON string) or written inline (an object): each is checked as what it is,
# so an inline material's error names its property, not the string branch
MaterialEntry = Annotated[Annotated[PathText, Tag("path")] | Annotated[Material, Tag("inline")],
                          Discriminator(lambda v: "path" if isinstance(v, str) else "inline")]


class _Strict(BaseModel):
    # built at the first scene validated, not at import: linting material files never pays for it
    model_config = ConfigDict(extra="forbid", defer_build=True)


class EnvironmentRef(_Strict):
    path: PathText = Field(description="File relative to the scene, or a preset name.")
    rotation: Finite = 0.0
    scale: Annotated[float, Field(strict=False, ge=0, allow_inf_nan=False)] = Field(
        1.0, description="Multiplies the radiance (the presets are about 1 nit: 5000 makes the sky real-world).")


class SunSpec(_Strict):
    direction: Annotated[list[Finite], Field(min_length=3, max_length=3)]

    @field_validator("direction")
    @classmethod
    def _not_zero(cls, value: list[float]) -> list[float]:
        if all(v == 0 for v in value):
            raise ValueError("the sun direction cannot be zero; give a vector towards the sun, e.g. [0.3, 0.8, 0.5]")
        return value

    lux: Annotated[float, Field(strict=True, ge=0, allow_inf_nan=False)] = 100000.0
    kelvin: Annotated[float, Field(strict=True, ge=1000, le=40000, allow_inf_nan=False)] = 5800.0


class CameraSpec(_Strict):
    size: Annotated[int, Field(strict=True, ge=16, le=4096)] = 256
    ev100: Finite | None = None
    fov: Annotated[float, Field(strict=True, ge=1, le=120)] | None = None


class Scene(_Strict):
    name: str | None = None
    description: str | None = None
    environment: EnvironmentRef
    materials: Annotated[list[MaterialEntry], Field(min_length=1)]
    sun: SunSpec | None = None
    camera: CameraSpec = CameraSpec()
    output: PathText = "out"
    quality: Literal["draft", "default", "high"] = "default"
    accuracy: Annotated[float, Field(strict=True, gt=0, lt=1, allow_inf_nan=False)] | None = None
    half: bool = False


MATERIAL_TAGS = ("path", "inline")


def error_pointer(loc: tuple) -> str:
    """The JSON pointer of a validation error's location, without the union tags pydantic adds."""
    parts = list(loc)
    if len(parts) > 2 and parts[0] == "materials" and parts[2] in MATERIAL_TAGS:
        del parts[2]
    return "".join(f"/{pointer_escape(str(part))}" for part in parts if part not in COLOR_TAGS)


def error_message(item: dict) -> str:
    """pydantic's message without its "Value error, " prefix (our validators say it all)."""
    return str(item["msg"]).removeprefix("Value error, ")
