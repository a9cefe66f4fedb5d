"""Fixed-step integration of a model between communication points (no physics here).

:func:`rk4_advance` takes ``n`` classical Runge--Kutta steps of size ``h/n`` with the input
held (the zero-order hold of a co-simulation step) and lands exactly on ``t + h``.  The
derivative ``f(k, aux, x, u, out)`` writes into ``out``; ``k`` and ``aux`` are the model's
constant arrays (the kernel form of :mod:`hsv_components.truth_model` and
:mod:`hsv_components.cdm`).  Compiled together with the model kernel when numba is there.

Step-size rule (:func:`substeps`): h/n <= ``h_max_s``.  RK4's amplification factor for a
lightly damped mode of frequency w has a phase error ~ (w h)^5/120 and an amplitude error
~ (w h)^6/144 per step; the third bending mode (109.1 rad/s) at the default 2.5 ms has
w h = 0.27, i.e. 1.2e-5 rad phase and 3e-6 relative amplitude per step, far below what the
co-simulation coupling contributes; the stability limit w h < 2.8 is never approached.
"""
from __future__ import annotations

import functools
import math

import numpy as np

#: default largest internal step [s]
DEFAULT_H_MAX_S = 2.5e-3


def substeps(h: float, h_max_s: float = DEFAULT_H_MAX_S) -> int:
    """Number of equal RK4 steps so that each is at most ``h_max_s`` (at least 1)."""
    n = int(math.ceil(h / h_max_s - 1e-9))
    return n if n > 1 else 1


def model_derivatives(k, aux, x, u, out) -> None:  # pragma: no cover - always rebound
    """Placeholder: :func:`rk4_advance` is used through :func:`bind_rk4`, which binds this name."""
    raise NotImplementedError("rk4_advance must be bound to a model with bind_rk4()")


def bind_rk4(derivatives):
    """:func:`rk4_advance` calling ``derivatives(k, aux, x, u, out)`` (plain Python)."""
    from .jit import rebind
    return rebind(rk4_advance, model_derivatives=derivatives)


def rk4_advance(k, aux, x, u, h: float, n: int, out) -> None:
    """Advance ``x`` by ``n`` RK4 steps of ``h/n`` with ``u`` held; result into ``out``.

    ``x`` is not modified.  The model is the global ``model_derivatives(k, aux, x, u, dx)``,
    bound per model (:func:`bind_rk4`, or :func:`hsv_components.jit.compile_kernel` with a
    binding), so that one source serves every model, compiled or not.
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
# Embedded Runge--Kutta pair with error control: Dormand--Prince 5(4)
# (J. R. Dormand, P. J. Prince, "A family of embedded Runge-Kutta formulae", J. Comput. Appl.
# Math. 6(1), 1980): 7 stages, the last one the first of the next step (FSAL), the 5th-order
# solution propagated, the difference to the embedded 4th-order one as the error estimate.
_DP_A21 = 1.0 / 5.0
_DP_A31, _DP_A32 = 3.0 / 40.0, 9.0 / 40.0
_DP_A41, _DP_A42, _DP_A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_DP_A51, _DP_A52, _DP_A53, _DP_A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_DP_A61, _DP_A62, _DP_A63, _DP_A64, _DP_A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0,
                                               49.0 / 176.0, -5103.0 / 18656.0)
_DP_B1, _DP_B3, _DP_B4, _DP_B5, _DP_B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
# b - b* (5th minus embedded 4th order weights)
_DP_E1, _DP_E3, _DP_E4, _DP_E5, _DP_E6, _DP_E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0,
                                                  -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0)
#: the state's typical magnitudes (V, alpha, Q, h, theta, eta_i, eta_i_dot in SI; the truth
#: model and the CDM share the layout): the absolute tolerance is rtol times these
ADAPTIVE_STATE_SCALE = (1000.0, 0.01, 0.01, 1000.0, 0.01, 0.01, 0.1, 0.01, 0.1, 0.01, 0.1)
#: largest step of the error-controlled integrator [s]
ADAPTIVE_H_MAX_S = 0.05


@functools.lru_cache(maxsize=16)
def adaptive_atol(rtol: float) -> np.ndarray:
    """The absolute tolerance of the error-controlled integrator at ``rtol``: rtol x
    :data:`ADAPTIVE_STATE_SCALE` (read-only, computed once per tolerance: a step's hot path)."""
    atol = rtol * np.array(ADAPTIVE_STATE_SCALE)
    atol.flags.writeable = False
    return atol
#: step-size controller: safety factor, and the bounds of the change per step
DP_SAFETY, DP_FACTOR_MIN, DP_FACTOR_MAX = 0.9, 0.2, 5.0
#: the PI step-size controller's exponents (Hairer, Norsett, Wanner, "Solving Ordinary
#: Differential Equations I", Sec. II.4, the stabilized controller of their DOPRI5 code):
#: h_new = h * safety * err^-(0.2 - 0.75 beta) * err_previous^beta
DP_BETA = 0.04
DP_ALPHA = 0.2 - 0.75 * DP_BETA
#: more steps than this within one call is an error (a model the tolerance cannot follow)
DP_MAX_STEPS = 200_000


def dopri54_advance(k, aux, x, u, h: float, rtol: float, atol, h_try: float, h_max: float,
                    out, stats) -> float:
    """Advance ``x`` over ``h`` with ``u`` held by Dormand--Prince 5(4) steps under error
    control; the result into ``out``; returns the step size to try next (the controller's
    memory, to pass back as ``h_try`` of the next call).

    The error of a step is the RMS over the components of ``e_i / (atol_i + rtol max(|x_i|,
    |x5_i|))``; a step is accepted when it is <= 1, and the next step is the current one times
    ``0.9 err^-(0.2 - 0.75 beta) err_prev^beta`` (the PI controller, :data:`DP_BETA`) within
    [0.2, 5] (no growth right after a rejection; ``0.9 err^-0.2`` after one), at most ``h_max``.
    The last step is cut to land exactly on ``h``.  A step whose stages are not finite (a
    trial step into a region where the model is undefined) is rejected like a too large one.
    ``h_try <= 0`` starts from ``min(h, h_max)`` / 10.  ``stats`` (3 floats) accumulates the
    accepted steps, the rejected ones and the derivative evaluations.

    Raises
    ------
    ValueError
        After :data:`DP_MAX_STEPS` steps, or when the step falls below 1e-12 of ``h``.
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
        if steps > DP_MAX_STEPS:
            raise ValueError("dopri54_advance: more steps than DP_MAX_STEPS in one call")
        if err <= 1.0:  # accept (NaN compares False: rejected)
            t = h if last else t + step
            for i in range(m):
                y[i] = y5[i]
                k1[i] = k7[i]  # first stage of the next step (FSAL)
            stats[0] += 1.0
            factor = DP_FACTOR_MAX if err == 0.0 else DP_SAFETY * err ** -DP_ALPHA * err_previous ** DP_BETA
            err_previous = err if err > 1e-4 else 1e-4
            if factor > DP_FACTOR_MAX:
                factor = DP_FACTOR_MAX
            if factor < DP_FACTOR_MIN:
                factor = DP_FACTOR_MIN
            if rejected_last and factor > 1.0:
                factor = 1.0
            rejected_last = False
            dt = step * factor if not last or step >= dt else dt  # a cut last step keeps the memory
        else:
            stats[1] += 1.0
            factor = DP_SAFETY * err ** -0.2 if err == err else DP_FACTOR_MIN
            if factor < DP_FACTOR_MIN:
                factor = DP_FACTOR_MIN
            if factor > 1.0:
                factor = 1.0
            dt = step * factor
            rejected_last = True
            if dt < 1e-12 * h:
                raise ValueError("dopri54_advance: the step fell below 1e-12 of the interval")
        if dt > h_max:
            dt = h_max
    for i in range(m):
        out[i] = y[i]
    return dt


def bind_dopri54(derivatives):
    """:func:`dopri54_advance` calling ``derivatives(k, aux, x, u, out)`` (plain Python)."""
    from .jit import rebind
    return rebind(dopri54_advance, model_derivatives=derivatives)
