"""A terminal progress bar for runs and campaigns (no dependency; stderr by default).

On a terminal the bar is redrawn in place (carriage return), at most every ``interval_s`` of
wall time; on anything else (a log file, CI) it prints one plain line per ``log_interval_s`` so
logs stay readable.  The bar shows the fraction done, the caller's fields (for a run: simulated
time, real-time factor, current step size) and the estimated time left.

Example::

    bar = ProgressBar(total=2200.0, unit="s")
    bar.update(12.5, f"RT 85x  h 0.01 s")
    bar.close("stop time reached")
"""
from __future__ import annotations

import contextlib
import sys
import time
from typing import Iterator, TextIO

from hsv_components import jit

#: the fraction done and the elapsed time below which the time left is not estimated yet
_ETA_MIN_FRACTION = 0.01
_ETA_MIN_ELAPSED_S = 2.0


def _clock(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds >= 3600.0:
        return f"{int(seconds // 3600)}h{int(seconds % 3600 // 60):02d}m"
    if seconds >= 60.0:
        return f"{int(seconds // 60)}m{int(seconds % 60):02d}s"
    return f"{seconds:4.1f}s"


class ProgressBar:
    """Progress of ``done`` out of ``total`` (simulated seconds, cases ...)."""

    def __init__(self, total: float, *, start: float = 0.0, unit: str = "", width: int = 28,
                 stream: TextIO | None = None, interval_s: float = 0.25, log_interval_s: float = 10.0,
                 enabled: bool = True):
        if not (total > start):
            raise ValueError(f"ProgressBar: total={total!r} must be greater than start={start!r}")
        self.total, self.start, self.unit, self.width = float(total), float(start), unit, width
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval_s = interval_s if self.tty else log_interval_s
        self.t0 = time.perf_counter()
        self._last = -float("inf")
        self._drawn = False

    def fraction(self, done: float) -> float:
        """The fraction done, in [0, 1].

        Parameters
        ----------
        done : float
            Progress, in the bar's unit (from ``start`` to ``total``).

        Returns
        -------
        float
            The fraction.
        """
        return min(1.0, max(0.0, (done - self.start) / (self.total - self.start)))

    def line(self, done: float, fields: str = "") -> str:
        """The bar's text: bar, percentage, progress, ``fields``, elapsed and remaining time.

        Parameters
        ----------
        done : float
            Progress, in the bar's unit.
        fields : str, optional
            Extra text.

        Returns
        -------
        str
            The line.
        """
        f = self.fraction(done)
        elapsed = time.perf_counter() - self.t0
        early = f < _ETA_MIN_FRACTION and elapsed < _ETA_MIN_ELAPSED_S  # too little to extrapolate
        eta = elapsed * (1.0 - f) / f if f > 0.0 and not early else float("inf")
        filled = int(round(f * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        left = _clock(eta) if eta != float("inf") else "…"
        return (f"[{bar}] {100.0 * f:5.1f}%  {done:.6g}/{self.total:.6g}{(' ' + self.unit) if self.unit else ''}"
                f"{('  ' + fields) if fields else ''}  elapsed {_clock(elapsed)}  left {left}")

    def due(self) -> bool:
        """Whether an :meth:`update` now would draw (lets a caller skip formatting its fields)."""
        return self.enabled and time.perf_counter() - self._last >= self.interval_s

    def update(self, done: float, fields: str = "", force: bool = False) -> None:
        """Draw the bar (at most once per ``interval_s`` unless ``force``).

        Parameters
        ----------
        done : float
            Progress, in the bar's unit.
        fields : str, optional
            Extra text.
        force : bool, optional
            Draw even within the interval.
        """
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < self.interval_s:
            return
        self._last = now
        text = self.line(done, fields)
        if self.tty:
            self.stream.write("\r" + text + "\x1b[K")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
        self._drawn = True

    def restart_clock(self) -> None:
        """Count elapsed time (and the time left) from now: the loop, not the set-up before it."""
        self.t0 = time.perf_counter()

    def close(self, message: str = "") -> None:
        """End the bar's line and print ``message``.

        Parameters
        ----------
        message : str, optional
            A last line.
        """
        if not self.enabled:
            return
        if self.tty and self._drawn:
            self.stream.write("\n")
        if message:
            self.stream.write(message + "\n")
        self.stream.flush()


#: what the progress output says when a set-up step compiles the model kernels
COMPILING_NOTE = "compiling the model kernels (first run, cached afterwards)"


@contextlib.contextmanager
def setup_step(what: str, enabled: bool = True, stream: TextIO | None = None,
               kernels: bool = False) -> Iterator[None]:
    """Announce a set-up step before a run ("building the FMUs…") and its duration after it,
    so that set-up time is never mistaken for the run's own (the bar counts the loop only).

    ``kernels``: the step may compile the model kernels (:mod:`hsv_components.jit`); when it
    does (a cache miss, and only then) the line says so as the compilation starts and ends with
    the seconds spent compiling::

        loading and initializing the FMUs… compiling the model kernels (first run, cached afterwards)… 0.9 s compiling, 1.3 s in all

    Parameters
    ----------
    what : str
        The step, as announced.
    enabled : bool, optional
        False: print nothing.
    stream : TextIO, optional
        Where to write (default ``sys.stderr``).
    kernels : bool, optional
        Watch for kernel compilations during the step.

    Yields
    ------
    None
    """
    stream = stream if stream is not None else sys.stderr
    if not enabled:
        yield
        return
    stream.write(f"{what}…")
    stream.flush()
    t0 = time.perf_counter()
    before = remove = None
    if kernels:
        if jit.JIT_ENABLED:
            before = jit.compile_stats()
            announced = []

            def announce() -> None:
                if not announced:
                    announced.append(True)
                    stream.write(f" {COMPILING_NOTE}…")
                    stream.flush()
            remove = jit.on_compile(announce)
    try:
        yield
    finally:
        if remove is not None:
            remove()
        total_s = time.perf_counter() - t0
        after = jit.compile_stats() if before is not None else None
        if after is not None and after.count > before.count:
            stream.write(f" {after.seconds - before.seconds:.1f} s compiling, {total_s:.1f} s in all\n")
        else:
            stream.write(f" {total_s:.1f} s\n")
        stream.flush()
