"""colour-science, imported on first use and without its optional-plotting warning.

colour-science takes most of a second to import, so commands that never convert a color
(`pbrtool lint` on sRGB files) never import it.
"""

from __future__ import annotations

import warnings

__all__ = ["colour"]


def colour():
    """The colour-science package."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message='"Matplotlib" related API')
        import colour as module
    return module
