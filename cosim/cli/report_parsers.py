"""The parsers of the commands that write files out of a scenario or a result folder:
``export-controller`` and ``export-ssp``; ``plot``, ``diff`` and ``report``
(registered by :func:`cosim.cli.parser.build_parser`)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from cosim.cli.arguments import _add_override_arguments, _positive

if TYPE_CHECKING:
    from cosim.cli.arguments import _Subparsers


# --------------------------------------------------------------------------- exports


def _register_exports(subparsers: _Subparsers) -> None:
    controller = subparsers.add_parser(
        "export-controller",
        help="write the scenario's controller (designed now) and reference model as a Co-Simulation FMU",
        description="Export the scenario's controller, with its reference model, as a Co-Simulation FMU. "
        "By default compiled C (FMI 2.0, or 3.0 with --fmi 3) built from the controller core the loop runs: "
        "the target needs nothing but the FMU. --form python makes the pythonfmu FMU (FMI 2.0; the target "
        "needs CPython with numpy and scipy) for a controller that exists only in Python.",
    )
    controller.add_argument("scenario", help="scenario TOML file (or the name of a shipped one)")
    controller.add_argument(
        "-o", "--output", required=True, metavar="FMU", help="the FMU to write, e.g. Controller.fmu"
    )
    controller.add_argument(
        "--form", choices=("c", "python"), default="c", help="c (default): compiled C; python: pythonfmu"
    )
    controller.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version of the C form (default 2)")
    _add_override_arguments(controller)
    controller.set_defaults(handler="cosim.cli.commands:export_controller")

    ssp = subparsers.add_parser(
        "export-ssp",
        help="write the scenario's plant FMU, controller FMU, connections and parameters as an SSP 1.0 package",
        description="Export the closed loop as an SSP 1.0 package (libcosim and other SSP masters run it). "
        "The disturbance and the actuator fault are master-side blocks and are not exported.",
    )
    ssp.add_argument("scenario", help="scenario TOML file (or the name of a shipped one)")
    ssp.add_argument("-o", "--output", required=True, metavar="SSP", help="the .ssp file to write")
    ssp.add_argument(
        "--controller-fmu", metavar="FMU", help="use this exported controller FMU instead of exporting one now"
    )
    _add_override_arguments(ssp)
    ssp.set_defaults(handler="cosim.cli.commands:export_ssp")


# --------------------------------------------------------------------------- plot, diff, report


def _add_figure_options(parser: argparse.ArgumentParser, *, default_output: str) -> None:
    from cosim.report.defaults import DEFAULT_DPI, DEFAULT_WIDTH_IN

    parser.add_argument("-o", "--output", metavar="FILE", help=f"figure file, .png, .pdf or .svg ({default_output})")
    parser.add_argument("--dpi", type=_positive, default=DEFAULT_DPI, help=f"resolution (default {DEFAULT_DPI})")
    parser.add_argument(
        "--width",
        type=_positive,
        default=DEFAULT_WIDTH_IN,
        metavar="INCHES",
        help=f"figure width (default {DEFAULT_WIDTH_IN:g} in)",
    )
    parser.add_argument("--title", metavar="TEXT", help="figure title")


def _register_report_commands(subparsers: _Subparsers) -> None:
    plot = subparsers.add_parser(
        "plot",
        help="re-plot the columns of a result folder (units from its metadata)",
        description="Re-plot a result folder written by run, compare or a sweep.",
    )
    plot.add_argument("folder", metavar="DIR", help="a run folder or a folder of runs")
    plot.add_argument("columns", nargs="*", metavar="COLUMN", help="columns to draw (default: e_d e_theta u u_tilde)")
    _add_figure_options(plot, default_output="default DIR/plot.png")
    plot.set_defaults(handler="cosim.cli.report_commands:plot")

    diff = subparsers.add_parser(
        "diff",
        help="overlay runs and print the largest difference per column",
        description="Compare runs column by column (the first is the reference).",
    )
    diff.add_argument("items", nargs="+", metavar="DIR_OR_COLUMN", help="DIR_A DIR_B [DIR_C ...] [COLUMN ...]")
    _add_figure_options(diff, default_output="default: no figure")
    diff.set_defaults(handler="cosim.cli.report_commands:diff")

    report = subparsers.add_parser(
        "report",
        help="write DIR/report.html (one file: figures, metrics, provenance)",
        description="Write a one-file HTML report of a result folder.",
    )
    report.add_argument("folder", metavar="DIR", help="a run folder, a sweep folder (sweep.json) or a folder of runs")
    group = report.add_mutually_exclusive_group()
    group.add_argument("--no-figures", action="store_true", help="leave the figures out")
    group.add_argument(
        "--auto-figures", action="store_true", help="draw figures as the scenario's [output].figures says"
    )
    report.set_defaults(handler="cosim.cli.report_commands:report")
