"""Pure design functions: linear model, gains H and E, LQR, sliding surfaces, T_max.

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
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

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


def finite_array(label: str, value: Any, shape: tuple[int, ...], *, error: type[ValueError] = DesignError,
                 frozen: bool = False, expected: str | None = None) -> np.ndarray:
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


@dataclass(frozen=True)
class LmiDesign:
    """The answer of :func:`lmi_design` and the facts needed to check it.

    Attributes
    ----------
    H : numpy.ndarray, shape (n,)
        Gain of ``u = H e``, ``H = K Q^-1``.
    Q : numpy.ndarray, shape (n, n)
        The LMI's ``Q = P^-1``.
    K : numpy.ndarray, shape (n,)
        The LMI's ``K = H Q``.
    P : numpy.ndarray, shape (n, n)
        Lyapunov matrix ``Q^-1`` of ``(A + B H)^T P + P (A + B H) + 2 alpha_d P < 0``.
    poles : numpy.ndarray
        Eigenvalues of ``A + B H`` (1/s).
    alpha_d, q_min, margin, weight_q : float
        The problem's data (see :func:`lmi_design`).
    h_max : float or None
        The gain bound used, if any.
    condition_Q : float
        2-norm condition number of ``Q``.
    solver, status : str
        cvxpy solver and its final status.
    """

    H: np.ndarray
    Q: np.ndarray
    K: np.ndarray
    P: np.ndarray
    poles: np.ndarray
    alpha_d: float
    q_min: float
    margin: float
    weight_q: float
    h_max: float | None
    condition_Q: float
    solver: str
    status: str

    def to_dict(self) -> dict:
        """Return a JSON-serialisable summary (complex poles as [re, im] pairs)."""
        return {
            "H": self.H.tolist(),
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "alpha_d": self.alpha_d,
            "q_min": self.q_min,
            "margin": self.margin,
            "weight_q": self.weight_q,
            "h_max": self.h_max,
            "condition_Q": self.condition_Q,
            "solver": self.solver,
            "status": self.status,
        }


def lmi_design(
    A: Any,
    B: Any,
    *,
    alpha_d: float = 0.5,
    q_min: float = 1.0,
    margin: float = 1e-6,
    h_max: float | None = None,
    weight_q: float = 1e-3,
    cond_max: float = 1e8,
    solver: str = "CLARABEL",
) -> LmiDesign:
    """Design ``H`` by the LMI of eq. (44)-(45), posed so that it has exactly one answer.

    The paper asks only for feasibility of ``A Q + Q A^T + B K + K^T B^T < 0``, which
    has infinitely many answers (any positive multiple of a solution is one). This
    function solves the well-posed problem::

        minimise    ||K||_2^2 + weight_q ||Q||_F^2
        subject to  A Q + Q A^T + B K + K^T B^T + 2 alpha_d Q  <=  -margin I   (decay rate)
                    Q  >=  q_min I                                            (normalisation)
                    ||K||_2 <= h_max                          (gain bound, if h_max given)

    and returns ``H = K Q^-1``. The objective is strictly convex in ``(Q, K)`` and the
    feasible set is convex, so the minimiser is unique. With ``P = Q^-1`` the first
    constraint is ``(A + B H)^T P + P (A + B H) + 2 alpha_d P < 0``, so every pole of
    ``A + B H`` has real part below ``-alpha_d``. Because ``Q >= q_min I``,
    ``||H||_2 <= ||K||_2 / q_min``: the objective asks for the smallest gain that
    achieves the decay rate, and ``h_max`` caps it.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (1/s).
    B : array_like, shape (n,) or (n, 1)
        Input column.
    alpha_d : float, default 0.5
        Required decay rate (1/s), >= 0: closed-loop poles have real part < -alpha_d.
    q_min : float, default 1.0
        Normalisation ``Q >= q_min I`` (> 0); fixes the LMI's scale.
    margin : float, default 1e-6
        Strictness of the decay-rate LMI (>= 0), in the units of ``Q``'s entries per s.
    h_max : float or None, default None
        Upper bound on ``||K||_2`` (hence ``||H||_2 <= h_max / q_min``), N per state unit.
    weight_q : float, default 1e-3
        Weight (> 0) of ``||Q||_F^2``; makes the objective strictly convex.
    cond_max : float, default 1e8
        Largest acceptable condition number of ``Q`` (a larger one makes ``H = K Q^-1``
        numerically meaningless).
    solver : str, default "CLARABEL"
        cvxpy solver name (an SDP solver: CLARABEL or SCS).

    Returns
    -------
    LmiDesign

    Raises
    ------
    DesignError
        Bad argument values (naming the argument); the problem infeasible (decay rate
        too large for the gain bound, or ``(A, B)`` not stabilisable); the solver not
        reaching an optimum; ``Q`` worse conditioned than ``cond_max``; or the
        returned ``H`` failing the decay-rate check.

    References
    ----------
    Paper eq. (43)-(45) and the text after them; shared/spec/controller.md,
    "Gain H by LMI".
    """
    import cvxpy as cp

    A_arr, B_arr = as_system(A, B)
    n = A_arr.shape[0]
    for name, value, lower, strict in (
        ("alpha_d", alpha_d, 0.0, False),
        ("q_min", q_min, 0.0, True),
        ("margin", margin, 0.0, False),
        ("weight_q", weight_q, 0.0, True),
        ("cond_max", cond_max, 1.0, True),
    ):
        if not (isinstance(value, (int, float)) and math.isfinite(value)) or (
            value <= lower if strict else value < lower
        ):
            relation = ">" if strict else ">="
            raise DesignError(f"lmi_design: {name} must be a finite number {relation} {lower}, got {value!r}")
    if h_max is not None and not (isinstance(h_max, (int, float)) and math.isfinite(h_max) and h_max > 0):
        raise DesignError(f"lmi_design: h_max must be None or a finite number > 0, got {h_max!r}")

    Q = cp.Variable((n, n), symmetric=True)
    K = cp.Variable((1, n))
    Bc = B_arr.reshape(n, 1)
    lyap = A_arr @ Q + Q @ A_arr.T + Bc @ K + K.T @ Bc.T + 2.0 * alpha_d * Q
    # The expression is symmetric by construction; symmetrising tells cvxpy so.
    constraints = [
        0.5 * (lyap + lyap.T) << -margin * np.eye(n),
        Q >> q_min * np.eye(n),
    ]
    if h_max is not None:
        constraints.append(cp.norm(K, 2) <= h_max)
    objective = cp.Minimize(cp.sum_squares(K) + weight_q * cp.sum_squares(Q))
    problem = cp.Problem(objective, constraints)
    try:
        problem.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise DesignError(f"lmi_design: solver {solver!r} failed: {exc}") from exc
    status = str(problem.status)
    if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        bound = f" with ||K|| <= h_max = {h_max}" if h_max is not None else ""
        raise DesignError(
            f"lmi_design: infeasible: no gain gives decay rate alpha_d = {alpha_d} 1/s{bound}; "
            "lower alpha_d, raise h_max, or check that (A, B) is stabilisable"
        )
    if status != cp.OPTIMAL or Q.value is None or K.value is None:
        raise DesignError(f"lmi_design: solver {solver!r} ended with status {status!r}, not 'optimal'")
    Q_val = 0.5 * (Q.value + Q.value.T)
    K_val = np.asarray(K.value).reshape(n)
    condition = float(np.linalg.cond(Q_val))
    if not condition <= cond_max:
        raise DesignError(
            f"lmi_design: badly conditioned: cond(Q) = {condition:.3g} > cond_max = {cond_max:.3g}; "
            "H = K Q^-1 would be dominated by round-off (lower alpha_d or rescale the states)"
        )
    H = np.linalg.solve(Q_val, K_val)  # Q symmetric: H = K Q^-1  <=>  Q H^T = K^T
    poles = closed_loop_poles(A_arr, B_arr, H)
    # The solver's tolerance is ~1e-8; allow for it relative to the pole scale.
    tolerance = 1e-6 * max(1.0, float(np.max(np.abs(poles))))
    if float(np.max(poles.real)) >= -alpha_d + tolerance:
        raise DesignError(
            f"lmi_design: the returned H = {H.tolist()} misses the decay rate: "
            f"max Re(pole) = {float(np.max(poles.real)):.6g} >= -alpha_d = {-alpha_d}"
        )
    return LmiDesign(
        H=H,
        Q=Q_val,
        K=K_val,
        P=np.linalg.inv(Q_val),
        poles=poles,
        alpha_d=float(alpha_d),
        q_min=float(q_min),
        margin=float(margin),
        weight_q=float(weight_q),
        h_max=None if h_max is None else float(h_max),
        condition_Q=condition,
        solver=solver,
        status=status,
    )


def lmi_gain(A: Any, B: Any, **options: Any) -> np.ndarray:
    """Return only ``H`` of :func:`lmi_design` (same keyword-only options).

    References
    ----------
    Paper eq. (44)-(45).
    """
    return lmi_design(A, B, **options).H


def lqr_gain(A: Any, B: Any, *, Q: Any, R: float) -> np.ndarray:
    """Return the LQR gain in this package's sign convention, ``u = H e`` with ``H = -K``.

    ``K = R^-1 B^T X`` where ``X`` solves the continuous algebraic Riccati equation
    ``A^T X + X A - X B R^-1 B^T X + Q = 0``; it minimises
    ``integral (e^T Q e + R u^2) dt``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix (1/s).
    B : array_like, shape (n,) or (n, 1)
        Input column.
    Q : array_like, shape (n, n) or (n,)
        State weight, symmetric positive semi-definite (a vector means its diagonal).
    R : float
        Input weight (> 0), per N^2.

    Returns
    -------
    numpy.ndarray, shape (n,)

    Raises
    ------
    DesignError
        Bad weights, or no stabilising Riccati solution (``(A, B)`` not stabilisable
        or ``(A, Q)`` with unobservable modes on the imaginary axis).
    """
    A_arr, B_arr = as_system(A, B)
    n = A_arr.shape[0]
    Q_arr = np.asarray(Q, dtype=float)
    if Q_arr.shape == (n,):
        Q_arr = np.diag(Q_arr)
    Q_arr = finite_array("lqr Q", Q_arr, (n, n))
    if not np.allclose(Q_arr, Q_arr.T) or np.min(np.linalg.eigvalsh(0.5 * (Q_arr + Q_arr.T))) < -1e-12:
        raise DesignError(f"lqr Q must be symmetric positive semi-definite, got {Q_arr.tolist()}")
    if not (isinstance(R, (int, float)) and math.isfinite(R) and R > 0):
        raise DesignError(f"lqr R must be a finite number > 0, got {R!r}")
    try:
        X = scipy.linalg.solve_continuous_are(A_arr, B_arr.reshape(n, 1), Q_arr, np.array([[float(R)]]))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"lqr: no stabilising Riccati solution ({exc}); check that (A, B) is stabilisable") from exc
    H = -(B_arr @ X) / float(R)
    if not is_hurwitz(A_arr + np.outer(B_arr, H)):
        raise DesignError(f"lqr: the Riccati gain H = {H.tolist()} does not stabilise A + B H")
    return H


def ackermann_surface(A: Any, B: Any, *, poles: Any) -> np.ndarray:
    """Return the sliding-surface row ``E`` whose sliding dynamics have the given poles.

    Ackermann's formula for sliding surfaces: ``E = e_n^T C^-1 p(A)`` with the
    controllability matrix ``C = [B, A B, ..., A^(n-1) B]`` and the monic polynomial
    ``p`` of degree n - 1 whose roots are ``poles``. Then ``E B = 1`` and on
    ``E e = 0`` under the equivalent control the error moves with exactly ``poles``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    poles : array_like, shape (n - 1,)
        Desired sliding-mode poles (1/s); complex ones in conjugate pairs.

    Returns
    -------
    numpy.ndarray, shape (n,)

    References
    ----------
    J. Ackermann, V. Utkin, "Sliding mode control design based on Ackermann's
    formula", IEEE TAC 43(2), 1998.
    """
    A_arr, B_arr = as_system(A, B)
    n = A_arr.shape[0]
    poles_arr = np.asarray(poles, dtype=complex).reshape(-1)
    if poles_arr.shape != (n - 1,):
        raise DesignError(f"sliding poles must be {n - 1} numbers, got {np.asarray(poles).tolist()}")
    coefficients = np.poly(poles_arr)
    if np.max(np.abs(coefficients.imag)) > 1e-9 * np.max(np.abs(coefficients)):
        raise DesignError(f"sliding poles must come in complex-conjugate pairs, got {poles_arr.tolist()}")
    coefficients = coefficients.real
    controllability = np.column_stack([np.linalg.matrix_power(A_arr, k) @ B_arr for k in range(n)])
    if np.linalg.cond(controllability) > 1e12:
        raise DesignError("ackermann_surface: (A, B) is not controllable (controllability matrix singular)")
    last_row = np.linalg.solve(controllability.T, np.eye(n)[n - 1])
    p_of_A = sum(c * np.linalg.matrix_power(A_arr, n - 1 - k) for k, c in enumerate(coefficients))
    return last_row @ p_of_A


def sliding_poles(A: Any, B: Any, E: Any) -> np.ndarray:
    """Return the poles of the motion on ``E e = 0`` under the equivalent control.

    With ``u_eq = -(E B)^-1 E A e`` the error obeys ``e' = (I - B (E B)^-1 E) A e``,
    which maps into the null space of ``E``; its restriction to that space (n - 1
    poles) is the sliding-mode dynamics.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, 1)
    E : array_like, shape (n,)

    Returns
    -------
    numpy.ndarray, shape (n - 1,)
        Poles (1/s), sorted by real part.
    """
    A_arr, B_arr = as_system(A, B)
    n = A_arr.shape[0]
    E_arr = finite_array("E", E, (n,))
    Phi = float(E_arr @ B_arr)
    if abs(Phi) < 1e-12:
        raise DesignError(f"E B = {Phi} must be non-zero for an equivalent control to exist")
    A_eq = (np.eye(n) - np.outer(B_arr, E_arr) / Phi) @ A_arr
    null_basis = scipy.linalg.null_space(E_arr.reshape(1, n))
    poles = np.linalg.eigvals(null_basis.T @ A_eq @ null_basis)
    return poles[np.lexsort((poles.imag, poles.real))]


@dataclass(frozen=True)
class FixedTimeBound:
    """The fixed-time bound of Theorem 1 and how it was obtained.

    Attributes
    ----------
    T_max : float
        ``2/(alpha theta_L) + 2/(beta theta_L)`` (s); ``inf`` if alpha or beta is 0.
    alpha, beta : float
        Coefficients of ``V1' <= -beta V1^(1/2) - alpha V1^(3/2) + omega``.
    alpha_controller, alpha_estimator : float
        The two candidates of the min defining alpha: ``2^(3/2) a3 Phi^2`` and
        ``sqrt(2) mu lambda_min(P)^2 / lambda_max(Lambda^-1)^(3/2)``.
    beta_controller, beta_estimator : float
        The two candidates of beta: ``sqrt(2) a4 Phi^2`` and
        ``sqrt(2) mu0 / lambda_max(Lambda^-1)^(1/2)``.
    alpha_limited_by, beta_limited_by : str
        ``"controller"`` or ``"estimator"``: which candidate is the min.
    dominant_term : str
        ``"alpha"`` (the V^(3/2) term, ``2/(alpha theta_L)``) or ``"beta"``
        (the V^(1/2) term, ``2/(beta theta_L)``): whichever contributes more to T_max.
    T_alpha, T_beta : float
        ``2/(alpha theta_L)`` and ``2/(beta theta_L)`` (s).
    lambda_min_P, theta_L, Phi : float
        Inputs used.
    note : str
        Caveat for readers of the report.
    """

    T_max: float
    alpha: float
    beta: float
    alpha_controller: float
    alpha_estimator: float
    beta_controller: float
    beta_estimator: float
    alpha_limited_by: str
    beta_limited_by: str
    dominant_term: str
    T_alpha: float
    T_beta: float
    lambda_min_P: float
    theta_L: float
    Phi: float
    note: str = field(default="")

    def to_dict(self) -> dict:
        """Return a JSON-serialisable dict (infinite times as the string ``"inf"``)."""
        return {k: ("inf" if isinstance(v, float) and math.isinf(v) else v) for k, v in asdict(self).items()}


def fixed_time_bound(
    *,
    a3: float,
    a4: float,
    Phi: float,
    mu: float,
    mu0: float,
    Lambda: Any,
    lambda_min_P: float,
    theta_L: float = 0.5,
) -> FixedTimeBound:
    """Return the fixed-time bound ``T_max`` of Lemma 2 / Theorem 1 (controller.md).

    ::

        beta  = min( sqrt(2) a4 lambda_min(Phi Phi^T),  sqrt(2) mu0 / lambda_max(Lambda^-1)^(1/2) )
        alpha = min( 2^(3/2) a3 lambda_min(Phi Phi^T),
                     sqrt(2) mu lambda_min(P)^2 / lambda_max(Lambda^-1)^(3/2) )
        T_max = 2 / (alpha theta_L) + 2 / (beta theta_L)

    For one input ``lambda_min(Phi Phi^T) = Phi^2``, and
    ``lambda_max(Lambda^-1) = 1 / lambda_min(Lambda)``.

    Parameters
    ----------
    a3, a4 : float
        Gains of the ``|s|``- and sign-terms of eq. (37) (>= 0).
    Phi : float
        ``E B`` (dimensionless for the paper's E).
    mu, mu0 : float
        Gains of the adaptive law eq. (31) (>= 0).
    Lambda : float or array_like
        Adaptation gain: a positive scalar, the diagonal, or a symmetric matrix.
    lambda_min_P : float
        Smallest eigenvalue of the memory matrix P (>= 0). It is zero unless the
        regressor is persistently exciting (Remark 4); a report uses the largest
        value seen in the run.
    theta_L : float, default 0.5
        Lemma 2's ``0 < theta_L < 1``.

    Returns
    -------
    FixedTimeBound

    References
    ----------
    Paper Lemma 2, Theorem 1 (eq. 38-42); shared/spec/controller.md, "Fixed-time bound".
    """
    for name, value in (("a3", a3), ("a4", a4), ("mu", mu), ("mu0", mu0), ("lambda_min_P", lambda_min_P)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise DesignError(f"fixed_time_bound: {name} must be a finite number >= 0, got {value!r}")
    if not (isinstance(Phi, (int, float)) and math.isfinite(Phi)):
        raise DesignError(f"fixed_time_bound: Phi must be a finite number, got {Phi!r}")
    if not (isinstance(theta_L, (int, float)) and 0.0 < theta_L < 1.0):
        raise DesignError(f"fixed_time_bound: theta_L must lie in (0, 1), got {theta_L!r}")
    Lambda_arr = np.atleast_1d(np.asarray(Lambda, dtype=float))
    eig_Lambda = np.linalg.eigvalsh(Lambda_arr) if Lambda_arr.ndim == 2 else Lambda_arr
    if eig_Lambda.size == 0 or not np.all(np.isfinite(eig_Lambda)) or np.min(eig_Lambda) <= 0:
        raise DesignError(f"fixed_time_bound: Lambda must be positive definite, got {Lambda_arr.tolist()}")
    lambda_max_inv = 1.0 / float(np.min(eig_Lambda))
    phi2 = float(Phi) ** 2
    beta_c = math.sqrt(2.0) * a4 * phi2
    beta_e = math.sqrt(2.0) * mu0 / math.sqrt(lambda_max_inv)
    alpha_c = 2.0**1.5 * a3 * phi2
    alpha_e = math.sqrt(2.0) * mu * lambda_min_P**2 / lambda_max_inv**1.5
    alpha = min(alpha_c, alpha_e)
    beta = min(beta_c, beta_e)
    T_alpha = math.inf if alpha <= 0 else 2.0 / (alpha * theta_L)
    T_beta = math.inf if beta <= 0 else 2.0 / (beta * theta_L)
    note = (
        "lambda_min(P) = 0: the regressor was not persistently exciting (Remark 4), so the bound is infinite; "
        if lambda_min_P == 0.0
        else ""
    ) + (
        "the paper's T_max ~ 106.1 s cannot be derived from its printed constants "
        "(it depends on lambda_min(P) and theta_L, which the paper does not give)"
    )
    return FixedTimeBound(
        T_max=T_alpha + T_beta,
        alpha=alpha,
        beta=beta,
        alpha_controller=alpha_c,
        alpha_estimator=alpha_e,
        beta_controller=beta_c,
        beta_estimator=beta_e,
        alpha_limited_by="controller" if alpha_c <= alpha_e else "estimator",
        beta_limited_by="controller" if beta_c <= beta_e else "estimator",
        dominant_term="alpha" if T_alpha >= T_beta else "beta",
        T_alpha=T_alpha,
        T_beta=T_beta,
        lambda_min_P=float(lambda_min_P),
        theta_L=float(theta_L),
        Phi=float(Phi),
        note=note,
    )
