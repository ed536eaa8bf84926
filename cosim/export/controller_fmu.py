"""``cosim export-controller``: the scenario's controller and reference model as a Co-Simulation FMU.

Two forms (:func:`export_controller_fmu`'s ``form``):

* ``"c"`` (the default): FMI 2.0 or 3.0, compiled C from the controller's C core, the
  one cosim's loops run; the target needs nothing but the FMU
  (:mod:`cosim.export.controller_c`).
* ``"python"``: FMI 2.0 made with pythonfmu, for a controller that exists only in
  Python; described below.

For the Python form, the controller is designed here, at export time (the LMI, Riccati or Ackermann
design runs once, on this machine); the FMU carries the designed numbers (H, E, A, B,
h, every option) in ``resources/controller_form.json`` and rebuilds the controller
from them with the given gains, so nothing is solved on the target. It carries the
reference model too: the error it feeds the controller is ``e = y - z_r(t_k)``, with
``z_r`` integrated exactly as the cosim master does (:class:`cosim.loop.blocks.ReferenceModel`).

The FMU is made with pythonfmu 0.7: its model is
:mod:`cosim.export.controller_slave`, which runs on the target inside the
importer's process. What the target needs (:func:`target_requirements`) is written
into the model description's ``description`` attribute and into
``resources/controller_form.json``: CPython of the exporting major.minor version,
already loaded in the importing process (pythonfmu's binary calls into the process's
libpython and does not load one itself: importers written in Python, such as fmpy or
libcosimpy, qualify; a C/C++ importer must preload libpython), with numpy and scipy
installed. pythonfmu itself, the ``controller`` package and ``cosim/loop/blocks.py`` are
copied into the FMU's resources, and so is this machine's build of the controller's C
core (``resources/kernels``): a target of the same platform loads it as it is
(:mod:`controller.native`), any other builds its own (a C compiler).

Interface: inputs ``d, theta, d_dot, theta_dot`` (m, rad, m/s, rad/s: the plant's
outputs in SI), outputs ``u`` (N) and the controller's signals under the names it
gives them (``s, xi_hat, w_hat_1..4, u_n, u_d, u_s, ...`` for the proposed
controller), and the fixed parameter ``h``. Timing: see the slave's docstring.
"""

from __future__ import annotations

import json
import platform
import shutil
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import CosimError
from cosim.export import scenario_bridge as bridge
from cosim.scenario import Scenario

#: The controller FMU's inputs: the plant's outputs, SI.
CONTROLLER_INPUTS: tuple[str, ...] = ("d", "theta", "d_dot", "theta_dot")
FORM_VERSION = "1"
_SLAVE = Path(__file__).with_name("controller_slave.py")
_PROJECT_ROOT = Path(__file__).resolve().parents[2]
_RUNTIME_PACKAGES = ("numpy", "scipy")


class ExportError(CosimError):
    """The scenario's controller cannot be exported (no exportable form), or the export failed."""


def target_requirements() -> dict[str, Any]:
    """What the target machine needs to run a controller FMU exported here.

    Returns
    -------
    dict
        ``python`` (major.minor of this interpreter), ``packages`` (name -> the
        ``>=`` version installed here), and ``note`` (how the Python is found).
    """
    packages = {}
    for name in _RUNTIME_PACKAGES:
        try:
            packages[name] = f">={metadata.version(name)}"
        except metadata.PackageNotFoundError:
            packages[name] = ""
    major_minor = ".".join(platform.python_version_tuple()[:2])
    return {
        "python": major_minor,
        "packages": packages,
        "note": (
            f"CPython {major_minor} loaded in the importing process (pythonfmu's binary uses the "
            "process's libpython; Python-based importers such as fmpy and libcosimpy qualify, a C/C++ "
            "importer must preload libpython) with "
            + ", ".join(f"{n}{v}" for n, v in packages.items())
            + " installed; pythonfmu, the controller package and cosim/loop/blocks.py are inside the FMU"
        ),
    }


def controller_export_form(scenario: Scenario) -> dict[str, Any]:
    """Design the scenario's controller and return its exportable form (JSON-ready).

    The form names the method and every option with the designed gains filled in as
    numbers (``H``, ``E``), so that rebuilding it solves nothing, plus the design
    model, the step, the time grid and the reference input.

    Parameters
    ----------
    scenario : mapping
        A resolved scenario.

    Returns
    -------
    dict

    Raises
    ------
    ExportError
        The controller has no exportable form (a method this exporter does not know
        how to carry, e.g. ``method = "fmu"`` or a custom controller object), naming
        the method and the scenario file.
    """
    from controller import (
        ProposedController,
        SlidingModeController,
        StateFeedbackController,
    )

    method, options = bridge.controller_table(scenario)
    src = bridge.source(scenario)
    if method not in ("proposed", "proposed-adaptive-bound", "state-feedback", "lqr", "smc"):
        raise ExportError(
            f"{src}: [controller].method = {method!r}: has no exportable form; cosim export-controller "
            "carries 'proposed', 'proposed-adaptive-bound', 'state-feedback', 'lqr' and 'smc' "
            "(a controller that already is an FMU is handed over as that FMU)"
        )
    A, B = bridge.design_model(scenario, **_design_plant(scenario))
    ctrl = bridge.build_controller(scenario, A, B)
    options = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in options.items()}
    if isinstance(ctrl, ProposedController):
        options.update(H=ctrl.params.H.tolist(), E=ctrl.params.E.tolist())
        build, gains = "make_controller", {"H": ctrl.params.H.tolist(), "E": ctrl.params.E.tolist()}
    elif isinstance(ctrl, StateFeedbackController):
        build, gains = "state-feedback", {"H": ctrl.H.tolist()}
    elif isinstance(ctrl, SlidingModeController):
        options["E"] = ctrl.params.E.tolist()
        build, gains = "make_controller", {"E": ctrl.params.E.tolist()}
    else:
        raise ExportError(
            f"{src}: [controller].method = {method!r} built a {type(ctrl).__name__}, which has no exportable form"
        )
    t0, t_stop, h, n = bridge.timing(scenario)
    requirements = target_requirements()
    name = bridge.scenario_name(scenario)
    return {
        "form_version": FORM_VERSION,
        "version": FORM_VERSION,
        "scenario": name,
        "method": method,
        "build": build,
        "options": options,
        **gains,
        "A": np.asarray(A, dtype=float).tolist(),
        "B": np.asarray(B, dtype=float).reshape(4).tolist(),
        "h": h,
        "t0": t0,
        "t_stop": t_stop,
        "n_steps": n,
        "reference": bridge.reference_terms(scenario),
        "signal_names": list(ctrl.signal_names),
        "requirements": requirements,
        "description": (
            f"cosim controller {method!r} of scenario {name!r} with its reference model; "
            f"fixed step h = {h!r} s; needs on the target: {requirements['note']}"
        ),
    }


def _design_plant(scenario: Any) -> dict[str, Any]:
    """The plant FMU and mapping, needed only when the design model linearises the FMU."""
    if scenario.design.source != "linearize":
        return {}
    fmu, mapping = bridge.plant_fmu_and_mapping(scenario)
    return {"fmu": fmu, "mapping": mapping}


#: The forms ``cosim export-controller --form`` offers.
FORMS = ("c", "python")


def export_controller_fmu(scenario: Scenario, output: str | Path, *, form: str = "c", fmi_version: int = 2) -> Path:
    """Write the scenario's controller FMU to ``output`` (atomically) and return its path.

    The FMU is checked with :func:`fmpy.validate_fmu` before it replaces ``output``.

    Parameters
    ----------
    scenario : Scenario
        A resolved scenario.
    output : path-like
        The ``.fmu`` file to write.
    form : {"c", "python"}
        ``"c"``: compiled C, FMI 2.0 or 3.0, nothing needed on the target
        (:mod:`cosim.export.controller_c`); ``"python"``: pythonfmu, FMI 2.0 only.
    fmi_version : {2, 3}
        The FMI version of the C form.

    Raises
    ------
    ExportError
        No exportable form, an unknown form or version, or building/validating the FMU
        failed (the message says why).
    """
    output = Path(output)
    if output.suffix != ".fmu":
        raise ExportError(f"-o {str(output)!r}: expected a file name ending in .fmu")
    if form not in FORMS:
        raise ExportError(f"--form {form!r}: expected one of {', '.join(FORMS)}")
    if fmi_version not in (2, 3) or (form == "python" and fmi_version != 2):
        raise ExportError(
            f"--fmi {fmi_version!r}: expected 2 or 3 for --form c, 2 for --form python (pythonfmu makes FMI 2.0 only)"
        )
    if form == "c":
        return _export_c(scenario, output, fmi_version)
    return _export_python(scenario, output)


def _export_c(scenario: Scenario, output: Path, fmi_version: int) -> Path:
    """The C form: designed here, compiled, validated, written atomically."""
    from cosim.export.controller_c import CFmuError, build_c_fmu, c_form

    method, _ = bridge.controller_table(scenario)
    src = bridge.source(scenario)
    if method == "fmu":
        raise ExportError(
            f"{src}: [controller].method = 'fmu': has no exportable form; a controller that already is an FMU "
            "is handed over as that FMU"
        )
    A, B = bridge.design_model(scenario, **_design_plant(scenario))
    ctrl = bridge.build_controller(scenario, A, B)
    t0, t_stop, h, _ = bridge.timing(scenario)
    try:
        form = c_form(
            ctrl,
            reference=bridge.reference_model(scenario, A, B),
            t0=t0,
            h=h,
            t_stop=t_stop,
            method=method,
            scenario=bridge.scenario_name(scenario),
        )
        data = build_c_fmu(form, fmi_version)
    except CFmuError as exc:
        raise ExportError(f"{src}: {exc}") from exc
    output.parent.mkdir(parents=True, exist_ok=True)
    partial = output.with_name(output.name + ".partial")
    partial.write_bytes(data)
    problems = _validate(partial)
    if problems:
        partial.unlink(missing_ok=True)
        raise ExportError(f"the controller FMU built for {output} fails fmpy.validate_fmu: " + "; ".join(problems))
    partial.replace(output)
    return output


def _export_python(scenario: Scenario, output: Path) -> Path:
    """The pythonfmu form (FMI 2.0): the module docstring."""
    form = controller_export_form(scenario)
    from pythonfmu.builder import FmuBuilder

    output.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cosim_export_") as tmp:
        stage = Path(tmp) / "stage"
        (stage / "cosim").mkdir(parents=True)
        shutil.copy2(_SLAVE, stage / _SLAVE.name)
        shutil.copytree(
            _PROJECT_ROOT / "controller", stage / "controller", ignore=shutil.ignore_patterns("__pycache__")
        )
        (stage / "cosim" / "loop").mkdir(parents=True)
        shutil.copy2(_PROJECT_ROOT / "cosim" / "loop" / "blocks.py", stage / "cosim" / "loop" / "blocks.py")
        (stage / "cosim" / "__init__.py").write_text('"""The part of cosim a controller FMU needs."""\n')
        (stage / "cosim" / "loop" / "__init__.py").write_text('"""The signal blocks a controller FMU needs."""\n')
        form_file = stage / "controller_form.json"
        form_file.write_text(json.dumps(form, indent=1) + "\n", encoding="utf-8")
        project_files = [stage / "controller", stage / "cosim", form_file]
        kernels = _stage_kernels(stage / "kernels")
        if kernels is not None:
            project_files.append(kernels)
        built = Path(tmp) / "Controller.fmu"
        try:
            FmuBuilder.build_FMU(
                stage / _SLAVE.name,
                dest=built,
                project_files=project_files,
                canHandleVariableCommunicationStepSize=False,
            )
        except Exception as exc:  # pythonfmu raises plain exceptions
            raise ExportError(f"building the controller FMU {output} with pythonfmu failed: {exc}") from exc
        problems = _validate(built)
        if problems:
            raise ExportError(f"the controller FMU built for {output} fails fmpy.validate_fmu: " + "; ".join(problems))
        partial = output.with_name(output.name + ".partial")
        shutil.copyfile(built, partial)
        partial.replace(output)
    return output


def _stage_kernels(folder: Path) -> Path | None:
    """Copy this machine's build of the controller's C core (``ccore-<key>/``, with its
    ``build.json``) into ``folder`` (the FMU's ``resources/kernels``); None if it cannot be built.

    The slave hands the folder to :func:`controller.build_cache.add_prebuilt_dir`: a
    target of the same platform loads the C core as it is (no C compiler, no build at the
    importer's first instantiation; :func:`controller.native.load`); any other builds its
    own, as an FMU without it would.
    """
    from controller.native import NativeBuildError, NativeLayoutError, load

    try:
        core = load().path.parent
    except (NativeBuildError, NativeLayoutError, OSError):
        return None
    shutil.copytree(core, folder / core.name)
    return folder


def _validate(path: Path) -> list[str]:
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(path)))
