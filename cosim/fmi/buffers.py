"""The plant's value buffers: what the FMU's set-real and get-real calls read and write.

One record per plant (:attr:`cosim.fmi.FmuPlant.buffers`), shared by the plant's own
calls and by a compiled loop, which calls the same C functions on the same buffers
(:mod:`cosim.fmi.native`). The conversion to SI: ``si = fmu * scale + offset`` for
outputs, ``fmu = (si - offset) * inv_scale`` for inputs (:class:`cosim.fmi.SignalMap`).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.fmi.calls import value_reference_array
from cosim.fmi.mapping import ResolvedMapping

__all__ = ["SignalBuffers"]


@dataclass(frozen=True, eq=False)
class SignalBuffers:
    """A plant's input and output buffers, in FMU units, and their conversion to SI.

    Attributes
    ----------
    n_inputs, n_outputs : int
    input_vrs, output_vrs : ctypes array of uint32
        The value references (length at least 1).
    inputs_c, outputs_c : ctypes array of double
        The values the FMU calls read (inputs) and write (outputs), in FMU units.
    inputs_fmu, outputs_fmu : numpy.ndarray
        The same memory as numpy arrays of length ``n_inputs`` / ``n_outputs``.
    inputs_si : numpy.ndarray
        Scratch for the SI inputs being converted.
    outputs_si : numpy.ndarray
        The SI outputs; ``outputs_fmu`` itself when there is no conversion.
    input_inv_scale, input_offset, output_scale, output_offset : numpy.ndarray
        The conversion, one entry per signal.
    input_identity, output_identity : bool
        No conversion at all: values are copied unchanged.
    """

    n_inputs: int
    n_outputs: int
    input_vrs: Any
    output_vrs: Any
    inputs_c: Any
    outputs_c: Any
    inputs_fmu: np.ndarray
    outputs_fmu: np.ndarray
    inputs_si: np.ndarray
    outputs_si: np.ndarray
    input_inv_scale: np.ndarray
    input_offset: np.ndarray
    output_scale: np.ndarray
    output_offset: np.ndarray
    input_identity: bool
    output_identity: bool

    @classmethod
    def for_mapping(cls, resolved: ResolvedMapping) -> SignalBuffers:
        """Buffers for the resolved mapping's inputs and outputs, zero-filled."""
        n_in, n_out = len(resolved.input_vrs), len(resolved.output_vrs)
        inputs_c = (ctypes.c_double * max(n_in, 1))()
        outputs_c = (ctypes.c_double * max(n_out, 1))()
        outputs_fmu = np.ctypeslib.as_array(outputs_c)[:n_out]
        output_identity = bool(np.all(resolved.output_scale == 1.0) and np.all(resolved.output_offset == 0.0))
        return cls(
            n_inputs=n_in,
            n_outputs=n_out,
            input_vrs=value_reference_array(resolved.input_vrs),
            output_vrs=value_reference_array(resolved.output_vrs),
            inputs_c=inputs_c,
            outputs_c=outputs_c,
            inputs_fmu=np.ctypeslib.as_array(inputs_c)[:n_in],
            outputs_fmu=outputs_fmu,
            inputs_si=np.zeros(n_in),
            # without a conversion the SI outputs are the FMU's buffer itself (outputs() copies)
            outputs_si=outputs_fmu if output_identity else np.zeros(n_out),
            input_inv_scale=np.asarray(1.0 / resolved.input_scale, dtype=float).reshape(n_in),
            input_offset=np.asarray(resolved.input_offset, dtype=float).reshape(n_in),
            output_scale=np.asarray(resolved.output_scale, dtype=float).reshape(n_out),
            output_offset=np.asarray(resolved.output_offset, dtype=float).reshape(n_out),
            input_identity=bool(np.all(resolved.input_scale == 1.0) and np.all(resolved.input_offset == 0.0)),
            output_identity=output_identity,
        )

    def outputs_to_si(self) -> None:
        """Convert the FMU outputs just read into :attr:`outputs_si`."""
        if not self.output_identity:
            si = self.outputs_si
            np.multiply(self.outputs_fmu, self.output_scale, out=si)
            si += self.output_offset
