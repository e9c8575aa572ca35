"""`pbrtool lint`: check material files for physical plausibility."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from pbrtool.cli.options import UsageProblem


def _rule_tokens(ctx, param, values):
    from pbrtool.lint.config import ConfigError, parse_rule_tokens

    if not values:
        return None
    try:
        return parse_rule_tokens([t for v in values for t in v.split(",") if t], "--" + param.name)
    except ConfigError as error:
        raise click.BadParameter(str(error).split(": ", 1)[1]) from None


def _severity_overrides(ctx, param, values):
    from pbrtool.lint.config import ConfigError, parse_rule_tokens
    from pbrtool.lint.registry import SEVERITIES

    overrides = {}
    for value in values:
        token, sep, level = value.partition("=")
        if not sep or level not in SEVERITIES:
            raise click.BadParameter(f"{value!r}: write RULE=LEVEL with LEVEL one of {', '.join(SEVERITIES)}")
        try:
            for rule_id in parse_rule_tokens([token], "--severity"):
                overrides[rule_id] = level
        except ConfigError as error:
            raise click.BadParameter(str(error).split(": ", 1)[1]) from None
    return overrides or None


@click.command("lint")
@click.argument("paths", nargs=-1, required=True, type=click.Path(exists=True, allow_dash=True))
@click.option("--format", "output_format", type=click.Choice(["text", "json", "sarif"]), default="text",
              show_default=True, help="Report format.")
@click.option("--profile", type=click.Choice(["strict", "tolerant"]), default=None,
              help="Plausibility profile (default strict, or the project's setting).")
@click.option("--target", type=click.Choice(["desktop", "mobile"]), default=None,
              help="Renderer whose roughness clamp applies (0.045 desktop, 0.089 mobile).")
@click.option("--select", multiple=True, callback=_rule_tokens, metavar="RULE",
              help="Only these rules (id, id prefix such as PBR2, or name); repeatable or comma-separated.")
@click.option("--ignore", multiple=True, callback=_rule_tokens, metavar="RULE", help="Skip these rules.")
@click.option("--severity", multiple=True, callback=_severity_overrides, metavar="RULE=LEVEL",
              help="Override a rule's severity, e.g. --severity PBR203=error.")
@click.option("--fail-on", type=click.Choice(["error", "warning", "info", "never"]), default=None,
              help="Exit 1 when a finding is at or above this severity (default error).")
@click.option("--no-config", is_flag=True, help="Ignore [tool.pbrtool.lint] in pyproject.toml files.")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the report to this file instead of standard output.")
def lint(paths, output_format, profile, target, select, ignore, severity, fail_on, no_config, output):
    """Check material files (or folders of *.json, or - for stdin) for physically plausible values.

    \b
    Examples:
      pbrtool lint materials/
      pbrtool lint --format sarif -o lint.sarif materials/
      pbrtool lint --profile tolerant --ignore metallic-not-binary wet_rock.json

    Exit status: 0 no finding at or above --fail-on, 1 findings at or above it (a file that
    cannot be parsed is an error finding), 2 usage error.
    """
    from pbrtool.io.files import collect_json_files, read_input, write_text_atomic
    from pbrtool.lint.config import ConfigError, LintConfig, find_project_config
    from pbrtool.lint.engine import lint_bytes, severity_at_least
    from pbrtool.lint.report import format_json, format_sarif, format_text

    overrides = dict(profile=profile, target=target, select=select, ignore=ignore, severity=severity,
                     fail_on=fail_on)
    reports, failed, cache = [], False, {}
    for path in collect_json_files(list(paths)):
        try:
            base = LintConfig() if no_config else find_project_config(
                Path.cwd() if path == "-" else Path(path), cache
            )
        except ConfigError as error:
            raise UsageProblem(str(error)) from None
        config = base.merged(**overrides)
        try:
            data = read_input(path)
        except OSError as error:
            raise click.ClickException(f"{path}: cannot read it: {error.strerror}") from None
        report = lint_bytes(path, data, config)
        failed |= any(severity_at_least(f.severity, config.fail_on) for f in report.findings)
        reports.append(report)

    if output_format == "json":
        text = format_json(reports)
    elif output_format == "sarif":
        text = format_sarif(reports)
    else:
        to_terminal = output is None and sys.stdout.isatty()
        text = format_text(reports, style=click.style if to_terminal else (lambda t, **_: t))
    if output is None:
        click.echo(text)
    else:
        write_text_atomic(output, text + "\n")
    click.get_current_context().exit(1 if failed else 0)
