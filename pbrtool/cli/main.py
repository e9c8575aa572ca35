"""The `pbrtool` command group. Subcommands are imported when they are run (the command line's
one lazy import, by name through importlib), so that `pbrtool lint` starts without loading
NumPy, OpenImageIO or colour-science. pbrtool's own errors become exit codes here, once."""

from __future__ import annotations

import atexit
import errno
import gc
import importlib
import os
import resource
import signal
import sys
import threading

import click

from pbrtool import __version__
from pbrtool.cli.options import as_click_error
from pbrtool.errors import PbrtoolError
from pbrtool.jobs.process import (
    import_conversions_only,
    prepare_color_conversions,
    prepare_computing_process,
    usable_cores,
)

# pydantic looks for plugins through every installed package's entry points at its first model;
# pbrtool uses none, and the look costs `pbrtool lint` a tenth of its start-up
os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")
# one BLAS thread a process: pbrtool's parallel loops are its worker processes (--jobs); OpenBLAS's
# own second thread only spin-waits beside them (measured: 20-45 % more CPU, no less wall time)
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

# command name -> module:function
COMMANDS = {
    "lint": "pbrtool.cli.lint:lint",
    "show": "pbrtool.cli.show:show",
    "convert": "pbrtool.cli.convert:convert",
    "bake-dfg": "pbrtool.cli.bake_dfg:bake_dfg",
    "prefilter": "pbrtool.cli.prefilter:prefilter",
    "preview": "pbrtool.cli.preview:preview",
    "env": "pbrtool.cli.env:env",
    "plan": "pbrtool.cli.scene:plan",
    "bake": "pbrtool.cli.scene:bake",
}

# commands whose arrays are large: glibc is told to reuse freed memory (pbrtool.jobs.process)
COMPUTING = {"bake", "bake-dfg", "env", "prefilter", "preview"}

# commands that convert material colors before their main work: colour-science is imported by a
# helper process meanwhile, while this one imports the command (pbrtool.jobs.process); not where
# the command may use one core only (--jobs 1, or a single usable CPU): the helper is a second process
CONVERTING = {"bake", "preview", "show"}


def _one_core(arguments: list[str]) -> bool:
    """Whether a command's arguments ask for one process (--jobs 1), or only one CPU is usable."""
    for index, argument in enumerate(arguments):
        if argument == "--":
            break
        if argument == "--jobs=1" or (argument == "--jobs" and arguments[index + 1:index + 2] == ["1"]):
            return True
    return usable_cores() == 1

# what `pbrtool --help` lists, without importing every command (tests check it against each
# command's own help)
SUMMARIES = {
    "bake": "Bake what each scene needs (DFG, prefiltered levels, SH) and render its previews.",
    "bake-dfg": "Bake the split-sum DFG table (with the multiscatter term) for image-based lighting.",
    "convert": "Convert a material between pbrtool's JSON and glTF 2.0 (one material on a sphere).",
    "env": "Write a procedural HDR environment (linear radiance in nits, lat-long, OpenEXR envmap).",
    "lint": "Check material files and glTF assets (or folders of *.json, *.gltf and *.glb, or - for stdin) for "
            "physically plausible values, textures texel by texel.",
    "plan": "Print what `pbrtool bake` will compute for a scene, why, and what it skips.",
    "prefilter": "Prefilter an HDR environment for split-sum image-based lighting.",
    "preview": "Render material spheres under an environment, to a linear EXR and a tone-mapped PNG.",
    "show": "Print the linear shading inputs (diffuse color, f0, alpha, IOR, ...) of a material.",
}


def _shorten(text: str, limit: int) -> str:
    """`text` cut at a word boundary to at most `limit` characters, with '...' when cut."""
    if len(text) <= limit:
        return text
    return text[: max(limit - 3, 1)].rsplit(" ", 1)[0] + "..."


class LazyGroup(click.Group):
    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def format_commands(self, ctx, formatter):
        """The command list from SUMMARIES: `pbrtool --help` imports no command."""
        limit = formatter.width - 6 - max(len(name) for name in COMMANDS)
        rows = [(name, _shorten(SUMMARIES[name], limit)) for name in sorted(COMMANDS)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def resolve_command(self, ctx, args):
        ctx.meta["pbrtool.arguments"] = list(args[1:])  # the command's own, for get_command
        return super().resolve_command(ctx, args)

    def get_command(self, ctx, name):
        target = COMMANDS.get(name)
        if target is None:
            return None
        if name in COMPUTING:
            prepare_computing_process()
        arguments = ctx.meta.get("pbrtool.arguments", []) if ctx is not None else []
        if name in CONVERTING and not _one_core(arguments):
            prepare_color_conversions()
        module, attribute = target.split(":")
        command = getattr(importlib.import_module(module), attribute)
        if _PAUSED_COLLECTION and not gc.isenabled():
            gc.freeze()  # what the imports made lives as long as the process: later collections skip it
            gc.enable()
        return command

    def invoke(self, ctx):
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, _terminate)
        try:
            return super().invoke(ctx)
        except _Terminated:  # kill PID, a CI timeout: clean up (temporaries go), 143 as shells expect
            click.echo("terminated", err=True)
            ctx.exit(143)
        except PbrtoolError as error:
            raise as_click_error(error) from None
        except click.UsageError as error:  # click's own (a bad option, a missing argument): one line, as pbrtool's
            if error.ctx is not None:
                error.message = " ".join(filter(None, [error.message, f"(see '{error.ctx.command_path} --help')"]))
                error.ctx = None  # (with a context, click prints the usage lines first)
            raise
        except KeyboardInterrupt:  # Ctrl-C: no traceback, and 130 as shells expect (128 + SIGINT)
            click.echo("interrupted", err=True)
            ctx.exit(130)
        except MemoryError:  # ulimit -v, a container's limit: say so, not a traceback
            click.echo(f"Error: out of memory{_memory_limit()}; use a smaller input or output (--size), or raise "
                       "the limit", err=True)
            ctx.exit(1)
        except BrokenPipeError:  # `pbrtool lint ... | head`: the reader left; say nothing more
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            ctx.exit(1)
        except OSError as error:
            if error.errno not in (errno.ENOSPC, errno.EIO, errno.EBADF, errno.EDQUOT):
                raise
            click.echo(f"Error: cannot write the output: {error.strerror} (is the disk, or standard output, "
                       "full or closed?)", err=True)
            ctx.exit(1)


def _memory_limit() -> str:
    """' (the address-space limit is N GiB)' where ulimit -v set one."""
    try:
        limit = resource.getrlimit(resource.RLIMIT_AS)[0]
    except (OSError, ValueError):
        return ""
    if limit == resource.RLIM_INFINITY:
        return ""
    return f" (the address-space limit, ulimit -v, is {limit / 2**30:.1f} GiB)"


class _Terminated(BaseException):
    """SIGTERM, raised where the program is, so that `finally` blocks and atomic writes clean up
    (a BaseException: no `except Exception` in the library swallows it)."""


def _terminate(signum, frame):
    raise _Terminated


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pbrtool")
def main() -> None:
    """pbrtool: lint, bake and preview materials for Filament-style physically based rendering.

    \b
    Examples:
      pbrtool lint materials/
      pbrtool show materials/gold.json
      pbrtool bake-dfg -o dfg.exr
    """


_PAUSED_COLLECTION = False  # whether run() paused the garbage collector for the imports


def run() -> None:
    """The `pbrtool` console script: main(), then the exit without Python's teardown of every
    loaded module, which took 20-50 ms of each command (a third of `pbrtool lint one.json`).
    Every output is written and closed by then; the standard streams are flushed and the exit
    handlers (multiprocessing's, tempfile's) run as at a normal exit."""
    global _PAUSED_COLLECTION
    import_conversions_only()  # the command's only uses of colour-science are conversions
    if gc.isenabled():  # imports make many objects and free none: no collections until the command's are in
        _PAUSED_COLLECTION = True
        gc.disable()
    code = 0
    try:
        main()
    except SystemExit as done:  # click's standalone mode always ends here
        if isinstance(done.code, int):
            code = done.code
        elif done.code is not None:
            print(done.code, file=sys.stderr)
            code = 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (BrokenPipeError, OSError, ValueError):  # a reader that left, a closed stream
            code = code or 1
    atexit._run_exitfuncs()
    os._exit(code)
