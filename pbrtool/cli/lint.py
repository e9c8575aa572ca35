"""`pbrtool lint`: check material files for physical plausibility."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from pbrtool.cli.options import quiet
from pbrtool.errors import UsageError
from pbrtool.jobs.lint import (
    FORMATS,
    LintSettings,
    check_report_path,
    format_report,
    parse_rules,
    parse_severities,
    parse_share,
    save_report,
)
from pbrtool.jobs.lint import lint as lint_job
from pbrtool.jobs.process import usable_cores


def _rule_tokens(ctx, param, values):
    if not values:
        return None
    try:
        return parse_rules(values, "--" + param.name)
    except UsageError as error:
        raise click.BadParameter(str(error)) from None


def _severity_overrides(ctx, param, values):
    try:
        return parse_severities(values) or None
    except UsageError as error:
        raise click.BadParameter(str(error)) from None


def _share(ctx, param, value):
    if value is None:
        return None
    try:
        return parse_share(value, "--texel-tolerance")
    except UsageError as error:
        raise click.BadParameter(str(error).split(": ", 1)[1]) from None


@click.command("lint")
@click.argument("paths", nargs=-1, required=True, type=click.Path(exists=True, allow_dash=True))
@click.option("--format", "output_format", type=click.Choice(FORMATS), default="text",
              show_default=True, help="Report format (--json is --format json).")
@click.option("--json", "as_json", is_flag=True, help="Print the report as one JSON object, as every command's --json.")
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
@click.option("--exclude", multiple=True, metavar="GLOB",
              help="Leave out files and folders found in folders that match (gitignore-style, relative to each "
                   "folder given); repeatable.")
@click.option("--no-gitignore", is_flag=True, help="Lint files in folders even where .gitignore leaves them out.")
@click.option("--texel-tolerance", callback=_share, default=None, metavar="SHARE",
              help="Share of a material's texels a texture rule lets pass, e.g. 2% or 0.02 (default 1%).")
@click.option("--heatmap", type=click.Path(file_okay=False, path_type=Path), default=None, metavar="DIR",
              help="Write, per checked texture, a PNG overlay of the texels that break a rule (red too dark or too "
                   "smooth, blue too bright, yellow not a pure metal).")
@click.option("--jobs", type=click.IntRange(1, 256), default=None, metavar="N",
              help="Processes [default: every usable core, from 16 files or any glTF asset]; the report is the same.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Lint the files on an existing Dask cluster (tcp://host:8786), as bake does; its workers must "
                   "see the same files. The report is the same.")
@click.option("--timeout", type=click.FloatRange(0.1, 3600), default=5.0, show_default=True, metavar="SECONDS",
              help="How long to wait for --scheduler to answer.")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the report to this file instead of standard output.")
@quiet("Findings only, without the summary line.")
def lint(paths, output_format, as_json, profile, target, select, ignore, severity, fail_on, no_config, exclude,
         no_gitignore, texel_tolerance, heatmap, jobs, scheduler, timeout, output, quiet):
    """Check material files and glTF assets (or folders of *.json, *.gltf and *.glb, or - for stdin)
    for physically plausible values, textures texel by texel.

    \b
    Examples:
      pbrtool lint materials/
      pbrtool lint model.glb --heatmap heatmaps/
      pbrtool lint --format sarif -o lint.sarif materials/
      pbrtool lint --profile tolerant --ignore metallic-not-binary wet_rock.json

    In folders, files that pbrtool wrote (manifests, SH files, reports), files that .gitignore
    leaves out and files matching --exclude (or `exclude` in [tool.pbrtool.lint]) are skipped.

    Exit status: 0 no finding at or above --fail-on, 1 findings at or above it (a file that
    cannot be parsed is an error finding), 2 usage error.
    """
    settings = LintSettings(profile=profile, target=target, select=select, ignore=ignore, severity=severity,
                            fail_on=fail_on, use_config=not no_config, exclude=tuple(exclude),
                            respect_gitignore=not no_gitignore, texel_tolerance=texel_tolerance, heatmap=heatmap,
                            jobs=jobs or usable_cores(), scheduler=scheduler, timeout=timeout)
    if as_json and output_format not in ("text", "json"):
        raise UsageError(f"--json and --format {output_format} ask for two reports; give one", option="--json")
    output_format = "json" if as_json else output_format
    if output is not None:
        check_report_path(output, paths)
    result = lint_job(paths, settings)
    to_terminal = output is None and sys.stdout.isatty()
    text = format_report(result, output_format, style=click.style if to_terminal else None, summary=not quiet)
    if output is None:
        if text:
            click.echo(text)
    else:
        save_report(text, output)
    click.get_current_context().exit(1 if result.failed else 0)

