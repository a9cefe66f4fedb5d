"""Integration of a model between communication points (no physics here).

:func:`rk4_advance` takes ``n`` classical Runge--Kutta steps of size ``h/n`` with the input
held (the zero-order hold of a co-simulation step) and lands exactly on ``t + h``.
The error-controlled integrators are embedded Runge--Kutta pairs (:data:`PAIRS`):
:func:`dopri54_advance` (Dormand--Prince 5(4), the default) and :func:`tsit54_advance`
(Tsitouras 5(4)), both FSAL, under one step-size controller (:func:`step_factor_accepted`,
:func:`step_factor_rejected`) and one error norm; each lands exactly on ``t + h``.  The
truth model, the CDM and the closed-loop reference (:mod:`hsv_components.analysis.reference`) bind
these same functions, so the coefficients and the controller have one source.  The
derivative ``f(k, aux, x, u, out)`` writes into ``out``; ``k`` and ``aux`` are the model's
constant arrays (the kernel form of :mod:`hsv_components.physics.truth_model` and
:mod:`hsv_components.design_model.cdm`).  Compiled together with the model kernel when numba is there.

Structure, by measurement: one routine taking any pair's tableau as arguments (loops over
the stages) ran 2--4 % slower compiled than the unrolled Dormand--Prince code (truth model,
0.02 s intervals at rtol 1e-8: median 46.5 against 45.5 and 47.2 against 45.6 us per
interval, 300 interleaved runs each), so each pair has its own unrolled stage code, built from
module constants that the tableau records (:data:`DOPRI54`, :data:`TSIT54`) are made of too,
and the two share the controller functions (the refactored Dormand--Prince takes the same
steps bit for bit as before, at the same speed).  The pair was chosen by
``benchmarks/bench_integrators.py`` (figures in docs/truth_model.md): Tsitouras needs
12--20 % fewer evaluations than Dormand--Prince for the same global error on the plant's
transients, 8--11 % fewer at the same tolerance; a modest gain, so Dormand--Prince stays the
default and Tsitouras is selectable (the plants' ``integrator = 2``; ``pair="tsit54"``).

Step-size rule of RK4 (:func:`substeps`): h/n <= ``h_max_s``.  RK4's amplification factor
for a lightly damped mode of frequency w has a phase error ~ (w h)^5/120 and an amplitude error
~ (w h)^6/144 per step; the third bending mode (109.1 rad/s) at the default 2.5 ms has
w h = 0.27, i.e. 1.2e-5 rad phase and 3e-6 relative amplitude per step, far below what the
co-simulation coupling contributes; the stability limit w h < 2.8 is never approached.
"""
from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

#: default largest internal step [s]
DEFAULT_H_MAX_S = 2.5e-3


def substeps(h: float, h_max_s: float = DEFAULT_H_MAX_S) -> int:
    """Number of equal RK4 steps so that each is at most ``h_max_s`` (at least 1).

    Parameters
    ----------
    h : float
        Interval [s].
    h_max_s : float, optional
        Largest step [s], > 0.

    Returns
    -------
    int
        The number of steps, >= 1.
    """
    n = int(math.ceil(h / h_max_s - 1e-9))
    return n if n > 1 else 1


def model_derivatives(k, aux, x, u, out) -> None:  # pragma: no cover - always rebound
    """Placeholder: :func:`rk4_advance` is used through :func:`bind_rk4`, which binds this name.

    Parameters
    ----------
    k, aux : object
        The model's constants.
    x, u : sequence of float
        State and input.
    out : sequence of float
        Output for dx/dt.

    Raises
    ------
    NotImplementedError
        Always (unbound).
    """
    raise NotImplementedError("rk4_advance must be bound to a model with bind_rk4()")


def bind_to_model(func, derivatives):
    """One of this module's model functions (:func:`rk4_advance`, :func:`hold_error`, a pair's
    stepping function) calling ``derivatives(k, aux, x, u, out)`` (plain Python).

    Parameters
    ----------
    func : callable
        The function, which calls the global ``model_derivatives``.
    derivatives : callable
        ``derivatives(k, aux, x, u, out)``, writing dx/dt into ``out``.

    Returns
    -------
    callable
        ``func`` with ``model_derivatives`` bound to ``derivatives``.
    """
    from .jit import rebind
    return rebind(func, model_derivatives=derivatives)


def bind_rk4(derivatives):
    """:func:`rk4_advance` bound to ``derivatives`` (:func:`bind_to_model`).

    Parameters
    ----------
    derivatives : callable
        ``derivatives(k, aux, x, u, out)``, writing dx/dt into ``out``.

    Returns
    -------
    callable
        ``rk4_advance(k, aux, x, u, h, n, out)`` bound to ``derivatives``.
    """
    return bind_to_model(rk4_advance, derivatives)


def rk4_advance(k, aux, x, u, h: float, n: int, out) -> None:
    """Advance ``x`` by ``n`` RK4 steps of ``h/n`` with ``u`` held; result into ``out``.

    ``x`` is not modified.  The model is the global ``model_derivatives(k, aux, x, u, dx)``,
    bound per model (:func:`bind_rk4`, or :func:`hsv_components.jit.compile_kernel` with a
    binding), so that one source serves every model, compiled or not.

    Parameters
    ----------
    k, aux : object
        The model's constants, passed through to the derivative function.
    x : numpy.ndarray or list of float
        State at the start (not modified).
    u : numpy.ndarray or list of float
        Input, held over the interval.
    h : float
        Interval [s].
    n : int
        Number of equal steps, >= 1.
    out : numpy.ndarray or list of float
        Output: the state after ``h``.
    """
    f = model_derivatives
    m = len(x)
    dt = h / n
    y = x.copy()
    k1 = x.copy()
    k2 = x.copy()
    k3 = x.copy()
    k4 = x.copy()
    tmp = x.copy()
    for _ in range(n):
        f(k, aux, y, u, k1)
        for i in range(m):
            tmp[i] = y[i] + 0.5 * dt * k1[i]
        f(k, aux, tmp, u, k2)
        for i in range(m):
            tmp[i] = y[i] + 0.5 * dt * k2[i]
        f(k, aux, tmp, u, k3)
        for i in range(m):
            tmp[i] = y[i] + dt * k3[i]
        f(k, aux, tmp, u, k4)
        for i in range(m):
            y[i] += dt * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]) / 6.0
    for i in range(m):
        out[i] = y[i]


# ---------------------------------------------------------------------------------------
# Embedded Runge--Kutta pairs with error control: one stepping routine, several tableaus
# ---------------------------------------------------------------------------------------
class EmbeddedPair(NamedTuple):
    """An explicit embedded Runge--Kutta pair whose last stage is the first of the next step
    (FSAL: the last row of ``a`` is the propagated solution's weights ``b``).

    ``a`` is the (stages x stages) coefficient matrix, flattened row by row (strictly lower
    triangular; the nodes are its row sums); ``e`` is ``b - b^`` (propagated minus embedded
    weights), the error estimate of a step being ``h sum e_j k_j``; ``source`` the publication;
    ``function`` the stepping function of this module that integrates with the pair (each pair
    has its own unrolled stage code, built from the same module constants as this record; the
    step-size controller is shared).
    """

    key: str
    name: str
    stages: int
    order: int
    embedded_order: int
    a: tuple
    e: tuple
    source: str
    function: str

    @property
    def b(self) -> tuple:
        """The propagated solution's weights (the last row of ``a``)."""
        s = self.stages
        return self.a[(s - 1) * s:]

    @property
    def c(self) -> tuple:
        """The nodes (row sums of ``a``)."""
        s = self.stages
        return tuple(math.fsum(self.a[i * s:(i + 1) * s]) for i in range(s))


def _pair(key: str, name: str, order: int, embedded_order: int, rows, e, source: str,
          function: str) -> EmbeddedPair:
    """An :class:`EmbeddedPair` from the rows 2..s of its tableau (row i: a_i1..a_i,i-1)."""
    s = len(rows) + 1
    a = [0.0] * (s * s)
    for i, row in enumerate(rows, start=1):
        if len(row) != i:
            raise ValueError(f"{key}: row {i + 1} of a has {len(row)} entries, {i} expected")
        a[i * s:i * s + i] = [float(v) for v in row]
    e = tuple(float(v) for v in e)
    if len(e) != s:
        raise ValueError(f"{key}: {len(e)} error weights for {s} stages")
    if abs(math.fsum(a[(s - 1) * s:]) - 1.0) > 1e-14 or abs(math.fsum(e)) > 1e-14:
        raise ValueError(f"{key}: the last row of a (b) must sum to 1 and e to 0 (FSAL pair)")
    return EmbeddedPair(key, name, s, order, embedded_order, tuple(a), e, source, function)


# Dormand--Prince 5(4): J. R. Dormand, P. J. Prince, "A family of embedded Runge-Kutta
# formulae", J. Comput. Appl. Math. 6(1):19-26, 1980 (the coefficients are its rationals).
_DP_A21 = 1.0 / 5.0
_DP_A31, _DP_A32 = 3.0 / 40.0, 9.0 / 40.0
_DP_A41, _DP_A42, _DP_A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_DP_A51, _DP_A52, _DP_A53, _DP_A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_DP_A61, _DP_A62, _DP_A63, _DP_A64, _DP_A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0,
                                               49.0 / 176.0, -5103.0 / 18656.0)
_DP_B1, _DP_B3, _DP_B4, _DP_B5, _DP_B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
# b - b^ (5th minus embedded 4th order weights)
_DP_E1, _DP_E3, _DP_E4, _DP_E5, _DP_E6, _DP_E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0,
                                                  -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0)

# Tsitouras 5(4): Ch. Tsitouras, "Runge-Kutta pairs of order 5(4) satisfying only the first
# column simplifying assumption", Comput. Math. Appl. 62(2):770-775, 2011, Table 1 (nodes
# c2 = 0.161, c3 = 0.327, c4 = 0.9, c5 = 0.9800255409045097, c6 = c7 = 1; the nodes are the
# row sums).  The decimals are the paper's; both solutions' order conditions hold to rounding
# (tests/hsv_components/test_rk_pairs.py, which also derives the error weights from the
# tableau and b^_7 = 1/66 and finds the published ones to 5e-14).
_TS_A21 = 0.161
_TS_A31, _TS_A32 = -0.008480655492356989, 0.335480655492357
_TS_A41, _TS_A42, _TS_A43 = 2.897153057105493, -6.359448489975075, 4.3622954328695815
_TS_A51, _TS_A52, _TS_A53, _TS_A54 = (5.325864828439257, -11.748883564062828, 7.4955393428898365,
                                      -0.09249506636175525)
_TS_A61, _TS_A62, _TS_A63, _TS_A64, _TS_A65 = (5.86145544294642, -12.92096931784711, 8.159367898576159,
                                               -0.071584973281401, -0.028269050394068383)
_TS_B1, _TS_B2, _TS_B3, _TS_B4, _TS_B5, _TS_B6 = (0.09646076681806523, 0.01, 0.4798896504144996,
                                                  1.379008574103742, -3.290069515436081, 2.324710524099774)
_TS_E1, _TS_E2, _TS_E3, _TS_E4, _TS_E5, _TS_E6, _TS_E7 = (0.001780011052226, 0.000816434459657,
                                                          -0.007880878010262, 0.144711007173263,
                                                          -0.582357165452555, 0.458082105929187, -1.0 / 66.0)

#: Dormand--Prince 5(4) (:func:`dopri54_advance`), its tableau for tests and documentation
DOPRI54 = _pair(
    "dopri54", "Dormand-Prince 5(4)", 5, 4,
    [[_DP_A21], [_DP_A31, _DP_A32], [_DP_A41, _DP_A42, _DP_A43], [_DP_A51, _DP_A52, _DP_A53, _DP_A54],
     [_DP_A61, _DP_A62, _DP_A63, _DP_A64, _DP_A65], [_DP_B1, 0.0, _DP_B3, _DP_B4, _DP_B5, _DP_B6]],
    [_DP_E1, 0.0, _DP_E3, _DP_E4, _DP_E5, _DP_E6, _DP_E7],
    "J. R. Dormand, P. J. Prince, J. Comput. Appl. Math. 6(1), 1980", "dopri54_advance")
#: Tsitouras 5(4) (:func:`tsit54_advance`)
TSIT54 = _pair(
    "tsit54", "Tsitouras 5(4)", 5, 4,
    [[_TS_A21], [_TS_A31, _TS_A32], [_TS_A41, _TS_A42, _TS_A43], [_TS_A51, _TS_A52, _TS_A53, _TS_A54],
     [_TS_A61, _TS_A62, _TS_A63, _TS_A64, _TS_A65], [_TS_B1, _TS_B2, _TS_B3, _TS_B4, _TS_B5, _TS_B6]],
    [_TS_E1, _TS_E2, _TS_E3, _TS_E4, _TS_E5, _TS_E6, _TS_E7],
    "Ch. Tsitouras, Comput. Math. Appl. 62(2), 2011", "tsit54_advance")

#: the pairs by key
PAIRS: dict[str, EmbeddedPair] = {p.key: p for p in (DOPRI54, TSIT54)}
#: the plants' and the reference's default pair (chosen by benchmarks/bench_integrators.py;
#: figures in docs/truth_model.md)
DEFAULT_PAIR = "dopri54"


def embedded_pair(key: str) -> EmbeddedPair:
    """The pair called ``key`` (:data:`PAIRS`); a ValueError naming the allowed keys otherwise.

    Parameters
    ----------
    key : str
        A key of :data:`PAIRS` (``"dopri54"`` or ``"tsit54"``).

    Returns
    -------
    EmbeddedPair
        The pair.

    Raises
    ------
    ValueError
        For an unknown key.
    """
    try:
        return PAIRS[key]
    except (KeyError, TypeError):
        raise ValueError(f"integrator pair {key!r} is not known; allowed: {', '.join(PAIRS)}") from None


#: the state's typical magnitudes (V, alpha, Q, h, theta, eta_i, eta_i_dot in SI; the truth
#: model and the CDM share the layout): the absolute tolerance is rtol times these
ADAPTIVE_STATE_SCALE = (1000.0, 0.01, 0.01, 1000.0, 0.01, 0.01, 0.1, 0.01, 0.1, 0.01, 0.1)
#: largest step of the error-controlled integrator [s]
ADAPTIVE_H_MAX_S = 0.05


@functools.lru_cache(maxsize=16)
def adaptive_atol(rtol: float) -> np.ndarray:
    """The absolute tolerance of the error-controlled integrator at ``rtol``: rtol x
    :data:`ADAPTIVE_STATE_SCALE` (read-only, computed once per tolerance: a step's hot path).

    Parameters
    ----------
    rtol : float
        Relative tolerance [-].

    Returns
    -------
    numpy.ndarray
        Read-only absolute tolerance per state, shape (11,), in the state's units.
    """
    atol = rtol * np.array(ADAPTIVE_STATE_SCALE)
    atol.flags.writeable = False
    return atol


#: step-size controller: safety factor, and the bounds of the change per step
STEP_SAFETY, STEP_FACTOR_MIN, STEP_FACTOR_MAX = 0.9, 0.2, 5.0
#: the PI step-size controller's memory exponent (Hairer, Norsett, Wanner, "Solving Ordinary
#: Differential Equations I", Springer, 2nd ed., Sec. II.4, the stabilized controller of their
#: DOPRI5 code): h_new = h * safety * err^-(1/5 - 0.75 beta) * err_previous^beta for the 5(4)
#: pairs (1/5: one over the embedded order plus one)
PI_BETA = 0.04
PI_ALPHA = 0.2 - 0.75 * PI_BETA
#: more steps than this within one call is an error (a model the tolerance cannot follow)
MAX_STEPS = 200_000


def step_factor_accepted(err: float, err_previous: float, rejected_last: bool) -> float:
    """The step-size factor after an accepted step of error ``err`` (the PI controller, within
    [:data:`STEP_FACTOR_MIN`, :data:`STEP_FACTOR_MAX`], no growth right after a rejection).

    Parameters
    ----------
    err : float
        Error norm of the accepted step (<= 1).
    err_previous : float
        Error norm of the previous accepted step.
    rejected_last : bool
        Whether the step before was rejected.

    Returns
    -------
    float
        The factor on the step size.
    """
    factor = STEP_FACTOR_MAX if err == 0.0 else STEP_SAFETY * err ** -PI_ALPHA * err_previous ** PI_BETA
    if factor > STEP_FACTOR_MAX:
        factor = STEP_FACTOR_MAX
    if factor < STEP_FACTOR_MIN:
        factor = STEP_FACTOR_MIN
    if rejected_last and factor > 1.0:
        factor = 1.0
    return factor


def step_factor_rejected(err: float) -> float:
    """The step-size factor after a rejected step: ``0.9 err^-1/5`` within [0.2, 1] (0.2 for a
    step whose error is not a number).

    Parameters
    ----------
    err : float
        Error norm of the rejected step (> 1 or NaN).

    Returns
    -------
    float
        The factor on the step size, in [0.2, 1].
    """
    factor = STEP_SAFETY * err ** -0.2 if err == err else STEP_FACTOR_MIN
    if factor < STEP_FACTOR_MIN:
        factor = STEP_FACTOR_MIN
    if factor > 1.0:
        factor = 1.0
    return factor


def dopri54_advance(k, aux, x, u, h: float, rtol: float, atol, h_try: float, h_max: float,
                    out, stats) -> float:
    """Advance ``x`` over ``h`` with ``u`` held by Dormand--Prince 5(4) steps under error
    control; the result into ``out``; returns the step size to try next (the controller's
    memory, to pass back as ``h_try`` of the next call).

    The error of a step is the RMS over the components of ``e_i / (atol_i + rtol max(|x_i|,
    |x5_i|))``; a step is accepted when it is <= 1, and the next step is the current one times
    :func:`step_factor_accepted` (the PI controller) or :func:`step_factor_rejected`, at most
    ``h_max``.  The last step is cut to land exactly on ``h``.  A step whose stages are not
    finite (a trial step into a region where the model is undefined) is rejected like a too
    large one.  ``h_try <= 0`` starts from ``min(h, h_max)`` / 10.  ``stats`` (3 floats)
    accumulates the accepted steps, the rejected ones and the derivative evaluations.  The model
    is the global ``model_derivatives``, bound per model (:func:`bind_dopri54`, or
    :func:`hsv_components.jit.compile_kernel` with a binding).

    Parameters
    ----------
    k, aux : object
        The model's constants, passed through to the derivative function.
    x : numpy.ndarray or list of float
        State at the start (not modified).
    u : numpy.ndarray or list of float
        Input, held over the interval.
    h : float
        Interval [s], > 0.
    rtol : float
        Relative tolerance.
    atol : sequence of float
        Absolute tolerance per state component (:func:`adaptive_atol`).
    h_try : float
        First step to try [s] (<= 0: ``min(h, h_max)`` / 10).
    h_max : float
        Largest step [s].
    out : numpy.ndarray or list of float
        Output: the state after ``h``.
    stats : numpy.ndarray or list of float
        Three counters, incremented: accepted steps, rejected steps, derivative evaluations.

    Returns
    -------
    float
        The step size to try next [s].

    Raises
    ------
    ValueError
        After :data:`MAX_STEPS` steps, or when the step falls below 1e-12 of ``h``.
    """
    f = model_derivatives
    m = len(x)
    y = x.copy()
    y5 = x.copy()
    k1 = x.copy()
    k2 = x.copy()
    k3 = x.copy()
    k4 = x.copy()
    k5 = x.copy()
    k6 = x.copy()
    k7 = x.copy()
    tmp = x.copy()
    dt = h_try if h_try > 0.0 else min(h, h_max) * 0.1
    if dt > h_max:
        dt = h_max
    t = 0.0
    f(k, aux, y, u, k1)
    stats[2] += 1.0
    steps = 0
    rejected_last = False
    err_previous = 1e-4  # the PI controller's memory of the last accepted error
    while t < h:
        last = t + dt >= h * (1.0 - 1e-12)
        step = h - t if last else dt
        for i in range(m):
            tmp[i] = y[i] + step * _DP_A21 * k1[i]
        f(k, aux, tmp, u, k2)
        for i in range(m):
            tmp[i] = y[i] + step * (_DP_A31 * k1[i] + _DP_A32 * k2[i])
        f(k, aux, tmp, u, k3)
        for i in range(m):
            tmp[i] = y[i] + step * (_DP_A41 * k1[i] + _DP_A42 * k2[i] + _DP_A43 * k3[i])
        f(k, aux, tmp, u, k4)
        for i in range(m):
            tmp[i] = y[i] + step * (_DP_A51 * k1[i] + _DP_A52 * k2[i] + _DP_A53 * k3[i] + _DP_A54 * k4[i])
        f(k, aux, tmp, u, k5)
        for i in range(m):
            tmp[i] = y[i] + step * (_DP_A61 * k1[i] + _DP_A62 * k2[i] + _DP_A63 * k3[i] + _DP_A64 * k4[i]
                                    + _DP_A65 * k5[i])
        f(k, aux, tmp, u, k6)
        for i in range(m):
            y5[i] = y[i] + step * (_DP_B1 * k1[i] + _DP_B3 * k3[i] + _DP_B4 * k4[i] + _DP_B5 * k5[i]
                                   + _DP_B6 * k6[i])
        f(k, aux, y5, u, k7)
        stats[2] += 6.0
        acc = 0.0
        for i in range(m):
            e = step * (_DP_E1 * k1[i] + _DP_E3 * k3[i] + _DP_E4 * k4[i] + _DP_E5 * k5[i] + _DP_E6 * k6[i]
                        + _DP_E7 * k7[i])
            scale = atol[i] + rtol * max(abs(y[i]), abs(y5[i]))
            acc += (e / scale) * (e / scale)
        err = math.sqrt(acc / m)
        steps += 1
        if steps > MAX_STEPS:
            raise ValueError("dopri54_advance: more steps than MAX_STEPS in one call")
        if err <= 1.0:  # accept (NaN compares False: rejected)
            t = h if last else t + step
            for i in range(m):
                y[i] = y5[i]
                k1[i] = k7[i]  # first stage of the next step (FSAL)
            stats[0] += 1.0
            factor = step_factor_accepted(err, err_previous, rejected_last)
            err_previous = err if err > 1e-4 else 1e-4
            rejected_last = False
            dt = step * factor if not last or step >= dt else dt  # a cut last step keeps the memory
        else:
            stats[1] += 1.0
            dt = step * step_factor_rejected(err)
            rejected_last = True
            if dt < 1e-12 * h:
                raise ValueError("dopri54_advance: the step fell below 1e-12 of the interval")
        if dt > h_max:
            dt = h_max
    for i in range(m):
        out[i] = y[i]
    return dt


def tsit54_advance(k, aux, x, u, h: float, rtol: float, atol, h_try: float, h_max: float,
                   out, stats) -> float:
    """:func:`dopri54_advance` with the Tsitouras 5(4) pair (same arguments, controller, error
    norm, landing and FSAL reuse; only the tableau differs).

    Parameters
    ----------
    k, aux : object
        The model's constants, passed through to the derivative function.
    x : numpy.ndarray or list of float
        State at the start (not modified).
    u : numpy.ndarray or list of float
        Input, held over the interval.
    h : float
        Interval [s], > 0.
    rtol : float
        Relative tolerance.
    atol : sequence of float
        Absolute tolerance per state component (:func:`adaptive_atol`).
    h_try : float
        First step to try [s] (<= 0: ``min(h, h_max)`` / 10).
    h_max : float
        Largest step [s].
    out : numpy.ndarray or list of float
        Output: the state after ``h``.
    stats : numpy.ndarray or list of float
        Three counters, incremented: accepted steps, rejected steps, derivative evaluations.

    Returns
    -------
    float
        The step size to try next [s].

    Raises
    ------
    ValueError
        After :data:`MAX_STEPS` steps, or when the step falls below 1e-12 of ``h``.
    """
    f = model_derivatives
    m = len(x)
    y = x.copy()
    y5 = x.copy()
    k1 = x.copy()
    k2 = x.copy()
    k3 = x.copy()
    k4 = x.copy()
    k5 = x.copy()
    k6 = x.copy()
    k7 = x.copy()
    tmp = x.copy()
    dt = h_try if h_try > 0.0 else min(h, h_max) * 0.1
    if dt > h_max:
        dt = h_max
    t = 0.0
    f(k, aux, y, u, k1)
    stats[2] += 1.0
    steps = 0
    rejected_last = False
    err_previous = 1e-4
    while t < h:
        last = t + dt >= h * (1.0 - 1e-12)
        step = h - t if last else dt
        for i in range(m):
            tmp[i] = y[i] + step * _TS_A21 * k1[i]
        f(k, aux, tmp, u, k2)
        for i in range(m):
            tmp[i] = y[i] + step * (_TS_A31 * k1[i] + _TS_A32 * k2[i])
        f(k, aux, tmp, u, k3)
        for i in range(m):
            tmp[i] = y[i] + step * (_TS_A41 * k1[i] + _TS_A42 * k2[i] + _TS_A43 * k3[i])
        f(k, aux, tmp, u, k4)
        for i in range(m):
            tmp[i] = y[i] + step * (_TS_A51 * k1[i] + _TS_A52 * k2[i] + _TS_A53 * k3[i] + _TS_A54 * k4[i])
        f(k, aux, tmp, u, k5)
        for i in range(m):
            tmp[i] = y[i] + step * (_TS_A61 * k1[i] + _TS_A62 * k2[i] + _TS_A63 * k3[i] + _TS_A64 * k4[i]
                                    + _TS_A65 * k5[i])
        f(k, aux, tmp, u, k6)
        for i in range(m):
            y5[i] = y[i] + step * (_TS_B1 * k1[i] + _TS_B2 * k2[i] + _TS_B3 * k3[i] + _TS_B4 * k4[i]
                                   + _TS_B5 * k5[i] + _TS_B6 * k6[i])
        f(k, aux, y5, u, k7)
        stats[2] += 6.0
        acc = 0.0
        for i in range(m):
            e = step * (_TS_E1 * k1[i] + _TS_E2 * k2[i] + _TS_E3 * k3[i] + _TS_E4 * k4[i] + _TS_E5 * k5[i]
                        + _TS_E6 * k6[i] + _TS_E7 * k7[i])
            scale = atol[i] + rtol * max(abs(y[i]), abs(y5[i]))
            acc += (e / scale) * (e / scale)
        err = math.sqrt(acc / m)
        steps += 1
        if steps > MAX_STEPS:
            raise ValueError("tsit54_advance: more steps than MAX_STEPS in one call")
        if err <= 1.0:
            t = h if last else t + step
            for i in range(m):
                y[i] = y5[i]
                k1[i] = k7[i]
            stats[0] += 1.0
            factor = step_factor_accepted(err, err_previous, rejected_last)
            err_previous = err if err > 1e-4 else 1e-4
            rejected_last = False
            dt = step * factor if not last or step >= dt else dt
        else:
            stats[1] += 1.0
            dt = step * step_factor_rejected(err)
            rejected_last = True
            if dt < 1e-12 * h:
                raise ValueError("tsit54_advance: the step fell below 1e-12 of the interval")
        if dt > h_max:
            dt = h_max
    for i in range(m):
        out[i] = y[i]
    return dt


def hold_error(k, aux, x, u0, u1, h: float, out) -> None:
    """The local error of holding ``u0`` over a step of ``h`` that ends at ``x``, when the input
    should have moved linearly to ``u1``; into ``out``.

    For the linearization x' = A x + B u over the step, the error of the hold is
    int_0^h e^(A (h - s)) B (u1 - u0) s / h ds = (h / 2) df + (h^2 / 6) A df + O(h^3 df),
    df = f(x, u1) - f(x, u0), with A df a difference of f along d1 = (h / 2) df itself:

        out = d1 + (h / 3) [f(x + d1, u0) - f(x, u0)]

    (three derivative evaluations; the plant FMUs' ``coupling_error_<output>``, derived in
    ``fmus/hsv_fmu_support/plant.py``).  The model is the global ``model_derivatives``, bound
    per model like :func:`rk4_advance`.

    Parameters
    ----------
    k, aux : object
        The model's constants, passed through to the derivative function.
    x : numpy.ndarray or list of float
        The state at the end of the step (not modified).
    u0, u1 : numpy.ndarray or list of float
        The input held over the step and the input at its end.
    h : float
        The step [s].
    out : numpy.ndarray or list of float
        Output: the error, per state.
    """
    f = model_derivatives
    m = len(x)
    f0 = x.copy()
    f1 = x.copy()
    y = x.copy()
    f(k, aux, x, u0, f0)
    f(k, aux, x, u1, f1)
    half = 0.5 * h
    for i in range(m):
        out[i] = half * (f1[i] - f0[i])
        y[i] = x[i] + out[i]
    f(k, aux, y, u0, f1)
    third = h / 3.0
    for i in range(m):
        out[i] = out[i] + third * (f1[i] - f0[i])


#: the functions of :data:`PAIRS` by key (what :func:`bind_pair` and the kernels bind)
PAIR_FUNCTIONS = {"dopri54": dopri54_advance, "tsit54": tsit54_advance}
#: every error-controlled stepping function and the controller functions they call: what a
#: model kernel compiles (:func:`hsv_components.jit.compile_kernel`)
KERNEL_FUNCTIONS = (step_factor_accepted, step_factor_rejected, dopri54_advance, tsit54_advance, hold_error)


def bind_pair(derivatives, pair: str = DEFAULT_PAIR):
    """The stepping function of ``pair`` (:data:`PAIRS`) calling ``derivatives(k, aux, x, u,
    out)`` (plain Python).

    Parameters
    ----------
    derivatives : callable
        ``derivatives(k, aux, x, u, out)``, writing dx/dt into ``out``.
    pair : str, optional
        A key of :data:`PAIRS`.

    Returns
    -------
    callable
        The pair's stepping function (the signature of :func:`dopri54_advance`) bound to
        ``derivatives``.

    Raises
    ------
    ValueError
        For an unknown pair.
    """
    return bind_to_model(PAIR_FUNCTIONS[embedded_pair(pair).key], derivatives)


def bind_dopri54(derivatives):
    """:func:`dopri54_advance` calling ``derivatives(k, aux, x, u, out)`` (plain Python).

    Parameters
    ----------
    derivatives : callable
        ``derivatives(k, aux, x, u, out)``, writing dx/dt into ``out``.

    Returns
    -------
    callable
        :func:`dopri54_advance` bound to ``derivatives``.
    """
    return bind_pair(derivatives, "dopri54")
