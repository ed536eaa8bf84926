"""cosim falsify's arguments: the optimiser names the parser writes out agree with the package's."""

from __future__ import annotations

import pytest

from cosim.cli.parser import FALSIFY_OPTIMIZERS, build_parser, main


def test_the_parsers_optimisers_are_the_packages():
    from cosim.falsify.search import OPTIMISERS

    assert FALSIFY_OPTIMIZERS == OPTIMISERS


def test_defaults_and_usage_errors():
    args = build_parser().parse_args(["falsify", "s.toml", "-o", "out", "--param", "a.b=uniform(0, 1)"])
    assert (args.optimizer, args.budget, args.trials, args.seed, args.population, args.sigma0) == (
        "cmaes",
        100,
        1,
        0,
        None,
        0.3,
    )
    for bad in (["--budget", "0"], ["--optimizer", "bayes"], ["--trials", "-1"]):
        with pytest.raises(SystemExit) as info:
            main(["falsify", "s.toml", "-o", "out", *bad])
        assert info.value.code == 2
