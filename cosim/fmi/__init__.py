"""``cosim.fmi``: the one package that speaks FMI.

Modules, by role
----------------
:mod:`~cosim.fmi.archive`
    Check an ``.fmu`` file before anything runs (zip integrity, safe entry names,
    size / entry-count / compression-ratio caps, ``modelDescription.xml``, FMI
    version, a binary for this platform) and describe it (:class:`FmuInfo`, SHA-256),
    once per process and file.
:mod:`~cosim.fmi.zip_checks`
    The zip archive's checks of the above (:func:`~cosim.fmi.zip_checks.open_fmu_archive`,
    safe entry names, repeated entries, CRCs, the caps of :class:`ArchiveLimits`).
:mod:`~cosim.fmi.extraction`
    Unpack it into a private temporary folder, or the one folder a process shares
    for that file (a run's linearisation and plant, a sweep child's samples).
:mod:`~cosim.fmi.file_cache`
    :class:`~cosim.fmi.file_cache.FileCache`, what the two above keep per process and file (keyed by its path,
    ``stat`` signature and options).
:mod:`~cosim.fmi.fmpy_loading`
    fmpy's FMU classes with their function prototypes worked out once per class.
:mod:`~cosim.fmi.mapping`
    :class:`SignalMap` (one master signal on one FMU variable, ``SI = scale *
    fmu_value + offset``; :meth:`SignalMap.parse` reads ``"name"`` or
    ``{variable, scale, offset}``), :class:`PlantMapping`, :func:`resolve_mapping`
    (names, causalities, types and declared min/max checked against the model
    description, value references looked up once).
:mod:`~cosim.fmi.calls`
    The FMI 2 / FMI 3 calls behind one protocol, :class:`FmiCalls`
    (:class:`Fmi2Calls`, :class:`Fmi3Calls`).
:mod:`~cosim.fmi.me_integrator`
    :class:`DormandPrinceIntegrator`, the Model Exchange integrator between
    communication points (the reference implementation); the arithmetic of its steps
    in C (``csrc/dopri5.c``), shared with the compiled step.
:mod:`~cosim.fmi.plant`
    :class:`FmuPlant`, any FMI 2.0 / 3.0 FMU (CS or ME) as a :class:`cosim.plant.Plant`.
:mod:`~cosim.fmi.native`, :mod:`~cosim.fmi.compiled_step`, :mod:`~cosim.fmi.buffers`
    For the compiled closed loop (:mod:`cosim.loop.compiled`): the plant's C handles
    and buffers and its status hand-back (:class:`~cosim.fmi.native.NativeStepInterface`), the
    integrator's step in C (``csrc/me_step.c``), the value buffers the plant and the loop share.
:mod:`~cosim.fmi.c_library`
    The project's C sources built into cached shared libraries, loaded with ctypes.
:mod:`~cosim.fmi.fmu_controller`
    :class:`~cosim.fmi.fmu_controller.FmuController`: a controller FMU in the loop.
:mod:`~cosim.fmi.linearize`
    :func:`linearize_fmu`, the controller's design model from the FMU's derivatives.
:mod:`~cosim.fmi.variables`
    The variable listing behind ``cosim inspect``.

Call sequence of :class:`FmuPlant`
----------------------------------
1. ``FmuPlant(path, mapping)``: check and extract the file, resolve every mapped
   name against the model description (and check parameter / start values against
   the declared min/max), load the binary and **instantiate** it. The process's
   working directory is the same afterwards, whether loading worked or not.
2. ``initialize(t0)``: **set the parameters and start values** of the mapping (FMU
   units), set up the experiment at ``t0``, enter and exit **initialisation** mode
   (Model Exchange: event iteration, continuous-time mode), read the outputs at
   ``t0``. Any failure raises :class:`cosim.errors.PlantSetupError`: nothing stepped.
3. Repeated for ``t_k = t0 + k h``: ``set_inputs(u_k)`` (SI, converted to FMU units),
   ``do_step(t_k, h)``, ``outputs()`` (SI).
4. ``close()``: **terminate** (unless the FMU reported Error or Fatal) and **free**
   the instance (not after Fatal), unload, remove the extraction folder. Idempotent,
   safe after any error; also through ``with FmuPlant(...) as plant``.

What ``do_step(t, h)`` guarantees
---------------------------------
When it returns, the FMU has advanced from ``t`` to exactly ``t + h`` with the inputs
set before the call held constant over ``[t, t + h)`` (Co-Simulation: one
``doStep(t, h)``; Model Exchange: error-controlled integration that never steps
across ``t + h`` or a time event), the outputs at ``t + h`` have been read and are
finite, and :attr:`FmuPlant.time` is ``t + h``. Otherwise it raises
:class:`cosim.errors.SimulationError` naming the FMU, the call, the time, the status
and the FMU's last log lines, and the plant stays safe to ``close()``.
"""

from cosim.fmi.archive import (
    FmuInfo,
    binary_platform_dir,
    describe_fmu,
    inspect_fmu,
    sha256_of_file,
)
from cosim.fmi.calls import Fmi2Calls, Fmi3Calls, FmiCalls, FmuLog, FmuWarning, ModelExchangeCalls, status_label
from cosim.fmi.extraction import ExtractedFmu, extract_fmu
from cosim.fmi.linearize import linearize_fmu
from cosim.fmi.mapping import PlantMapping, ResolvedMapping, SignalMap, resolve_mapping
from cosim.fmi.me_integrator import DormandPrinceIntegrator, IntegratorError
from cosim.fmi.plant import FmuPlant
from cosim.fmi.probe import probe_fmu
from cosim.fmi.variables import FmuSummary, FmuVariable, format_variable_table, read_fmu_variables
from cosim.fmi.zip_checks import ArchiveLimits

__all__ = [
    "ArchiveLimits",
    "DormandPrinceIntegrator",
    "ExtractedFmu",
    "Fmi2Calls",
    "Fmi3Calls",
    "FmiCalls",
    "FmuInfo",
    "FmuLog",
    "FmuPlant",
    "FmuSummary",
    "FmuVariable",
    "FmuWarning",
    "IntegratorError",
    "ModelExchangeCalls",
    "PlantMapping",
    "ResolvedMapping",
    "SignalMap",
    "binary_platform_dir",
    "describe_fmu",
    "extract_fmu",
    "format_variable_table",
    "inspect_fmu",
    "linearize_fmu",
    "probe_fmu",
    "read_fmu_variables",
    "resolve_mapping",
    "sha256_of_file",
    "status_label",
]
