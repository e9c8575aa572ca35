"""Material colors: how a color was written, and its sRGB-encoded and linear values.

Colors are stored as the artist wrote them. Conversion between sRGB encoding and linear goes
through colour-science (IEC 61966-2-1 transfer function), imported only when a conversion is
actually needed: linting sRGB-authored files never pays colour-science's import time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pbrtool.colour_science import colour

__all__ = ["Color", "srgb_to_linear", "linear_to_srgb"]


def srgb_to_linear(values):
    """sRGB-encoded to linear values, IEC 61966-2-1 EOTF (via colour-science)."""
    return colour().models.eotf_sRGB(values)


def linear_to_srgb(values):
    """Linear to sRGB-encoded values, IEC 61966-2-1 inverse EOTF (via colour-science)."""
    return colour().models.eotf_inverse_sRGB(values)


@dataclass(frozen=True)
class Color:
    """An RGB triple with its encoding ('srgb' or 'linear'), Rec.709 primaries, D65."""

    values: tuple[float, float, float]
    encoding: Literal["srgb", "linear"] = "srgb"

    @classmethod
    def from_hex(cls, text: str) -> Color:
        """'#rrggbb' (sRGB-encoded, 8 bits a channel)."""
        return cls(tuple(int(text[i : i + 2], 16) / 255.0 for i in (1, 3, 5)), "srgb")

    def srgb(self) -> tuple[float, float, float]:
        """sRGB-encoded values in [0, 1]."""
        if self.encoding == "srgb":
            return self.values
        return tuple(float(v) for v in linear_to_srgb(list(self.values)))

    def linear(self) -> tuple[float, float, float]:
        """Linear values (what shading uses)."""
        if self.encoding == "linear":
            return self.values
        return tuple(float(v) for v in srgb_to_linear(list(self.values)))

    def srgb8(self) -> tuple[int, int, int]:
        """sRGB-encoded values as 0-255 integers, as artists read them in a color picker."""
        return tuple(int(round(255 * v)) for v in self.srgb())

    def to_json(self):
        """The form this color takes in a material file."""
        if self.encoding == "linear":
            return {"linear": list(self.values)}
        return list(self.values)
