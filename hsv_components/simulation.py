"""Integration helpers shared by the analyses that run a model to a stop (no physics here).

:func:`integrate_with_stops` is ``solve_ivp`` with terminal events whose trajectory survives an
exception raised by a trial stage: the accepted steps are recorded by a passive event.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .errors import OutOfDomainError


class RunStopped(Exception):
    """Raised inside a right-hand side to end a run; carries the stop reason."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason
        self.message = message


def integrate_with_stops(fun, t_end, y0, events, names, *, method, rtol, atol, max_step):
    """solve_ivp with terminal events; a domain error inside a step ends the run cleanly.

    The accepted steps are recorded by a passive event function (solve_ivp evaluates every
    event at t0 and after each accepted step), so when a right-hand-side evaluation of a trial
    step raises (:class:`OutOfDomainError` or :class:`RunStopped`) the trajectory up to the
    last accepted step is kept.  Returns (t, y (n, m), reason, message).

    Parameters
    ----------
    fun : callable
        Right-hand side ``fun(t, y)``.
    t_end : float
        End time [s] (the run starts at 0).
    y0 : array_like
        Initial state, shape (m,).
    events : list of callable
        Terminal event functions of :func:`scipy.integrate.solve_ivp`.
    names : list of tuple of str
        ``(reason, message)`` of each event, in the same order.
    method : str
        The solve_ivp method.
    rtol : float
        Relative tolerance.
    atol : float or array_like
        Absolute tolerance.
    max_step : float
        Largest step [s].

    Returns
    -------
    t : numpy.ndarray
        Times [s], shape (n,).
    y : numpy.ndarray
        States, shape (n, m).
    reason : str
        ``"completed"``, an event's reason, ``"out_of_domain"``, ``"solver_failed"`` or the
        reason of a :class:`RunStopped`.
    message : str
        What happened, for the user.
    """
    rec_t: list[float] = []
    rec_y: list[np.ndarray] = []

    def recorder(t, y):
        rec_t.append(float(t))
        rec_y.append(np.array(y, dtype=float))
        return 1.0

    try:
        sol = solve_ivp(fun, (0.0, t_end), y0, method=method, rtol=rtol, atol=atol,
                        max_step=max_step, events=[*events, recorder])
    except RunStopped as exc:
        return np.array(rec_t), np.array(rec_y), exc.reason, exc.message
    except OutOfDomainError as exc:
        return (np.array(rec_t), np.array(rec_y), "out_of_domain",
                f"{type(exc).__name__}: {exc} (in a trial step after t={rec_t[-1]:.6g} s)")
    if sol.status == 1:
        for i, te in enumerate(sol.t_events[:-1]):
            if len(te):
                reason, message = names[i]
                return sol.t, sol.y.T, reason, f"{message} at t={te[0]:.6g} s"
    if sol.status < 0:
        return sol.t, sol.y.T, "solver_failed", sol.message
    return sol.t, sol.y.T, "completed", f"reached t={t_end:.6g} s"
