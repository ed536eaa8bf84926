"""Errors the toolkit raises on bad input; the CLI maps each to a message and exit code.

Every message names the offending thing (file, variable, key, value) and what was
expected, so a user can fix the input without reading the code.
"""


class CosimError(Exception):
    """Base of all errors caused by the user's input or the plant, not by a bug."""

    exit_code = 2


class FmuError(CosimError):
    """The FMU file cannot be used: not a zip, bad modelDescription.xml, no binary, ..."""


class FmuBuildError(CosimError):
    """Building our own FMU from its sources failed."""


class MappingError(CosimError):
    """A variable mapping names an FMU variable that does not exist or does not fit."""


class ScenarioError(CosimError):
    """A scenario file or override has a missing, unknown or invalid key."""


class OutputError(CosimError):
    """The result folder cannot be created or written (checked before anything runs)."""


class SimulationError(CosimError):
    """The run failed midway (FMU error status, non-finite signal); what was recorded is kept."""

    exit_code = 3


class PlantSetupError(SimulationError):
    """The plant refused its set-up: a parameter or start value, or its initialisation.

    Raised before the first step, so it is bad input (exit code 2, nothing was run),
    not a failure midway. It derives from :class:`SimulationError` because it is
    the same kind of fault (the FMU returned an error status, or its initial outputs
    are not finite) and code that handles any plant failure catches that; code that
    must tell "nothing ran" from "failed midway" catches this class first.
    """

    exit_code = 2


class UsageError(CosimError):
    """A command-line or call argument is out of range (e.g. ``--jobs 0``); exit code 2."""
