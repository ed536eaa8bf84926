"""The parser of every subcommand is in cosim/cli/parser.py (and its siblings arguments.py and
report_parsers.py), and each names a handler that exists."""

from __future__ import annotations

import argparse
import ast
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.cli import parser as cli

ROOT = Path(__file__).resolve().parents[2]
COMMANDS = (
    "build-fmu",
    "inspect",
    "scenarios",
    "validate",
    "simulate",
    "export-controller",
    "export-ssp",
    "plot",
    "diff",
    "report",
    "run",
    "compare",
    "sweep",
    "falsify",
)


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_subcommand_names_a_handler_that_takes_the_parsed_arguments():
    subparsers = _subparsers(cli.build_parser())
    assert sorted(subparsers) == sorted(COMMANDS)
    for name, parser in subparsers.items():
        handler = cli.resolve_handler(parser.get_default("handler"))
        assert callable(handler), name
        assert list(inspect.signature(handler).parameters) == ["args"], name


def test_no_module_but_cli_builds_an_argument_parser():
    offenders = []
    for path in sorted((ROOT / "cosim").rglob("*.py")) + sorted((ROOT / "controller").rglob("*.py")):
        if path.parent == ROOT / "cosim" / "cli" and path.name in ("parser.py", "arguments.py", "report_parsers.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Attribute) and node.attr in ("add_argument", "add_parser", "ArgumentParser"):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []


@pytest.mark.parametrize("command", ["export-controller", "export-ssp", "run", "compare", "sweep"])
def test_the_scenario_commands_share_set_and_unset(command):
    parser = _subparsers(cli.build_parser())[command]
    options = {option for action in parser._actions for option in action.option_strings}
    assert {"--set", "--unset"} <= options


def test_a_reader_that_closes_the_pipe_early_ends_the_command_quietly():
    # `cosim scenarios | head -1`: the reader is gone before cosim writes
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim", "scenarios"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env
    )
    assert proc.stdout is not None
    proc.stdout.close()
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == cli.BROKEN_PIPE_EXIT, stderr
    assert b"Traceback" not in stderr and b"BrokenPipeError" not in stderr


def test_compare_takes_shipped_scenario_names_like_run(capsys):
    # the name is resolved (paper-s1 -> the shipped file), so the error is the method's
    assert cli.main(["compare", "paper-s1", "--methods", "no-such-method"]) == 2
    err = capsys.readouterr().err
    assert "no-such-method" in err and "unknown method" in err and "no such scenario file" not in err


def test_the_parsers_fmi_versions_are_the_builders():
    from cosim.plant_fmu.description import SUPPORTED_VERSIONS

    assert cli.FMI_VERSIONS == SUPPORTED_VERSIONS


def _documented_commands() -> list[tuple[str, str]]:
    """Every ``cosim ...`` command line in a code block of README.md and docs/*.md, as (page, line).

    A block fenced as ``text`` shows output (``cosim run: warning: ...``), not commands."""
    import shlex

    commands = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        in_block, output, pending = False, False, ""
        for line in page.read_text(encoding="utf-8").splitlines():
            text = line.strip()
            if text.startswith("```"):
                in_block, pending = not in_block, ""
                output = in_block and text[3:].strip() == "text"
                continue
            if not in_block or output:
                continue
            if pending:
                text = pending + " " + text
            elif not (text.startswith("cosim ") or text.startswith(".venv/bin/cosim ")):
                continue
            if text.endswith("\\"):
                pending = text[:-1]
                continue
            pending = ""
            command = " ".join(shlex.split(text, comments=True))
            if "[--" not in command:  # a synopsis (`[--samples N]`), not a command
                commands.append((page.name, text))
    return commands


def test_every_documented_command_parses():
    """The README's and the docs' command lines name subcommands and options that exist."""
    import shlex

    commands = _documented_commands()
    assert len([c for c in commands if c[0] == "README.md"]) >= 10
    parser = cli.build_parser()
    refused = []
    for page, text in commands:
        argv = shlex.split(text, comments=True)[1:]
        try:
            parser.parse_args(argv)
        except SystemExit as exc:  # --help and --version exit 0
            if exc.code != 0:
                refused.append(f"{page}: {text}")
    assert refused == []
