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


class PlantTerminated(SimulationError):
    """The FMU asked to end the simulation (FMI 2 ``fmi2Terminated``, FMI 3 ``terminateSimulation``).

    Not a failure of the FMU: it reached a state past which its model does not go
    (a load hitting its end stop, a tank running empty). The results up to
    :attr:`last_output_time` are valid; what the run should report is "terminated
    by the FMU at t = ...", with the rows kept. It derives from
    :class:`SimulationError`, so code that does not know it still ends the run as
    incomplete, never as completed; but its exit code is 0: the run ended the way
    the model asked, as FMPy's ``simulate_fmu`` and Simulink end a run whose model
    stops it. The result folder's ``"status": "terminated"`` (and ``failure.time``)
    tells it from a completed run; ``cosim run`` says so on stderr, and in
    ``cosim compare`` the row's status is ``terminated``.

    Attributes
    ----------
    time : float
        The time (s) the FMU reached when it asked to terminate (FMI 2
        ``fmi2LastSuccessfulTime`` / the end of the last accepted internal step).
    last_output_time : float
        The last communication point (s) whose outputs were read: the last row.
    """

    exit_code = 0

    def __init__(self, message: str, *, time: float, last_output_time: float):
        super().__init__(message)
        self.time = time
        self.last_output_time = last_output_time


class UsageError(CosimError):
    """A command-line or call argument is out of range (e.g. ``--jobs 0``); exit code 2."""
