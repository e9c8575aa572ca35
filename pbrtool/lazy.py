"""The one place where pbrtool imports packages on first use instead of at module level.

Each accessor exists because a command that does not need the package must not pay for it:
- `distributed()`: Dask's distributed scheduler, an optional extra (pip install 'pbrtool[dask]'),
  only for `pbrtool bake --workers/--scheduler`.
- `environment_reader()`: the image stack (NumPy, OpenImageIO) for the one scene lint rule that
  reads pixels (PBR303); linting materials never loads it.

colour-science has its own accessor with its import-time handling: pbrtool.colour_science.
"""

from __future__ import annotations

from pbrtool.errors import UsageError

__all__ = ["distributed", "environment_reader"]


def distributed():
    """The `distributed` and `dask` packages; UsageError if the extra is not installed."""
    try:
        import dask  # lazy: optional extra
        import distributed as module  # lazy: optional extra
    except ImportError:
        raise UsageError("--workers and --scheduler need Dask: pip install 'pbrtool[dask]'") from None
    return module, dask


def environment_reader():
    """pbrtool.io.environments.read_environment."""
    from pbrtool.io.environments import read_environment  # lazy: NumPy and OpenImageIO

    return read_environment
