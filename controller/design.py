"""Pure design functions: the linear model, the paper's gains, and the checks every design uses.

The gains have their own modules: :mod:`controller.design_lmi` (H from the LMI),
:mod:`controller.design_classical` (LQR, Ackermann surface, sliding poles) and
:mod:`controller.design_fixed_time` (Theorem 1's T_max).

Arrays in, arrays out; nothing here keeps state. Conventions used throughout:

* state / error ordering ``[d, theta, d_dot, theta_dot]`` (m, rad, m/s, rad/s),
  one input ``u`` (N);
* ``B`` is the input column, accepted as shape ``(4,)`` or ``(4, 1)`` and returned
  as shape ``(4,)``;
* state feedback is written ``u = H e`` (``H`` shape ``(4,)``), so a stabilising
  ``H`` makes ``A + B H`` Hurwitz (paper eq. 32 and 44);
* ``E`` is the sliding-surface row (shape ``(4,)``), ``Phi = E B`` (a scalar).

References are to Chen, Zhao, Jin, Wang, *Actuators* 2025, 14, 245, as read by
``shared/spec/plant.md`` and ``shared/spec/controller.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.errors import DesignError

#: plant.md's physical parameters and their defaults (SI; g = 9.81 m/s^2). The FMU's
#: variable table (fmu/variables.toml) carries the same start values: a test checks it.
PLANT_PARAMETERS: dict[str, float] = {
    "Mc": 18.04,
    "Mp": 4.06,
    "lg": 0.2,
    "Ir": 0.14,
    "eta_c": 44.84,
    "eta_p": 0.0015,
    "g": 9.81,
}

#: The paper's physical parameters (Section 4) with the g of its printed matrices.
PAPER_PARAMETERS: dict[str, float] = {**PLANT_PARAMETERS, "g": 9.8}

#: The paper's LMI result ``H = [1.357, 16.395, 4.598, 0.009]`` with the signs the text
#: lost restored as the reading for which ``A + B H`` is Hurwitz on the paper's plant
#: (controller.md: poles about -0.18 +- 5.54j, -0.028, -2.10).
H_PAPER: np.ndarray = np.array([-1.357, 16.395, -4.598, 0.009])

#: The paper's sliding-surface row (Remark 3, Section 4.1); ``E_PAPER @ B = 1.0048``
#: on the paper's plant with g = 9.8.
E_PAPER: np.ndarray = np.array([1.2, 0.7, 22.7, 1.0])

for _array in (H_PAPER, E_PAPER):
    _array.flags.writeable = False


def finite_array(
    label: str,
    value: Any,
    shape: tuple[int, ...],
    *,
    error: type[ValueError] = DesignError,
    frozen: bool = False,
    expected: str | None = None,
) -> np.ndarray:
    """Return ``value`` as a float64 array of ``shape``, all finite, or raise ``error``.

    The one array check of the package: design functions raise :class:`DesignError`,
    parameter classes :class:`ControllerConfigError` (``error``). ``frozen`` returns a
    read-only copy (for frozen dataclasses); ``expected`` describes the value in the
    type error (default: "a numeric array of shape ...").
    """
    try:
        array = np.array(value, dtype=float) if frozen else np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        wanted = expected or f"a numeric array of shape {shape}"
        raise error(f"{label} must be {wanted}, got {value!r}") from exc
    if array.shape != shape:
        raise error(f"{label} must have shape {shape}, got shape {array.shape}: {value!r}")
    if not np.all(np.isfinite(array)):
        raise error(f"{label} must be finite, got {array.tolist()}")
    if frozen:
        array.flags.writeable = False
    return array


def as_system(A: Any, B: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate a single-input linear model and return it as ``(A (n, n), B (n,))``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (1/s blocks; for the cart-pendulum n = 4).
    B : array_like, shape (n,) or (n, 1)
        Input column (state units per N per s).

    Raises
    ------
    DesignError
        If a shape does not match or an entry is not finite.
    """
    A_arr = np.asarray(A, dtype=float)
    if A_arr.ndim != 2 or A_arr.shape[0] != A_arr.shape[1]:
        raise DesignError(f"A must be a square matrix, got shape {A_arr.shape}")
    n = A_arr.shape[0]
    A_arr = finite_array("A", A_arr, (n, n))
    B_arr = np.asarray(B, dtype=float)
    if B_arr.shape == (n, 1):
        B_arr = B_arr[:, 0]
    B_arr = finite_array("B", B_arr, (n,))
    if not np.any(B_arr != 0.0):
        raise DesignError("B must not be all zeros: the input would not act on the state")
    return A_arr, B_arr


def _check_physical(**values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise DesignError(f"plant parameter {name} must be a finite number, got {value!r}")
    for name in ("Mc", "Mp", "lg", "Ir", "g"):
        if name in values and values[name] <= 0.0:
            raise DesignError(f"plant parameter {name} must be > 0, got {values[name]!r}")
    for name in ("eta_c", "eta_p"):
        if name in values and values[name] < 0.0:
            raise DesignError(f"plant parameter {name} must be >= 0, got {values[name]!r}")


def nominal_mass_matrix(*, Mc: float, Mp: float, lg: float, Ir: float) -> np.ndarray:
    """Return the mass matrix ``M0`` of eq. (1) at theta = 0.

    ``M0 = [[Mc + Mp, Mp lg], [Mp lg, Ir + Mp lg^2]]``. The master uses it to turn the
    paper's disturbance in generalised accelerations into the FMU's generalised
    forces, ``[F_dist, tau_dist] = -M0 delta_D`` (scenarios.md).

    Parameters
    ----------
    Mc : float
        Cart mass (kg).
    Mp : float
        Pendulum mass (kg).
    lg : float
        Distance from the pivot to the pendulum's centre of gravity (m).
    Ir : float
        Pendulum inertia about its centre of gravity (kg m^2).

    Returns
    -------
    numpy.ndarray, shape (2, 2)
        ``M0`` in (kg, kg m; kg m, kg m^2).

    References
    ----------
    Paper eq. (1) and (2); shared/spec/scenarios.md.
    """
    _check_physical(Mc=Mc, Mp=Mp, lg=lg, Ir=Ir)
    return np.array([[Mc + Mp, Mp * lg], [Mp * lg, Ir + Mp * lg**2]])


@dataclass(frozen=True)
class LinearisationTerms:
    """The terms of eq. (2), ``D x'' + V x' + J x = G u``, premultiplied by adj(M0).

    Attributes
    ----------
    D : float
        ``det(M0) = (Mc + Mp) Ir + Mp Mc lg^2`` (kg^2 m^2).
    V : numpy.ndarray, shape (2, 2)
        Damping term ``adj(M0) diag(eta_c, eta_p)``.
    J : numpy.ndarray, shape (2, 2)
        Stiffness term ``adj(M0) [[0, 0], [0, Mp g lg]]``.
    G : numpy.ndarray, shape (2,)
        Input term ``adj(M0) [1, 0]``.
    """

    D: float
    V: np.ndarray
    J: np.ndarray
    G: np.ndarray


def linearisation_terms(
    *, Mc: float, Mp: float, lg: float, Ir: float, eta_c: float, eta_p: float, g: float
) -> LinearisationTerms:
    """Return ``D, V, J, G`` of the linearisation about theta = 0 (plant.md).

    Parameters
    ----------
    Mc, Mp : float
        Cart and pendulum masses (kg).
    lg : float
        Pivot to centre-of-gravity distance (m).
    Ir : float
        Pendulum inertia (kg m^2).
    eta_c : float
        Cart viscous damping (N s/m).
    eta_p : float
        Pendulum viscous damping (N m s/rad).
    g : float
        Gravitational acceleration (m/s^2).

    Returns
    -------
    LinearisationTerms

    References
    ----------
    Paper eq. (2) and (14)-(16); shared/spec/plant.md, "Linearisation".
    """
    _check_physical(Mc=Mc, Mp=Mp, lg=lg, Ir=Ir, eta_c=eta_c, eta_p=eta_p, g=g)
    D = (Mc + Mp) * Ir + Mp * Mc * lg**2
    G = np.array([Mp * lg**2 + Ir, -Mp * lg])
    V = np.array([[eta_c * (Mp * lg**2 + Ir), -eta_p * Mp * lg], [-eta_c * Mp * lg, eta_p * (Mc + Mp)]])
    J = np.array([[0.0, -(Mp**2) * lg**2 * g], [0.0, (Mp + Mc) * Mp * g * lg]])
    return LinearisationTerms(D=D, V=V, J=J, G=G)


def linear_model(
    *,
    Mc: float = PLANT_PARAMETERS["Mc"],
    Mp: float = PLANT_PARAMETERS["Mp"],
    lg: float = PLANT_PARAMETERS["lg"],
    Ir: float = PLANT_PARAMETERS["Ir"],
    eta_c: float = PLANT_PARAMETERS["eta_c"],
    eta_p: float = PLANT_PARAMETERS["eta_p"],
    g: float = PLANT_PARAMETERS["g"],
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(A, B)`` of ``z' = A z + B u`` linearised about the hanging position.

    ``A = [[0, I2], [-J/D, -V/D]]`` and ``B = [0, 0, G/D]`` with the terms of
    :func:`linearisation_terms`. The defaults are plant.md's (g = 9.81); the paper's
    printed matrices use g = 9.8 (see :data:`PAPER_PARAMETERS`).

    Parameters
    ----------
    Mc, Mp : float
        Cart and pendulum masses (kg).
    lg : float
        Pivot to centre-of-gravity distance (m).
    Ir : float
        Pendulum inertia (kg m^2).
    eta_c : float
        Cart viscous damping (N s/m).
    eta_p : float
        Pendulum viscous damping (N m s/rad).
    g : float
        Gravitational acceleration (m/s^2).

    Returns
    -------
    A : numpy.ndarray, shape (4, 4)
        State matrix (1/s and 1/s^2 blocks).
    B : numpy.ndarray, shape (4,)
        Input column (m/s^2 per N and rad/s^2 per N in its last two entries).

    References
    ----------
    Paper eq. (2), (14)-(16) and Section 4.1; shared/spec/plant.md.
    """
    terms = linearisation_terms(Mc=Mc, Mp=Mp, lg=lg, Ir=Ir, eta_c=eta_c, eta_p=eta_p, g=g)
    A = np.zeros((4, 4))
    A[0:2, 2:4] = np.eye(2)
    A[2:4, 0:2] = -terms.J / terms.D
    A[2:4, 2:4] = -terms.V / terms.D
    B = np.zeros(4)
    B[2:4] = terms.G / terms.D
    return A, B


def default_E(B: Any) -> np.ndarray:
    """Return the sliding-surface row ``E = B^T / (B^T B)``, for which ``E B = 1``.

    Parameters
    ----------
    B : array_like, shape (n,) or (n, 1)
        Input column.

    Returns
    -------
    numpy.ndarray, shape (n,)

    References
    ----------
    Paper Remark 3 (any E with E B invertible); shared/spec/controller.md, eq. (33).
    """
    B_arr = np.asarray(B, dtype=float).reshape(-1)
    norm2 = float(B_arr @ B_arr)
    if not (norm2 > 0.0 and math.isfinite(norm2)):
        raise DesignError(f"B must be finite and non-zero for default_E, got {B_arr.tolist()}")
    return B_arr / norm2


def closed_loop_poles(A: Any, B: Any, H: Any) -> np.ndarray:
    """Return the eigenvalues of ``A + B H`` (1/s), sorted by real part then imaginary part.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    H : array_like, shape (n,)
        State-feedback row of ``u = H e`` (N per state unit).

    References
    ----------
    Paper eq. (43)-(44).
    """
    A_arr, B_arr = as_system(A, B)
    H_arr = finite_array("H", H, (A_arr.shape[0],))
    poles = np.linalg.eigvals(A_arr + np.outer(B_arr, H_arr))
    return poles[np.lexsort((poles.imag, poles.real))]


def is_hurwitz(A: Any, *, margin: float = 0.0) -> bool:
    """Return whether every eigenvalue of ``A`` has real part below ``-margin`` (1/s)."""
    return bool(np.max(np.linalg.eigvals(np.asarray(A, dtype=float)).real) < -margin)
