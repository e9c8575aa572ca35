"""colour-science, imported on first use and without its optional-plotting warning.

colour-science takes most of a second to import, so commands that never convert a color
(`pbrtool lint` on sRGB files) never import it.
"""

from __future__ import annotations

import warnings

__all__ = ["colour", "rec709_luminance_weights"]


def colour():
    """The colour-science package."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message='"Matplotlib" related API')
        import colour as module
    return module


_LUMINANCE_WEIGHTS = None


def rec709_luminance_weights():
    """Y row of the Rec.709 RGB -> XYZ matrix (D65): luminance of linear RGB is rgb @ weights."""
    global _LUMINANCE_WEIGHTS
    if _LUMINANCE_WEIGHTS is None:
        space = colour().RGB_COLOURSPACES["ITU-R BT.709"]
        _LUMINANCE_WEIGHTS = space.matrix_RGB_to_XYZ[1].copy()
    return _LUMINANCE_WEIGHTS
