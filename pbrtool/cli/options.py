"""What commands share: turning pbrtool's errors into exit codes, progress bars, option parsers."""

from __future__ import annotations

import json
import math
import shlex
import sys
from pathlib import Path

import click

from pbrtool import __version__
from pbrtool.errors import PbrtoolError, UsageError

__all__ = ["CommandError", "as_click_error", "quiet", "quiet_option", "json_option", "echo_json", "invocation",
           "FiniteFloat", "finite"]


class CommandError(click.ClickException):
    """A library error shown as `Error: message`, with its exit code (1, or 2 for usage)."""

    def __init__(self, message: str, exit_code: int = 1):
        super().__init__(message)
        self.exit_code = exit_code


def as_click_error(error: PbrtoolError) -> click.ClickException:
    """The click exception that shows `error` and exits with its code."""
    if isinstance(error, UsageError) and error.option:
        return click.BadParameter(str(error), param_hint=error.option)
    return CommandError(str(error), error.exit_code)


class FiniteFloat(click.FloatRange):
    """A float option that refuses NaN and infinity (which compare as in range) at parse time."""

    name = "finite float"

    def convert(self, value, param, ctx):
        number = super().convert(value, param, ctx)
        if not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return number


def finite(low: float | None = None, high: float | None = None, **open_ends) -> FiniteFloat:
    return FiniteFloat(low, high, **open_ends)


def quiet(help_text: str):
    """-q/--quiet, with what it leaves out on this command."""
    return click.option("-q", "--quiet", is_flag=True, help=help_text)


quiet_option = quiet("No progress bar and no summary lines (errors and notes still print).")
json_option = click.option("--json", "as_json", is_flag=True,
                           help="Print one JSON object (what was written, timings, measured errors) instead of text.")


def invocation() -> str | None:
    """The command line as the user typed it (shell-quoted), for the outputs' provenance; None
    when pbrtool runs inside another program (the jobs then write the equivalent command)."""
    program = Path(sys.argv[0]) if sys.argv else Path()
    if not (program.name == "pbrtool" or (program.name == "__main__.py" and program.parent.name == "pbrtool")):
        return None
    return shlex.join(["pbrtool", *sys.argv[1:]])


def echo_json(document: dict) -> None:
    """One JSON object on standard output (paths as strings), marked as pbrtool's by its
    "pbrtool" key, so that `pbrtool lint` skips it if it is saved among materials."""
    click.echo(json.dumps({"pbrtool": __version__, **document}, indent=2, default=str))
