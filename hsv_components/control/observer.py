r"""Disturbance observer: the design model's mismatch on M_dot, gamma_dot and Q_dot, online.

Beyond the thesis.  The IMC law (:mod:`hsv_components.control.imc`) inverts the control
design model (CDM), a curve fit to the truth model.  Where the fit is off, the error dynamics
it imposes (4.43, 4.44, 4.72, 4.76) hold on the CDM and not on the vehicle: at the truth
model's Table 4.2 trim the law's references sit 0.215 deg (alpha) and 0.199 deg/s (Q) away from
the state, and with the throttle saturated the CDM's gamma_dot is off by the plume's lift,
which the thesis's lift fit has no phi term for (measured: the truth model's lift changes by
about 21 % over the throttle range).  A fit can shrink that error; it cannot remove it at
every state, dispersed vehicles included.

What.  For the three measured outputs y = (M, gamma, Q) with design-model rates
f(y, u) = (M_dot, gamma_dot, Q_dot)_CDM at the measured state and the *measured* actuator
positions u = (delta_e, phi), write the plant as ``y_dot = f(y, u) + d`` with an unknown,
slowly varying mismatch d.  The observer (a first-order nonlinear disturbance observer of the
Chen type: W.-H. Chen, D. J. Ballance, P. J. Gawthrop, J. O'Reilly, "A nonlinear disturbance
observer for robotic manipulators", IEEE Trans. Industrial Electronics 47(4), 2000)::

    xi_dot = f(y, u) + d_hat,      d_hat = L (y - xi)       (L = diag(l_M, l_gamma, l_Q) > 0)

gives ``d_hat_dot = L (d - d_hat)``: each estimate follows its mismatch through a first-order
lag of bandwidth l, with no derivative of a measurement taken.  The law then imposes its error
dynamics on ``f + d_hat`` (:meth:`ImcController.evaluate`, ``disturbance=``), so that on a
settled mismatch the manifold alpha = alpha_r, Q = Q_r is the truth model's: at rest on a
truth-model trim alpha_r equals the trim alpha and Q_r = 0 exactly.  The separation of the
estimate from the law's own error dynamics holds for a constant d; the bandwidths (default
0.5, 0.5 and 2 1/s) sit below the pitch loop (K4 = 4 1/s), the actuators (20 and 10 rad/s)
and the first bending mode (21 rad/s).

Initialisation.  ``steady`` (default) assumes the plant is at rest when the observer starts
(a trim: ``y_dot = 0``), so ``d_hat(0) = -f(y0, u0)``; ``zero`` starts from ``d_hat = 0``
(the thesis's law at the first instant, converging with the bandwidths).

Discretisation (for a co-simulation slave).  Over a communication step h the observer sees
its inputs at the two ends only; with ``w = f(y, u) + L y`` interpolated linearly between them
(first-order hold) the linear observer ``xi_dot = -L xi + w`` is integrated exactly::

    xi(h) = e xi0 + w0 (1 - e)/l + (w1 - w0) (l h - (1 - e)) / (l^2 h),   e = exp(-l h)

which is stable for any h and second-order accurate against the continuous observer that the
monolithic reference integrates.
"""
from __future__ import annotations

import math
from typing import Sequence

__all__ = ["DEFAULT_OBSERVER_BANDWIDTHS_1_S", "DisturbanceObserver", "OBSERVER_INIT_MODES",
           "observer_channel_advance"]

#: (l_M, l_gamma, l_Q) [1/s]: below the pitch loop (K4 = 4 1/s), the actuators and the bending
#: modes; the Mach and flight-path estimates are slow on purpose (their mismatch moves with the
#: flight condition, and their noise enters phi and alpha_r directly).
DEFAULT_OBSERVER_BANDWIDTHS_1_S: tuple[float, float, float] = (0.5, 0.5, 2.0)
OBSERVER_INIT_MODES = ("steady", "zero")


class DisturbanceObserver:
    """The observer of the module docstring (three decoupled channels M, gamma, Q).

    Parameters
    ----------
    bandwidths_1_s : 3 floats
        (l_M, l_gamma, l_Q) [1/s], each > 0 and finite.
    """

    def __init__(self, bandwidths_1_s: Sequence[float] = DEFAULT_OBSERVER_BANDWIDTHS_1_S):
        b = tuple(float(x) for x in bandwidths_1_s)
        if len(b) != 3 or not all(math.isfinite(x) and x > 0.0 for x in b):
            raise ValueError(f"observer bandwidths_1_s={bandwidths_1_s!r} are not allowed: need 3 "
                             "finite values > 0 [1/s] (M, gamma, Q)")
        self.bandwidths_1_s = b

    def initial_state(self, y: Sequence[float], f: Sequence[float], mode: str = "steady"
                      ) -> list[float]:
        """xi(0) for the measured outputs ``y`` and the design model's rates ``f`` there.

        Parameters
        ----------
        y : sequence of 3 float
            Measured M [-], gamma [rad], Q [rad/s].
        f : sequence of 3 float
            The design model's rates there ([1/s], [rad/s], [rad/s^2]).
        mode : str, optional
            ``"steady"`` (d_hat = -f: the estimate that holds the start steady) or ``"zero"``
            (xi = y: d_hat = 0).

        Returns
        -------
        list of float
            xi(0).

        Raises
        ------
        ValueError
            For another ``mode``.
        """
        if mode not in OBSERVER_INIT_MODES:
            raise ValueError(f"observer init mode={mode!r} is not allowed: choose one of "
                             f"{OBSERVER_INIT_MODES}")
        if mode == "zero":
            return [float(v) for v in y]
        # d_hat = L (y - xi) = -f  ->  xi = y + f / L
        return [y[i] + f[i] / self.bandwidths_1_s[i] for i in range(3)]

    def estimate(self, xi: Sequence[float], y: Sequence[float]) -> tuple[float, float, float]:
        """d_hat = L (y - xi): (d_M [1/s], d_gamma [rad/s], d_Q [rad/s^2]).

        Parameters
        ----------
        xi : sequence of 3 float
            The observer state (M [-], gamma [rad], Q [rad/s]).
        y : sequence of 3 float
            Measured M [-], gamma [rad], Q [rad/s].

        Returns
        -------
        tuple of float
            d_hat.
        """
        l1, l2, l3 = self.bandwidths_1_s
        return l1 * (y[0] - xi[0]), l2 * (y[1] - xi[1]), l3 * (y[2] - xi[2])

    def derivatives(self, xi: Sequence[float], y: Sequence[float], f: Sequence[float]
                    ) -> tuple[float, float, float]:
        """xi_dot = f(y, u) + L (y - xi) (the continuous observer).

        Parameters
        ----------
        xi : sequence of 3 float
            The observer state (M [-], gamma [rad], Q [rad/s]).
        y : sequence of 3 float
            Measured M [-], gamma [rad], Q [rad/s].
        f : sequence of 3 float
            The design model's rates ([1/s], [rad/s], [rad/s^2]).

        Returns
        -------
        tuple of float
            xi_dot.
        """
        l1, l2, l3 = self.bandwidths_1_s
        return (f[0] + l1 * (y[0] - xi[0]), f[1] + l2 * (y[1] - xi[1]),
                f[2] + l3 * (y[2] - xi[2]))

    def advance(self, xi: Sequence[float], y0: Sequence[float], f0: Sequence[float],
                y1: Sequence[float], f1: Sequence[float], h_s: float) -> list[float]:
        """xi after a step ``h_s`` with (y, f) interpolated linearly from (y0, f0) to (y1, f1)
        (exact for that input; see the module docstring).  ``h_s <= 0`` returns xi unchanged.

        Parameters
        ----------
        xi : sequence of 3 float
            The observer state (M [-], gamma [rad], Q [rad/s]).
        y0, f0 : sequence of 3 float
            Measurements and model rates at the start of the step.
        y1, f1 : sequence of 3 float
            Measurements and model rates at its end.
        h_s : float
            Step [s].

        Returns
        -------
        list of float
            xi after ``h_s``.
        """
        if not h_s > 0.0:
            return [float(v) for v in xi]
        b = self.bandwidths_1_s
        return [observer_channel_advance(b[i], xi[i], y0[i], f0[i], y1[i], f1[i], h_s)
                for i in range(3)]


def observer_channel_advance(lam: float, xi: float, y0: float, f0: float, y1: float, f1: float,
                             h_s: float) -> float:
    """One channel of :meth:`DisturbanceObserver.advance` (``h_s > 0``; bandwidth ``lam``
    [1/s]): the exact first-order-hold update of the module docstring.  Plain scalar code,
    compiled into the limit-aware controller's kernel (:mod:`hsv_components.jit`).

    Parameters
    ----------
    lam : float
        Observer bandwidth [1/s], > 0.
    xi : float
        Observer state at the start.
    y0, f0 : float
        Measurement and model rate at the start of the step.
    y1, f1 : float
        Measurement and model rate at the end of the step.
    h_s : float
        Step [s], > 0.

    Returns
    -------
    float
        The observer state after ``h_s``.
    """
    lh = lam * h_s
    one_e = -math.expm1(-lh)  # 1 - exp(-l h), accurate for small l h
    w0 = f0 + lam * y0
    w1 = f1 + lam * y1
    return (1.0 - one_e) * xi + w0 * one_e / lam + (w1 - w0) * (lh - one_e) / (lam * lh)
