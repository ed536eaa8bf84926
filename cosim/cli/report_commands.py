"""``cosim plot``, ``cosim diff`` and ``cosim report``: thin handlers over :mod:`cosim.report`.

``cosim plot DIR [COLUMN ...] [-o FILE] [--dpi N] [--title TEXT] [--width INCHES]``
    One panel per column (default: e_d, e_theta, u, u_tilde), units from metadata.json.
    DIR may be a folder of runs (``cosim compare``): every run is a line. The figure
    goes to ``-o`` (format from its suffix: .png, .pdf, .svg), default ``DIR/plot.png``.
``cosim diff DIR_A DIR_B [DIR_C ...] [COLUMN ...] [-o FILE]``
    Prints, for each run after the first, the largest |difference| from the first run
    per column (default: every column both have), on the common grid
    (:mod:`cosim.report.diff`), and with ``-o`` draws the overlay. A folder of runs
    stands for every run in it. Arguments that are existing folders are runs, the
    others column names.
``cosim report DIR``
    Writes ``DIR/report.html`` (:func:`cosim.report.write_report`): of a run, of a
    sweep (a folder holding ``sweep.json``: the page ``cosim sweep`` wrote, the same
    bytes) or of a folder of runs.

Bad input (no such folder, no run in it, unknown column: with the closest names,
unknown figure format, dpi or width not > 0) exits with code 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from cosim.errors import CosimError

if TYPE_CHECKING:
    from cosim.report.folders import RunFolder


def _split_paths_and_columns(items: list[str]) -> tuple[list[Path], list[str]]:
    paths: list[Path] = []
    columns: list[str] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            if columns:
                raise CosimError(f"{item!r}: folders come before column names (columns so far: {', '.join(columns)})")
            paths.append(path)
        elif path.exists() or "/" in item or item in (".", ".."):
            raise CosimError(f"result folder {item!r}: " + ("not a folder" if path.exists() else "no such folder"))
        else:
            columns.append(item)
    return paths, columns


def _load_all(paths: list[Path]) -> tuple[list[Path], list[RunFolder]]:
    from cosim.report.folders import find_run_folders, load_run_folder

    folders = [f for p in paths for f in find_run_folders(p)]
    return folders, [load_run_folder(f) for f in folders]


def plot(args: argparse.Namespace) -> int:
    from cosim.report.folders import (
        default_columns,
        find_run_folders,
        load_run_folder,
        resolve_columns,
        timeseries_path,
    )
    from cosim.report.plot import check_format, labels_of, plot_columns, save_figure_as

    root = Path(args.folder)
    folders = find_run_folders(root)
    output = Path(args.output) if args.output else (root / "plot.png")
    check_format(output)
    runs = [load_run_folder(f) for f in folders]
    first = runs[0]
    columns = (
        resolve_columns(args.columns, first.columns, source=str(timeseries_path(folders[0])))
        if args.columns
        else default_columns(first.columns, first.data)
    )
    for run, folder in zip(runs[1:], folders[1:], strict=True):
        resolve_columns(columns, run.columns, source=str(timeseries_path(folder)))
    labels = labels_of(folders)
    fig = plot_columns(
        list(zip(labels, [r.data for r in runs], strict=True)),
        columns,
        units=first.units,
        descriptions=first.descriptions,
        title=args.title if args.title is not None else first.name,
        width=args.width,
        dpi=args.dpi,
    )
    save_figure_as(fig, output, dpi=args.dpi)
    print(f"{output}: {', '.join(columns)} of {len(runs)} run(s)")
    return 0


def diff(args: argparse.Namespace) -> int:
    from cosim.report.diff import diff_runs, format_differences
    from cosim.report.folders import resolve_columns, timeseries_path
    from cosim.report.plot import check_format, labels_of, plot_columns, save_figure_as

    paths, columns = _split_paths_and_columns(args.items)
    if not paths:
        raise CosimError("cosim diff: no result folder given; expected DIR_A DIR_B [...] [COLUMN ...]")
    if args.output:
        check_format(args.output)
    folders, runs = _load_all(paths)
    if len(runs) < 2:
        raise CosimError(f"cosim diff: {len(runs)} run found in {', '.join(map(str, paths))}; expected two or more")
    if columns:
        for run, folder in zip(runs, folders, strict=True):
            resolve_columns(columns, run.columns, source=str(timeseries_path(folder)))
    else:
        columns = [c for c in runs[0].columns if c != "time" and all(c in r.columns for r in runs[1:])]
    labels = labels_of(folders)
    for label, run in zip(labels[1:], runs[1:], strict=True):
        print(format_differences(labels[0], label, diff_runs(runs[0], run, columns)))
    if args.output:
        drawn = columns if len(columns) <= 6 else [c for c in ("e_d", "e_theta", "u") if c in columns] or columns[:6]
        fig = plot_columns(
            list(zip(labels, [r.data for r in runs], strict=True)),
            drawn,
            units=runs[0].units,
            title=args.title,
            width=args.width,
            dpi=args.dpi,
        )
        save_figure_as(fig, args.output, dpi=args.dpi)
        print(f"overlay of {', '.join(drawn)} written to {args.output}")
    return 0


def report(args: argparse.Namespace) -> int:
    from cosim.falsify.campaign import FALSIFY_FILE
    from cosim.report.folders import is_sweep_folder

    figures = False if args.no_figures else None if args.auto_figures else True
    if (Path(args.folder) / FALSIFY_FILE).is_file():  # its page needs the search, which the folder does not hold
        raise CosimError(
            f"{args.folder}: a falsification's folder; its report.html is written by cosim falsify: run the "
            "same cosim falsify command into it again (it replays the search from the journal, no simulation)"
        )
    if is_sweep_folder(Path(args.folder)):  # before the run folders: with --timeseries all it holds some
        from cosim.sweep.page import write_sweep_page

        path = write_sweep_page(args.folder, draw=figures is not False)
    else:
        from cosim.report.pages import write_report

        path = write_report(args.folder, figures=figures)
    print(f"report written to {path}")
    return 0
