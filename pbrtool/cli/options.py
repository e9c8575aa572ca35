"""Options and error types shared by commands."""

from __future__ import annotations

import click

__all__ = ["UsageProblem", "InputProblem"]


class UsageProblem(click.ClickException):
    """A usage error found after parsing (a bad setting in a config file): exit 2."""

    exit_code = 2


class InputProblem(click.ClickException):
    """An input file that cannot be used: exit 1, a message, no traceback."""

    exit_code = 1
