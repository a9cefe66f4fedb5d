"""Plots in the thesis's units (ft, deg) like its Figs. 4.6, 4.8 and 4.9.

Every function takes time histories in SI (a :class:`hsv_components.analysis.reference.ReferenceResult`
or any object with the same fields) and writes PNG files; nothing is shown on screen.  A run
folder's columns (``<instance>.<variable>``, :func:`orchestration.results.load_results`) become
such an object with :func:`run_series`; :func:`plot_run` draws the scenario's figures of a run
folder (a co-simulation run or a ``hsv-cosim reference`` folder).
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hsv_components.state import N_STATES, STATE_NAMES, StateIndex
from hsv_components.units import DEG, FT

from .results import load_results

_S = StateIndex


def _pyplot():
    # lazy: matplotlib.pyplot costs 0.36 s to import (measured, -X importtime); only the plotting
    # functions need it, not the modules that import this one for its data helpers
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as matplotlib above
    return plt


#: the dashed line of each panel: the command the signal should follow ...
_COMMAND = "command"
#: ... except on the alpha panel, where it is the controller's internal reference alpha_r (step 1
#: of the IMC law), which alpha need not equal: the design model's error shows as a gap
_ALPHA_R = r"controller's internal $\alpha_r$ (not a command)"
#: a signal whose range is below this fraction of its size is drawn as its deviation from the start
_FLAT_RELATIVE_SPAN = 1e-6


def _series(res):
    z = res.z
    return {
        "Mach [-]": (res.mach, getattr(res, "mach_ref", None), _COMMAND),
        r"$\gamma$ [deg]": (res.gamma_rad / DEG, getattr(res, "gamma_ref", None) / DEG
                            if getattr(res, "gamma_ref", None) is not None else None, _COMMAND),
        r"$\alpha$ [deg]": (z[:, _S.ALPHA] / DEG, getattr(res, "alpha_ref_rad", None) / DEG
                            if getattr(res, "alpha_ref_rad", None) is not None else None, _ALPHA_R),
        "Q [deg/s]": (z[:, _S.PITCH_RATE] / DEG, None, None),
        "h [ft]": (z[:, _S.ALTITUDE] / FT, None, None),
        r"$\delta_e$ [deg]": (z[:, N_STATES] / DEG, None, None),
        r"$\phi$ [-]": (z[:, N_STATES + 1], None, None),
        r"$\eta_1$ [ft]": (z[:, _S.ETA1] / FT, None, None),
    }


def time_histories(res, path: Path, t_window: tuple[float, float] | None = None, title: str = "") -> Path:
    """All main signals against time (thesis Fig. 4.6; with ``t_window`` a zoom like Fig. 4.9).

    Parameters
    ----------
    res : RunSeries or ReferenceResult
        The signals (``t`` [s], states, references).
    path : pathlib.Path
        The PNG file (its folder is created).
    t_window : tuple of float, optional
        ``(start, end)`` [s] of a zoom.
    title : str, optional
        The figure's title (default ``"closed loop"``).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    plt = _pyplot()
    t = res.t
    sel = np.ones(t.size, bool) if t_window is None else (t >= t_window[0]) & (t <= t_window[1])
    series = _series(res)
    fig, axs = plt.subplots(4, 2, figsize=(12, 11), sharex=True)
    for ax, (label, (y, ref, ref_label)) in zip(axs.flat, series.items()):
        shift = flat_shift(y[sel], ref[sel] if ref is not None else None)
        ax.plot(t[sel], y[sel] - shift, lw=1.2, label="response")
        if ref is not None:
            style = dict(ls=":", color="0.35") if ref_label == _ALPHA_R else dict(ls="--")
            ax.plot(t[sel], ref[sel] - shift, lw=1.0, label=ref_label, **style)
            ax.legend(fontsize=7, loc="best")
        ax.set_ylabel(label if shift == 0.0 else f"{label}\n$-$ {shift:.10g} (start)")
        _plain_ticks(ax)
        ax.grid(True, alpha=0.3)
    for ax in axs[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title or "closed loop")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def flat_shift(y: np.ndarray, ref: np.ndarray | None = None) -> float:
    """The start value to subtract from a nearly constant signal (its range below
    :data:`_FLAT_RELATIVE_SPAN` of its size: round-off, which absolute tick labels would show as
    ``1e-11+1.0655e1``), else 0.

    Parameters
    ----------
    y : numpy.ndarray
        The signal.
    ref : numpy.ndarray, optional
        Its reference (its range counts as well).

    Returns
    -------
    float
        The first finite value of ``y``, or 0.0.
    """
    finite = y[np.isfinite(y)]
    if finite.size < 2:
        return 0.0
    span = float(np.ptp(finite))
    if ref is not None and np.isfinite(ref).any():
        span = max(span, float(np.nanmax(ref) - np.nanmin(ref)))
    size = float(np.max(np.abs(finite)))
    return float(finite[0]) if size > 0.0 and span < _FLAT_RELATIVE_SPAN * size else 0.0


def _plain_ticks(ax) -> None:
    """Tick labels without an additive offset (a multiplier, e.g. x1e-14, is stated instead)."""
    # lazy: matplotlib.pyplot costs 0.36 s to import (measured); only this drawing needs it
    from matplotlib.ticker import ScalarFormatter
    fmt = ScalarFormatter(useOffset=False, useMathText=True)
    fmt.set_powerlimits((-3, 5))
    ax.yaxis.set_major_formatter(fmt)


def recovery_window_s(res, t0: float, window_s: float = 60.0, band_deg: float = 0.02,
                      hold_s: float = 10.0, t_next: float | None = None) -> float:
    """How long after a command at ``t0`` the zoom must run to show the recovery: until the
    flight-path angle is within ``band_deg`` of its command (or, without one, of its final value
    in the window) and stays there for ``hold_s``, plus ``hold_s``; at least ``window_s``, and
    never past the next command ``t_next`` or the end of the run.

    Parameters
    ----------
    res : RunSeries or ReferenceResult
        The signals (``t`` [s], ``gamma_rad``, optionally ``gamma_ref``).
    t0 : float
        Time of the command [s].
    window_s : float, optional
        Shortest window [s].
    band_deg : float, optional
        Band around the command [deg].
    hold_s : float, optional
        Time it must stay in the band [s].
    t_next : float, optional
        Time of the next command [s].

    Returns
    -------
    float
        The window [s].
    """
    t_end = float(res.t[-1]) if t_next is None else min(float(res.t[-1]), t_next)
    sel = (res.t >= t0) & (res.t <= t_end)
    if sel.sum() < 2:
        return window_s
    t, g = res.t[sel], res.gamma_rad[sel] / DEG
    ref = getattr(res, "gamma_ref", None)
    target = ref[sel] / DEG if ref is not None else np.full_like(g, g[-1])
    outside = np.flatnonzero(np.abs(g - target) > band_deg)
    settle = float(t[outside[-1]]) if outside.size else t0
    return float(min(max(window_s, settle - t0 + hold_s), t_end - t0))


def gamma_zoom(res, path: Path, t0: float, window_s: float = 20.0, title: str = "") -> Path:
    """The flight-path angle around a command (thesis Fig. 4.8), over ``window_s`` after it.

    Parameters
    ----------
    res : RunSeries or ReferenceResult
        The signals (``t`` [s], ``gamma_rad``, optionally ``gamma_ref``).
    path : pathlib.Path
        The PNG file (its folder is created).
    t0 : float
        Time of the command [s] (the plot starts 1 s before).
    window_s : float, optional
        Window after the command [s].
    title : str, optional
        The figure's title.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    plt = _pyplot()
    sel = (res.t >= t0 - 1.0) & (res.t <= t0 + window_s)
    fig, ax = plt.subplots(figsize=(7, 4))
    shift = flat_shift(res.gamma_rad[sel] / DEG)
    ax.plot(res.t[sel], res.gamma_rad[sel] / DEG - shift, label="response")
    ref = getattr(res, "gamma_ref", None)
    if ref is not None:
        ax.plot(res.t[sel], ref[sel] / DEG - shift, "--", lw=1.0, label="command")
        ax.legend(fontsize=7, loc="best")
    _plain_ticks(ax)
    ax.axvline(t0, color="k", lw=0.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$\gamma$ [deg]" if shift == 0.0 else f"$\\gamma$ [deg] $-$ {shift:.10g} (start)")
    ax.set_title(title or f"flight-path angle after the command at {t0:g} s")
    ax.grid(True, alpha=0.3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------------------
# run folders
@dataclass
class RunSeries:
    """A run's columns in the shape the plot functions take (SI; NaN where not recorded)."""

    t: np.ndarray
    z: np.ndarray  # (n, N_STATES + 2): plant states, elevator position, fuel-to-air ratio position
    mach: np.ndarray
    gamma_rad: np.ndarray
    mach_ref: np.ndarray | None = None
    gamma_ref: np.ndarray | None = None
    alpha_ref_rad: np.ndarray | None = None
    command_times_s: tuple[float, ...] = ()


def _component_of_kind(components: dict, kinds: tuple[str, ...]) -> str | None:
    for name, comp in components.items():
        if comp.get("fmu") in kinds:
            return name
    return None


def _reference_signal(t: np.ndarray, events: list[dict], variable: str, start: float) -> np.ndarray | None:
    """The value of a scenario input over ``t`` from its set/step/ramp events (None if none)."""
    evs = sorted((e for e in events if e.get("variable") == variable), key=lambda e: e["time_s"])
    if not evs:
        return None
    y = np.full(t.size, float(start))
    cur = float(start)
    for e in evs:
        value = float(e["value"]) * (DEG if e.get("unit") == "deg" else 1.0)
        at = t >= e["time_s"] - 1e-9
        if e.get("action", "set") == "set":
            cur = value
            y[at] = cur
        elif e["action"] == "step":
            cur = cur + value
            y[at] = cur
        else:  # ramp to value over duration_s
            frac = np.clip((t - e["time_s"]) / e["duration_s"], 0.0, 1.0)
            y[at] = cur + frac[at] * (value - cur)
            cur = value
    return y


def run_series(columns: dict[str, np.ndarray], metadata: dict | None = None) -> RunSeries:
    """A run folder's columns as a :class:`RunSeries`.

    Parameters
    ----------
    columns : dict
        ``time_s`` and ``<instance>.<variable>`` arrays (SI), as :func:`load_results` returns.
    metadata : dict, optional
        The run's metadata; its scenario (``metadata["scenario"]["content"]``) names the plant,
        actuator and controller instances (by their ``fmu`` kind; default names ``plant``,
        ``actuator``, ``controller``) and gives the reference commands (``mach_ref`` and
        ``gamma_ref_rad`` events) and their times.  A scenario without an actuator takes
        delta_e and phi from the plant's inputs (``<plant>.elevator_rad``, ``.fuel_air_ratio``).
    """
    t = np.asarray(columns["time_s"], dtype=float)
    components, events = {}, []
    content = ((metadata or {}).get("scenario") or {}).get("content")
    if content:
        doc = tomllib.loads(content)
        components = doc.get("components", {})
        events = doc.get("events", [])
    plant = _component_of_kind(components, ("plant", "cdm_plant")) or "plant"
    act = _component_of_kind(components, ("actuator",))
    if act is None:  # no actuator in the loop (e.g. zero_dynamics): the plant's inputs
        act = plant if components else "actuator"
    ctrl = _component_of_kind(components, ("imc_controller", "lqr_controller",
                                           "zero_dynamics_controller")) or "controller"
    nan = np.full(t.size, np.nan)

    def col(name):
        v = columns.get(name)
        return np.asarray(v, dtype=float) if v is not None else nan

    z = np.empty((t.size, N_STATES + 2))
    for i, name in enumerate(STATE_NAMES):
        z[:, i] = col(f"{plant}.{name}")
    z[:, N_STATES] = col(f"{act}.elevator_rad")
    z[:, N_STATES + 1] = col(f"{act}.fuel_air_ratio")
    gamma = col(f"{plant}.flight_path_angle_rad")
    if np.all(np.isnan(gamma)):
        gamma = z[:, _S.PITCH_ANGLE] - z[:, _S.ALPHA]
    mach0 = float((components.get(plant, {}).get("parameters") or {}).get("init_mach", np.nan))
    mach_ref = _reference_signal(t, events, f"{ctrl}.mach_ref", mach0)
    gamma_ref = _reference_signal(t, events, f"{ctrl}.gamma_ref_rad", 0.0)
    if mach_ref is not None and gamma_ref is None:
        gamma_ref = np.zeros(t.size)
    alpha_ref = columns.get(f"{ctrl}.alpha_ref_rad")
    times = sorted({float(e["time_s"]) for e in events
                    if e.get("variable") in (f"{ctrl}.mach_ref", f"{ctrl}.gamma_ref_rad")})
    return RunSeries(t=t, z=z, mach=col(f"{plant}.mach"), gamma_rad=gamma, mach_ref=mach_ref,
                     gamma_ref=gamma_ref,
                     alpha_ref_rad=None if alpha_ref is None else np.asarray(alpha_ref, dtype=float),
                     command_times_s=tuple(times))


def plot_run(run_dir: Path, out_dir: Path | None = None) -> list[Path]:
    """The scenario's figures (``[plots] figures``; default all three) of a run folder.

    ``time_histories``: every main signal (thesis Fig. 4.6); ``first_5s``: the first five
    seconds (Fig. 4.9); ``gamma_after_commands``: the flight-path angle around each reference
    command (Fig. 4.8), 60 s each.  Written to ``out_dir`` (default ``run_dir/plots``).

    Parameters
    ----------
    run_dir : pathlib.Path
        The run or reference folder.
    out_dir : pathlib.Path, optional
        The output folder.

    Returns
    -------
    list of pathlib.Path
        The files written (empty for a run without rows).

    Raises
    ------
    RunFolderError
        For a folder that is not a run folder.
    """
    run_dir = Path(run_dir)
    data, meta = load_results(run_dir)
    res = run_series(data, meta)
    out_dir = Path(out_dir) if out_dir is not None else run_dir / "plots"
    figures = ["time_histories", "first_5s", "gamma_after_commands"]
    content = (meta.get("scenario") or {}).get("content")
    if content:
        figures = tomllib.loads(content).get("plots", {}).get("figures", figures)
    name = (meta.get("scenario") or {}).get("name") or run_dir.name
    written = []
    if res.t.size == 0:
        return written
    t0 = float(res.t[0])
    if "time_histories" in figures:
        written.append(time_histories(res, out_dir / "time_histories.png", title=f"{name}: time histories"))
    if "first_5s" in figures:
        written.append(time_histories(res, out_dir / "first_5s.png", t_window=(t0, t0 + 5.0),
                                      title=f"{name}: first five seconds"))
    if "gamma_after_commands" in figures:
        commands = list(res.command_times_s or (t0,))
        for k, tc in enumerate(commands):
            t_next = commands[k + 1] if k + 1 < len(commands) else None
            window = recovery_window_s(res, tc, 60.0, t_next=t_next)
            written.append(gamma_zoom(res, out_dir / f"gamma_after_command_{tc:g}s.png", tc, window_s=window,
                                      title=f"{name}: flight-path angle after the command at {tc:g} s"))
    return written
