"""The parser of every subcommand is in cosim/cli.py, and each names a handler that exists."""

from __future__ import annotations

import argparse
import ast
import inspect
from pathlib import Path

import pytest

from cosim import cli

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = (
    "build-fmu",
    "inspect",
    "scenarios",
    "export-controller",
    "export-ssp",
    "plot",
    "diff",
    "report",
    "run",
    "compare",
    "sweep",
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
        if path == ROOT / "cosim" / "cli.py":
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
