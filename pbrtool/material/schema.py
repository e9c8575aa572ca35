"""Pydantic schema of Filament's material model (DESIGN.md "Material model").

The schema accepts only what is mathematically possible (a roughness in [0, 1], a finite IOR
>= 1, a color of three components); whether a possible value is *plausible* is lint's job.
Defaults follow Filament's shaders. Pydantic's `model_fields_set` tells which properties a
file actually set, which the lint rules use (a default is never "set on a metal").
"""

from __future__ import annotations

import difflib
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_serializer, field_validator

from pbrtool.material.color import Color, colourspace_names

__all__ = ["Material", "SHADING_MODELS", "COLOR_TAGS", "PROPERTY_NAMES", "TEXTURE_PROPERTIES"]

SHADING_MODELS = ("lit", "cloth", "unlit")


def _number(**bounds) -> Any:
    return Annotated[float, Field(strict=True, allow_inf_nan=False, **bounds)]


Unit = _number(ge=0.0, le=1.0)
Finite = _number()
NonNegative = _number(ge=0.0)
UnitTriple = Annotated[list[Unit], Field(min_length=3, max_length=3)]
FiniteTriple = Annotated[list[Finite], Field(min_length=3, max_length=3)]
NonNegativeTriple = Annotated[list[NonNegative], Field(min_length=3, max_length=3)]
TexturePath = Annotated[str, Field(min_length=1, pattern=r"^[^\x00-\x1f\x7f]+$")]
HexColor = Annotated[str, Field(pattern=r"^#[0-9a-fA-F]{6}$")]


class _SrgbColor(BaseModel):
    model_config = ConfigDict(extra="forbid")
    srgb: UnitTriple


class _LinearColor(BaseModel):
    model_config = ConfigDict(extra="forbid")
    linear: NonNegativeTriple


class _AcescgColor(BaseModel):
    model_config = ConfigDict(extra="forbid")
    acescg: NonNegativeTriple


class _SpaceColor(BaseModel):
    model_config = ConfigDict(extra="forbid")
    space: str = Field(min_length=1)
    rgb: NonNegativeTriple
    encoded: bool = False

    @field_validator("space")
    @classmethod
    def _known_space(cls, name: str) -> str:
        known = colourspace_names()
        if name not in known:
            close = difflib.get_close_matches(name, known, n=3, cutoff=0.5)
            hint = f"did you mean {', '.join(repr(c) for c in close)}?" if close else "see colour.RGB_COLOURSPACES"
            raise ValueError(f"{name!r} is not an RGB colourspace colour-science knows; {hint}")
        return name


# Union members are tagged so that error locations say which form was meant; loc entries in
# angle brackets are these tags, not JSON keys (loading strips them from pointers).
COLOR_TAGS = ("<hex>", "<rgb>", "<srgb>", "<linear>", "<acescg>", "<space>")


def _color_form(value: Any) -> str | None:
    if isinstance(value, str):
        return "<hex>"
    if isinstance(value, list):
        return "<rgb>"
    if isinstance(value, dict):
        for key in ("linear", "acescg", "space"):
            if key in value and "srgb" not in value:
                return f"<{key}>"
        return "<srgb>"
    return None


ColorInput = Annotated[
    Annotated[HexColor, Tag("<hex>")]
    | Annotated[UnitTriple, Tag("<rgb>")]
    | Annotated[_SrgbColor, Tag("<srgb>")]
    | Annotated[_LinearColor, Tag("<linear>")]
    | Annotated[_AcescgColor, Tag("<acescg>")]
    | Annotated[_SpaceColor, Tag("<space>")],
    Discriminator(
        _color_form,
        custom_error_type="color_type",
        custom_error_message='a color is "#rrggbb", [r, g, b], {"srgb"|"linear"|"acescg": [r, g, b]} or '
                             '{"space": NAME, "rgb": [r, g, b]}',
    ),
]


def _to_color(value: Any) -> Color | None:
    if value is None or isinstance(value, Color):
        return value
    if isinstance(value, str):
        return Color.from_hex(value)
    if isinstance(value, _LinearColor):
        return Color(tuple(value.linear), "linear")
    if isinstance(value, _AcescgColor):
        return Color(tuple(value.acescg), "acescg")
    if isinstance(value, _SpaceColor):
        return Color(tuple(value.rgb), "space", value.space, value.encoded)
    if isinstance(value, _SrgbColor):
        return Color(tuple(value.srgb), "srgb")
    return Color(tuple(value), "srgb")


class Material(BaseModel):
    """One material in Filament's model; property names and defaults as in Filament's shaders."""

    model_config = ConfigDict(extra="forbid", arbitrary_types_allowed=True, frozen=True, validate_default=True)

    name: str | None = Field(None, min_length=1, description="Display name.")
    description: str | None = Field(None, description="Free text: what it is, and the source of its values.")
    shadingModel: Literal["lit", "cloth", "unlit"] = "lit"
    baseColor: ColorInput = Field([1.0, 1.0, 1.0], description="Diffuse albedo (dielectric) or f0 (metal).")
    metallic: Unit = 0.0
    roughness: Unit = Field(1.0, description="Perceptual roughness; alpha = roughness^2.")
    reflectance: Unit = Field(0.5, description="Dielectric f0 = 0.16 reflectance^2.")
    ior: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=1.0)] | None = Field(
        None, description="Index of refraction, instead of reflectance: f0 = ((ior-1)/(ior+1))^2."
    )
    clearCoat: Unit = 0.0
    clearCoatRoughness: Unit = 0.0
    anisotropy: _number(ge=-1.0, le=1.0) = 0.0
    anisotropyDirection: FiniteTriple = Field([1.0, 0.0, 0.0], description="Tangent-space direction.")
    sheenColor: ColorInput | None = Field(None, description="Sheen (lit) or cloth specular color.")
    sheenRoughness: Unit = 0.0
    emissive: NonNegativeTriple = Field([0.0, 0.0, 0.0], description="Linear RGB emitted luminance, nits (cd/m^2).")
    ambientOcclusion: Unit = 1.0
    baseColorTexture: TexturePath | None = Field(
        None, description="sRGB image multiplying baseColor (its alpha: coverage), relative to the file.")
    metallicRoughnessTexture: TexturePath | None = Field(
        None, description="Linear image: G multiplies roughness, B metallic (glTF's layout; ORM works).")
    normalTexture: TexturePath | None = Field(None, description="Tangent-space normal map (glTF's +Y up).")

    @field_validator("baseColor", "sheenColor", mode="after")
    @classmethod
    def _colors(cls, value: Any) -> Color | None:
        return _to_color(value)

    @field_serializer("baseColor", "sheenColor")
    def _dump_colors(self, value: Color | None):
        return None if value is None else value.to_json()

    def with_changes(self, **changes) -> Material:
        """A copy with some properties changed, validated like a file (ValidationError if not)."""
        return Material.model_validate({**self.model_dump(exclude_unset=True), **changes})

    @property
    def metallic_factor(self) -> float:
        """What multiplies the metallic texture's B: `metallic` where given, else 1 when there is a
        metallicRoughnessTexture (glTF's default factor, so that the texture's values are used)."""
        if self.metallicRoughnessTexture is not None and not self.is_set("metallic"):
            return 1.0
        return self.metallic

    def is_set(self, name: str) -> bool:
        """Whether the file gave this property (as opposed to taking the default)."""
        return name in self.model_fields_set


PROPERTY_NAMES = tuple(Material.model_fields)
TEXTURE_PROPERTIES = ("baseColorTexture", "metallicRoughnessTexture", "normalTexture")
