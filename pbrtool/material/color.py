"""Material colors: how a color was written, and its linear Rec.709 and sRGB-encoded values.

Colors are stored as the artist wrote them: sRGB-encoded ("#rrggbb", [r, g, b], {"srgb": ...}),
linear Rec.709 ({"linear": ...}), linear ACEScg ({"acescg": ...}) or linear values in any RGB
colourspace colour-science names ({"space": NAME, "rgb": [...]}, with "encoded": true when the
values carry that space's transfer function). Every conversion goes through colour-science:
the IEC 61966-2-1 sRGB transfer function, and `colour.RGB_to_RGB` to ITU-R BT.709 primaries with
CAT02 chromatic adaptation (the transform ACES specifies; between spaces of the same white
point it does nothing). colour-science is imported only when a conversion is actually needed:
linting sRGB-authored files never pays its import time.

A linear color may lie outside [0, 1] once in Rec.709 (measured gold is [1.059, 0.773, 0.307]):
that is possible, so not a schema error, but the renderer clamps it, which lint reports.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal

from pbrtool.colour_science import call, colour

__all__ = ["Color", "srgb_to_linear", "linear_to_srgb", "to_rec709", "colourspace_names", "CHROMATIC_ADAPTATION",
           "REC709"]

CHROMATIC_ADAPTATION = "CAT02"
REC709 = "ITU-R BT.709"


def _decode_srgb(values):
    return colour().models.eotf_sRGB(values)


def _encode_srgb(values):
    return colour().models.eotf_inverse_sRGB(values)


def _names() -> list[str]:
    return sorted(colour().models.RGB_COLOURSPACES)


def _convert(values, space: str, encoded: bool):
    return colour().models.RGB_to_RGB(list(values), space, REC709,
                                      chromatic_adaptation_transform=CHROMATIC_ADAPTATION, apply_cctf_decoding=encoded)


def srgb_to_linear(values):
    """sRGB-encoded to linear values, IEC 61966-2-1 EOTF (via colour-science)."""
    return call(_decode_srgb, values)


def linear_to_srgb(values):
    """Linear to sRGB-encoded values, IEC 61966-2-1 inverse EOTF (via colour-science)."""
    return call(_encode_srgb, values)


def colourspace_names() -> list[str]:
    """The RGB colourspaces colour-science knows, by the names it accepts."""
    return call(_names)


def to_rec709(values, space: str, encoded: bool = False) -> tuple[float, float, float]:
    """RGB in `space` (linear, or encoded by its transfer function) to linear Rec.709, CAT02."""
    return tuple(float(v) for v in call(_convert, tuple(values), space, encoded))


@dataclass(frozen=True)
class Color:
    """An RGB triple as written: `encoding` 'srgb' (Rec.709 primaries, sRGB-encoded), 'linear'
    (linear Rec.709), 'acescg' (linear AP1) or 'space' (`space`, linear unless `encoded`)."""

    values: tuple[float, float, float]
    encoding: Literal["srgb", "linear", "acescg", "space"] = "srgb"
    space: str | None = None
    encoded: bool = False

    @classmethod
    def from_hex(cls, text: str) -> Color:
        """'#rrggbb' (sRGB-encoded, 8 bits a channel)."""
        return cls(tuple(int(text[i : i + 2], 16) / 255.0 for i in (1, 3, 5)), "srgb")

    @cached_property
    def _rec709(self) -> tuple[float, float, float]:
        if self.encoding == "linear":
            return tuple(float(v) for v in self.values)
        if self.encoding == "srgb":
            return tuple(float(v) for v in srgb_to_linear(list(self.values)))
        space = "ACEScg" if self.encoding == "acescg" else self.space
        return to_rec709(self.values, space, self.encoded)

    def rec709(self) -> tuple[float, float, float]:
        """Linear Rec.709 values, unclamped: outside [0, 1] for colors out of its gamut."""
        return self._rec709

    def linear(self) -> tuple[float, float, float]:
        """Linear Rec.709 values clamped to [0, 1]: what the renderer shades with."""
        return tuple(min(max(v, 0.0), 1.0) for v in self._rec709)

    def gamut_excess(self) -> float:
        """How far the Rec.709 values lie outside [0, 1] (0 when inside)."""
        if self.encoding == "srgb":
            return 0.0  # encoded values in [0, 1] decode into [0, 1]
        return max(max(v - 1.0, -v, 0.0) for v in self._rec709)

    def srgb(self) -> tuple[float, float, float]:
        """sRGB-encoded values in [0, 1] (of the clamped linear values)."""
        if self.encoding == "srgb":
            return self.values
        return tuple(float(v) for v in linear_to_srgb(list(self.linear())))

    def srgb8(self) -> tuple[int, int, int]:
        """sRGB-encoded values as 0-255 integers, as artists read them in a color picker."""
        return tuple(int(round(255 * v)) for v in self.srgb())

    def to_json(self):
        """The form this color takes in a material file."""
        if self.encoding == "linear":
            return {"linear": list(self.values)}
        if self.encoding == "acescg":
            return {"acescg": list(self.values)}
        if self.encoding == "space":
            return {"space": self.space, "rgb": list(self.values), **({"encoded": True} if self.encoded else {})}
        return list(self.values)
