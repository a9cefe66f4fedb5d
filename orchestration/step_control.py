"""Communication-step control of the co-simulation master (a pure object, no FMUs).

Master time is an integer number of ticks (:data:`TICK_S` = 1 ns, as libcosim's time points),
never an accumulated float: ``t_s = t0_s + ticks * TICK_S`` is formed only when an FMU is called.

:class:`StepController` implements the error-per-step controller of the error-controlled
masters (PyFMI's step doubling; Arnold, Clauss & Schierz, "Co-simulation with communication step
size control in an FMI compatible master algorithm"): given a weighted RMS error estimate
``err`` of the last step (1 = exactly the tolerance) it accepts the step when ``err <= 1`` and
proposes the next size

    h_new = h * clip(safety * err^(-1/(order + 1)), shrink_min, grow_max),

shrinking after a rejection (never growing), and never leaving [h_min, h_max].  The zero-order
hold of the coupling makes the co-simulation first order (``order = 1``).  Every parameter is a
named field of :class:`StepControlParams`.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from itertools import repeat
from dataclasses import dataclass

#: one master tick [s]
TICK_S = 1e-9


def to_ticks(t_s: float) -> int:
    """Seconds to ticks (rounded to the nearest tick).

    Parameters
    ----------
    t_s : float
        Time [s].

    Returns
    -------
    int
        Ticks of ``TICK_S`` (1 ns).
    """
    return int(round(t_s / TICK_S))


def to_seconds(ticks: int) -> float:
    """Ticks to seconds.

    Parameters
    ----------
    ticks : int
        Ticks of ``TICK_S`` (1 ns).

    Returns
    -------
    float
        Time [s].
    """
    return ticks * TICK_S


@dataclass(frozen=True)
class StepControlParams:
    """Step-size controller parameters (all named; see the module docstring)."""

    h_min_s: float = 1e-4
    h_max_s: float = 1.0
    h_initial_s: float = 1e-3
    rtol: float = 1e-4
    atol: float = 1e-6
    safety: float = 0.9
    grow_max: float = 2.0
    shrink_min: float = 0.2
    order: int = 1
    #: a step that would end short of the next stop point (an output row, an event, the stop
    #: time) by less than ``(stop_stretch - 1) h`` is stretched to land on it (see :func:`step_end`)
    stop_stretch: float = 1.1

    def __post_init__(self) -> None:
        problems = []
        if not (0.0 < self.h_min_s <= self.h_initial_s <= self.h_max_s and math.isfinite(self.h_max_s)):
            problems.append(f"need 0 < h_min_s <= h_initial_s <= h_max_s < inf, got h_min_s={self.h_min_s!r},"
                            f" h_initial_s={self.h_initial_s!r}, h_max_s={self.h_max_s!r}")
        if not (self.rtol >= 0.0 and self.atol >= 0.0 and self.rtol + self.atol > 0.0):
            problems.append(f"need rtol >= 0, atol >= 0 and not both 0, got rtol={self.rtol!r}, atol={self.atol!r}")
        if not (0.0 < self.safety <= 1.0):
            problems.append(f"safety={self.safety!r}: allowed (0, 1]")
        if not (self.grow_max >= 1.0):
            problems.append(f"grow_max={self.grow_max!r}: allowed >= 1")
        if not (0.0 < self.shrink_min < 1.0):
            problems.append(f"shrink_min={self.shrink_min!r}: allowed (0, 1)")
        if not (1.0 <= self.stop_stretch <= 2.0):
            problems.append(f"stop_stretch={self.stop_stretch!r}: allowed [1, 2] (1: never stretch)")
        if self.order < 1:
            problems.append(f"order={self.order!r}: allowed >= 1")
        if to_ticks(self.h_min_s) < 1:
            problems.append(f"h_min_s={self.h_min_s!r} is below one tick ({TICK_S} s)")
        if problems:
            raise ValueError("StepControlParams: " + "; ".join(problems))


class StepController:
    """Accept/reject and the next step size from an error estimate (no FMUs, unit-testable)."""

    def __init__(self, params: StepControlParams):
        self.p = params
        self.h_min_ticks = to_ticks(params.h_min_s)
        self.h_max_ticks = to_ticks(params.h_max_s)

    def clamp(self, h_ticks: int) -> int:
        """``h_ticks`` limited to [h_min, h_max] [ticks].

        Parameters
        ----------
        h_ticks : int
            A step [ticks].

        Returns
        -------
        int
            The limited step [ticks].
        """
        return max(self.h_min_ticks, min(self.h_max_ticks, int(h_ticks)))

    def propose(self, err: float, h_ticks: int) -> tuple[bool, int]:
        """(accepted, next step in ticks) after a step of ``h_ticks`` with error estimate ``err``.

        ``err`` is the weighted RMS of the local error over (atol + rtol |y|): <= 1 accepts.  A
        NaN or infinite error rejects with the strongest shrink.

        Parameters
        ----------
        err : float
            The error estimate.
        h_ticks : int
            The step just taken [ticks].

        Returns
        -------
        accepted : bool
            Whether the step is accepted.
        h_next : int
            The next step [ticks], within [h_min, h_max].
        """
        p = self.p
        if not math.isfinite(err):
            return False, self.clamp(int(h_ticks * p.shrink_min))
        accepted = err <= 1.0
        if err == 0.0:
            factor = p.grow_max
        else:
            factor = p.safety * err ** (-1.0 / (p.order + 1))
        factor = min(p.grow_max, max(p.shrink_min, factor))
        if not accepted:
            factor = min(factor, p.safety)  # a rejected step always shrinks
        return accepted, self.clamp(int(h_ticks * factor))


def weighted_rms(errors, values, rtol, atol) -> float:
    """sqrt(mean((e_i / (atol_i + rtol_i |y_i|))^2)) over the monitored signals (0 for none).

    ``rtol`` and ``atol`` are either one number for every signal or one per signal (sequences
    as long as ``errors``; per-variable tolerances of the scenario's ``[master.tolerances]``).

    Parameters
    ----------
    errors : sequence of float
        Error estimates of the monitored signals.
    values : sequence of float
        The signals' values (same length).
    rtol : float or sequence of float
        Relative tolerance(s).
    atol : float or sequence of float
        Absolute tolerance(s), in the signals' units.

    Returns
    -------
    float
        The norm (inf where a weight is 0 and the error is not).

    Raises
    ------
    ValueError
        If a tolerance sequence's length differs from that of ``errors``.
    """
    scalar_r, scalar_a = isinstance(rtol, (int, float)), isinstance(atol, (int, float))
    if not (scalar_r and scalar_a):
        m = len(errors)
        for what, tol in (("rtol", rtol), ("atol", atol)):
            if not isinstance(tol, (int, float)) and len(tol) != m:
                raise ValueError(f"weighted_rms: {m} errors but {len(tol)} {what} values")
    rt = repeat(rtol) if scalar_r else rtol
    at = repeat(atol) if scalar_a else atol
    n = 0
    acc = 0.0
    for e, y, r, a in zip(errors, values, rt, at):
        w = a + r * abs(y)
        q = e / w if w > 0.0 else (0.0 if e == 0.0 else math.inf)
        acc += q * q
        n += 1
    return math.sqrt(acc / n) if n else 0.0


def step_end(t_ticks: int, h_ticks: int, stop_ticks: int, stretch: float = 1.0,
             h_max_ticks: int | None = None) -> int:
    """The end of a step of ``h_ticks`` from ``t_ticks`` before the stop point ``stop_ticks``.

    The step is clipped to land on the stop point, and stretched to it when the stop lies
    within ``stretch * h_ticks`` (and within ``h_max_ticks``): the rule of the MATLAB ODE suite
    (``if 1.1*abs(h) >= abs(tfinal - t), h = tfinal - t``; Shampine and Reichelt, "The MATLAB ODE
    Suite", SIAM J. Sci. Comput. 18(1), 1997).  Without it a proposal just below the output
    interval (0.0988 s against rows every 0.1 s) costs two steps per row, the second a sliver
    (0.0012 s): measured on ``thesis_mach_tracking``, 16,700 of its 31,700 steps were shorter
    than the row interval.  A 10 % stretch raises a first-order step's error by at most 21 %,
    which the controller's safety factor (0.9, 0.81 in the error) absorbs.

    Parameters
    ----------
    t_ticks : int
        Start of the step [ticks].
    h_ticks : int
        The proposed step [ticks].
    stop_ticks : int
        The next stop point after ``t_ticks`` [ticks].
    stretch : float, optional
        The stretch allowed, >= 1 (1: clip only; the fixed-step master's).
    h_max_ticks : int, optional
        A stretched step never exceeds it.

    Returns
    -------
    int
        End of the step [ticks].
    """
    end = t_ticks + h_ticks
    if end >= stop_ticks:
        return stop_ticks
    if stretch > 1.0 and stop_ticks - t_ticks <= stretch * h_ticks \
            and (h_max_ticks is None or stop_ticks - t_ticks <= h_max_ticks):
        return stop_ticks
    return end


def next_stop(t_ticks: int, h_ticks: int, stops: list[int], stretch: float = 1.0,
              h_max_ticks: int | None = None) -> int:
    """:func:`step_end` before the next stop point (events, output points, stop time) after
    ``t_ticks``; ``stops`` sorted ascending (no stop after ``t_ticks``: the unclipped end).

    Parameters
    ----------
    t_ticks : int
        Start of the step [ticks].
    h_ticks : int
        Step [ticks].
    stops : list of int
        Stop points [ticks], ascending.
    stretch, h_max_ticks
        As for :func:`step_end`.

    Returns
    -------
    int
        End of the step [ticks].
    """
    k = bisect_right(stops, t_ticks)  # the first stop after t_ticks
    if k == len(stops):
        return t_ticks + h_ticks
    return step_end(t_ticks, h_ticks, stops[k], stretch, h_max_ticks)



def default_monitored(connections, feeds_through) -> list[str]:
    """The coupling variables of the error estimate when the scenario names none.

    ``connections`` are ``("instance.output", "instance.input")`` pairs; ``feeds_through(source)``
    says whether that output depends directly on an input of its FMU (its ``<ModelStructure>``
    dependencies; an output without a declared dependency list depends on every input, FMI 2.0
    section 3.4).

    The rule: monitor the outputs that are states two integrations away from any signal that
    can jump -- the connection sources that do not feed through, of FMUs none of whose inputs
    is driven by an output that feeds through.  In the loops of this project: the plant's
    outputs (driven by the actuators' positions), not the actuators' (driven by the
    controller's commands), not the controller's commands or the sensor's measurements.  Why:
    an output that feeds through (a controller's command, a sensor's measurement) is an
    algebraic function of its FMU's inputs, the reference commands and the sensor noise among
    them; it jumps at events, at every noise sample and whenever a limit of the law starts or
    stops binding, inside a step as much as at its start, and its step-doubling estimate then
    does not shrink with the step: it drives the step to ``h_min_s`` and stops the run
    ("the error tolerance cannot be met").  A state driven by such a signal (an actuator's
    position) has a kink there, whose estimate shrinks only like h (not h^2, as the
    estimate assumes) and still stops the run under a chattering command.  The error those
    signals make reaches the states they drive, where the norm sees it.  If no source
    qualifies, the sources that do not feed through are monitored, else every source (the
    zero-dynamics loop: the controller feeds the plant directly).  The result is sorted (the
    order of the terms of the norm).

    Parameters
    ----------
    connections : iterable of tuple of str
        ``(source, target)`` pairs.
    feeds_through : callable
        ``feeds_through(source) -> bool``.

    Returns
    -------
    list of str
        The monitored sources, sorted.
    """
    conns = list(connections)
    sources = sorted({s for s, _ in conns})
    states = [s for s in sources if not feeds_through(s)]
    driven_by_jumps = {t.split(".", 1)[0] for s, t in conns if feeds_through(s)}
    smooth = [s for s in states if s.split(".", 1)[0] not in driven_by_jumps]
    return smooth or states or sources
