"""The `cosim` command line: thin; parses arguments, calls the library, maps errors to exit codes.

Each subcommand lives in its own module and registers itself through a
``register(subparsers)`` function listed in ``_SUBCOMMAND_MODULES``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from cosim.errors import CosimError

# module path -> defines register(subparsers) that adds one or more subcommands
_SUBCOMMAND_MODULES = (
    "cosim.fmu_build",
    "cosim.inspect",
    "cosim.run",
    "cosim.compare",
    "cosim.report.commands",  # plot, diff, report (issue 12)
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="Co-simulate a plant FMU with the adaptive fixed-time sliding-mode controller.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in _SUBCOMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "handler", None):
        parser.print_help()
        return 2
    try:
        return int(args.handler(args) or 0)
    except CosimError as exc:
        print(f"cosim {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"cosim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
