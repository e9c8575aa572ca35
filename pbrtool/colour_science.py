"""colour-science, imported on first use, without its optional-dependency warnings, and
optionally in the background.

colour-science takes 0.4 s to import (1 s where SciPy is installed, which it then imports), so
commands that never convert a color (`pbrtool lint` on sRGB files) never import it, and
commands that will (`pbrtool preview`) start the import on a thread while they read files and
build rays: `start_import()`. A lock makes `colour()` wait for that thread's import rather than
start a second one.
"""

from __future__ import annotations

import atexit
import gc
import os
import signal
import sys
import threading
import types
import warnings
from contextlib import contextmanager

from pbrtool.workers import end_with_the_parent, write_all

__all__ = ["colour", "import_conversions_only", "start_import", "importing", "start_helper", "call",
           "rec709_luminance_weights"]

# colour-science warns at import that the features of its optional dependencies (Matplotlib,
# SciPy, NetworkX, ...) are missing; pbrtool uses none of them, so the warning only confuses.
_OPTIONAL_FEATURES = r'"\w+" related API features are not available'


# colour-science imports SciPy and Matplotlib when they are installed (SciPy comes with pbrtool's
# test extra), for interpolators and plots that pbrtool never calls: 1.75 s of a preview's start
# instead of 0.64 s. They are hidden from its import (only if not imported already); the
# conversions pbrtool makes give the same bits either way (tests/test_colour_science.py).
_NOT_FOR_PBRTOOL = ("scipy", "matplotlib")


# The conversion helper makes only conversions: it hides the image and progress-bar packages
# colour-science would also load (0.1 s of its 0.8 s there).
_NOT_FOR_THE_HELPER = ("tqdm", "OpenImageIO", "imageio")


@contextmanager
def _hidden(names: tuple[str, ...]):
    """Imports of these packages (those not imported yet) raise ImportError meanwhile, as if they
    were absent; afterwards they import again."""
    warnings.filterwarnings("ignore", message=_OPTIONAL_FEATURES)
    hidden = [name for name in names if name not in sys.modules]
    for name in hidden:
        sys.modules[name] = None
    try:
        yield
    finally:  # the placeholders go, and the stand-ins colour-science puts in their place
        for key in [key for key in sys.modules if key.split(".")[0] in hidden]:
            if not isinstance(sys.modules[key], types.ModuleType):
                del sys.modules[key]


_LOCK = threading.RLock()  # held while colour() imports: a second caller (another thread) waits for it
_CONVERSIONS_ONLY = False  # import_conversions_only() was called


def colour(hide: tuple[str, ...] = ()):
    """The colour-science package (imported without SciPy, Matplotlib and the packages `hide`
    names, if they are not imported yet; after import_conversions_only(), only the subpackages
    pbrtool converts with)."""
    with _LOCK:
        if "colour" in sys.modules:
            import colour  # noqa: F401 - waits for an import of the package that is still running

            # (the package replaces itself in sys.modules with a wrapper as its import ends; an
            # import that waited for it returns what it found first: sys.modules has the final one)
            return sys.modules["colour"]
        if _CONVERSIONS_ONLY:
            return _conversions_only()
        return _whole(hide)


def _whole(hide: tuple[str, ...]):
    with _hidden(_NOT_FOR_PBRTOOL + tuple(hide)):
        import colour  # noqa: F401
    return sys.modules["colour"]


def import_conversions_only() -> None:
    """From now on colour() imports only HELPER_SUBPACKAGES, as the conversion helper does: for
    the pbrtool command, whose only uses of colour-science are conversions through them (with
    --jobs 1 it makes them itself: 0.33-0.39 s of import instead of 0.46-0.53 s). A program
    that imports pbrtool as a library gets the whole package, which it may use itself."""
    global _CONVERSIONS_ONLY
    _CONVERSIONS_ONLY = True


# Every conversion the helper makes (pbrtool.material.color, pbrtool.render.sun and the luminance
# weights below) calls colour-science through colour.colorimetry and colour.models, by their full
# names (colour.models.RGB_to_RGB, not colour.RGB_to_RGB). The helper imports only those and what
# they import: the package's __init__ imports every other field too (plots, appearance models,
# spectral recovery, notation systems...), which a preview otherwise waits for before its first
# pixel (0.33-0.39 s against 0.46-0.53 s for the whole package, measured alternately). The values
# are the same to the bit (tests/test_colour_science.py). colour.utilities comes first, as in every
# module of the package (from another subpackage, its import is circular).
HELPER_SUBPACKAGES = ("colour.utilities", "colour.colorimetry", "colour.models")


def _conversions_only():
    """colour-science with HELPER_SUBPACKAGES imported and not the rest; the whole package where
    that is not safe: a user's colour-science settings file (which its __init__ reads into the
    environment) exists, or the partial import fails."""
    import importlib.util  # noqa: PLC0415 - in the helper only

    settings = os.path.join(os.path.expanduser("~"), ".colour-science", "colour-science.jenv")
    spec = importlib.util.find_spec("colour")
    if spec is None or spec.submodule_search_locations is None or os.path.exists(settings):
        return _whole(_NOT_FOR_THE_HELPER)
    package = importlib.util.module_from_spec(spec)  # the package, its __init__ not run
    # set by its __init__: lazily loaded datasets (the observers' colour matching functions) load
    # when first read, rather than being returned as their loaders
    package.__disable_lazy_load__ = True
    sys.modules["colour"] = package
    try:
        with _hidden(_NOT_FOR_PBRTOOL + _NOT_FOR_THE_HELPER):
            for name in HELPER_SUBPACKAGES:
                module = importlib.import_module(name)
                for attribute in getattr(module, "__all__", ()):  # the names __init__ takes from it,
                    if hasattr(module, attribute) and not hasattr(package, attribute):  # which some
                        setattr(package, attribute, getattr(module, attribute))  # import from the package
    except Exception:  # noqa: BLE001 - another version's layout: the whole package then
        for key in [key for key in sys.modules if key == "colour" or key.startswith("colour.")]:
            del sys.modules[key]
        return _whole(_NOT_FOR_THE_HELPER)
    return package


def _import_quietly() -> None:
    try:
        colour()
    except Exception:  # noqa: BLE001 - the caller's own colour() raises it where it is needed
        pass


_THREAD: threading.Thread | None = None


def start_import() -> None:
    """Begin importing colour-science on a daemon thread (returns at once; nothing if it is
    imported or importing already, or where the conversion helper runs)."""
    global _THREAD
    if "colour" in sys.modules or importing() or helper_running():
        return  # (with a helper, conversions are made there: this process need not import it)
    warnings.filterwarnings("ignore", message=_OPTIONAL_FEATURES)
    _THREAD = threading.Thread(target=_import_quietly, name="import colour-science", daemon=True)
    _THREAD.start()


def importing() -> bool:
    """Whether start_import's thread is still importing (a process forked meanwhile would inherit
    the import lock it holds, and hang at its first import)."""
    return _THREAD is not None and _THREAD.is_alive()


# The helper: a process forked when a command starts (before it imports NumPy and its own
# modules), which imports colour-science on the other core meanwhile and then makes the few
# conversions the command needs before it renders (a material's colors), so that this process
# never waits for the import. Large arrays (textures, images) are converted here instead.
_HELPER: tuple[int, int, int, int] | None = None  # (owner pid, helper pid, request fd, reply fd)
_HELPER_LOCK = threading.Lock()
HELPER_MOST_BYTES = 64 << 20  # larger arguments are converted in this process (a pipe moves 1-2 GB/s)


def start_helper() -> bool:
    """Fork the conversion helper (nothing where colour-science is imported or importing, where
    one runs, or where fork is missing); whether one runs now."""
    global _HELPER
    if "colour" in sys.modules or importing() or not hasattr(os, "fork") or threading.active_count() > 1:
        return False  # (a process with other threads may fork them holding locks: no helper there)
    if helper_running():
        return True
    requests, replies = os.pipe(), os.pipe()
    parent = os.getpid()
    try:
        pid = os.fork()
    except OSError:  # no process to spare: convert here
        for fd in (*requests, *replies):
            os.close(fd)
        return False
    if pid == 0:  # the helper: it never returns
        code = 0
        try:
            os.close(requests[1])
            os.close(replies[0])
            _serve(requests[0], replies[1], parent)
        except BaseException:  # noqa: BLE001 - the parent converts by itself when the helper is gone
            code = 1
        finally:
            os._exit(code)
    os.close(requests[0])
    os.close(replies[1])
    _HELPER = (os.getpid(), pid, requests[1], replies[0])
    atexit.register(_stop_helper)
    return True


def helper_running() -> bool:
    """Whether this process has a conversion helper."""
    return _HELPER is not None and _HELPER[0] == os.getpid()


def _stop_helper() -> None:
    global _HELPER
    if _HELPER is None or _HELPER[0] != os.getpid():
        return
    _, pid, request, reply = _HELPER
    _HELPER = None
    for fd in (request, reply):
        os.close(fd)
    try:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    except (ProcessLookupError, ChildProcessError):
        pass


def _read_exactly(fd: int, size: int) -> bytearray | None:
    """`size` bytes from a pipe (which gives 64 KiB a read), or None at its end."""
    data = bytearray(size)
    view, done = memoryview(data), 0
    while done < size:
        got = os.readv(fd, [view[done:]])
        if got == 0:
            return None
        done += got
    return data


def _send(fd: int, value: object) -> None:
    import pickle  # lazy: only where a helper runs (`pbrtool lint` and --help never load it)

    data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    write_all(fd, len(data).to_bytes(8, "little") + data)


def _receive(fd: int) -> object:
    header = _read_exactly(fd, 8)
    if header is None:
        raise EOFError
    data = _read_exactly(fd, int.from_bytes(header, "little"))
    if data is None:
        raise EOFError
    import pickle

    return pickle.loads(data)


def _serve(requests: int, replies: int, parent: int) -> None:
    """The helper's loop: import colour-science, then answer (function, args) with
    ("ok", function(*args)) or ("error", the exception) until the parent closes its end."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    end_with_the_parent(parent)  # (its pipe would otherwise stay open while the parent's workers live on)
    gc.disable()  # the import makes many objects and frees none: collections only cost time (0.1 s)
    _conversions_only()
    gc.enable()
    while True:
        try:
            function, args = _receive(requests)
        except EOFError:
            return
        try:
            answer = ("ok", function(*args))
        except Exception as error:  # noqa: BLE001 - the caller raises it
            answer = ("error", error)
        try:
            _send(replies, answer)
        except Exception:  # noqa: BLE001 - an answer that does not pickle: its text instead
            _send(replies, ("error", RuntimeError(repr(answer[1]))))


def _bytes(value) -> int:
    if isinstance(value, (list, tuple)):
        return sum(_bytes(v) for v in value)
    return int(getattr(value, "nbytes", 8))


def call(function, *args):
    """function(*args), where function (a module-level function, so that it pickles) uses
    colour-science: in this process if it has imported colour-science or the arguments are
    large, else in the helper if one runs, else here after importing it."""
    helper = _HELPER
    if "colour" in sys.modules or not helper_running() or _bytes(args) > HELPER_MOST_BYTES:
        return function(*args)
    with _HELPER_LOCK:
        try:
            _send(helper[2], (function, args))
            status, value = _receive(helper[3])
        except (EOFError, OSError):  # the helper is gone: convert here from now on
            _stop_helper()
            return function(*args)
    if status == "error":
        raise value
    return value


_LUMINANCE_WEIGHTS = None


def _luminance_weights():
    return colour().models.RGB_COLOURSPACES["ITU-R BT.709"].matrix_RGB_to_XYZ[1].copy()


def rec709_luminance_weights():
    """Y row of the Rec.709 RGB -> XYZ matrix (D65): luminance of linear RGB is rgb @ weights."""
    global _LUMINANCE_WEIGHTS
    if _LUMINANCE_WEIGHTS is None:
        _LUMINANCE_WEIGHTS = call(_luminance_weights)
    return _LUMINANCE_WEIGHTS
