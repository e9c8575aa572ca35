"""colour-science, imported on first use, without its optional-dependency warnings, and
optionally in the background.

colour-science takes 0.4 s to import (1 s where SciPy is installed, which it then imports), so
commands that never convert a color (`pbrtool lint` on sRGB files) never import it, and
commands that will (`pbrtool preview`) start the import on a thread while they read files and
build rays: `start_import()`. The import system's module lock makes `colour()` wait for that
thread's import rather than start a second one.
"""

from __future__ import annotations

import sys
import threading
import types
import warnings

__all__ = ["colour", "start_import", "importing", "rec709_luminance_weights"]

# colour-science warns at import that the features of its optional dependencies (Matplotlib,
# SciPy, NetworkX, ...) are missing; pbrtool uses none of them, so the warning only confuses.
_OPTIONAL_FEATURES = r'"\w+" related API features are not available'


# colour-science imports SciPy and Matplotlib when they are installed (SciPy comes with pbrtool's
# test extra), for interpolators and plots that pbrtool never calls: 1.75 s of a preview's start
# instead of 0.64 s. They are hidden from its import (only if not imported already); the
# conversions pbrtool makes give the same bits either way (tests/test_colour_science.py).
_NOT_FOR_PBRTOOL = ("scipy", "matplotlib")


def colour():
    """The colour-science package."""
    if "colour" in sys.modules:
        import colour as module

        return module
    warnings.filterwarnings("ignore", message=_OPTIONAL_FEATURES)
    hidden = [name for name in _NOT_FOR_PBRTOOL if name not in sys.modules]
    for name in hidden:
        sys.modules[name] = None  # an import of it raises ImportError, as if it were absent
    try:
        import colour as module
    finally:  # the placeholders go, and the stand-ins colour-science puts in their place
        for key in [key for key in sys.modules if key.split(".")[0] in hidden]:
            if not isinstance(sys.modules[key], types.ModuleType):
                del sys.modules[key]
    return module


def _import_quietly() -> None:
    try:
        colour()
    except Exception:  # noqa: BLE001 - the caller's own colour() raises it where it is needed
        pass


_THREAD: threading.Thread | None = None


def start_import() -> None:
    """Begin importing colour-science on a daemon thread (returns at once; nothing if it is
    imported or importing already)."""
    global _THREAD
    if "colour" in sys.modules or importing():
        return
    warnings.filterwarnings("ignore", message=_OPTIONAL_FEATURES)
    _THREAD = threading.Thread(target=_import_quietly, name="import colour-science", daemon=True)
    _THREAD.start()


def importing() -> bool:
    """Whether start_import's thread is still importing (a process forked meanwhile would inherit
    the import lock it holds, and hang at its first import)."""
    return _THREAD is not None and _THREAD.is_alive()


_LUMINANCE_WEIGHTS = None


def rec709_luminance_weights():
    """Y row of the Rec.709 RGB -> XYZ matrix (D65): luminance of linear RGB is rgb @ weights."""
    global _LUMINANCE_WEIGHTS
    if _LUMINANCE_WEIGHTS is None:
        space = colour().RGB_COLOURSPACES["ITU-R BT.709"]
        _LUMINANCE_WEIGHTS = space.matrix_RGB_to_XYZ[1].copy()
    return _LUMINANCE_WEIGHTS
