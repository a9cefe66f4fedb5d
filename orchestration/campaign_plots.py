"""Plots of a robustness campaign folder (``hsv-cosim campaign-plot DIR``), in the thesis's units.

* ``percentile_bands.png``: the 5/25/50/75/95 % percentiles over the cases of M, gamma [deg],
  alpha [deg], delta_e [deg], phi (the compact histories, ``histories/``) against time, with the
  failing cases drawn over them; a case that stopped early counts until it stopped (the title
  gives how many did);
* ``metric_histograms.png``: a histogram of every criterion margin and tracking metric, passing
  and failing cases stacked (a margin below 0 fails its criterion);
* ``pass_rate_vs_parameters.png``: for each dispersed parameter, the pass rate in equal-count
  bins of its value, with every case drawn at 1 (passed) or 0 (failed).

SI columns are shown in thesis units by their suffix (``_rad`` -> deg, ``_rad_s`` -> deg/s,
``_m`` -> ft, ``_m_s`` -> ft/s).
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from hsv_components.units import DEG, FT

from .campaign_store import case_name, load_cases

#: SI suffix -> (divide by, thesis unit)
_THESIS = (("_rad_s", DEG, "deg/s"), ("_rad", DEG, "deg"), ("_m_s", FT, "ft/s"), ("_m", FT, "ft"),
           ("_s", 1.0, "s"), ("_deg", 1.0, "deg"))
_LABELS = {"mach": "M", "flight_path_angle_rad": r"$\gamma$", "alpha_rad": r"$\alpha$",
           "elevator_rad": r"$\delta_e$", "fuel_air_ratio": r"$\phi$"}


def _pyplot():
    # lazy: matplotlib.pyplot costs 0.36 s to import (measured, -X importtime); only the plotting
    # functions need it, not the modules that import this one for its data helpers
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as matplotlib above
    return plt


def thesis_units(name: str) -> tuple[float, str, str]:
    """(divisor to thesis units, unit, the name without its SI suffix) of a column name.

    Parameters
    ----------
    name : str
        A column name with an SI suffix (e.g. ``alpha_rad``).

    Returns
    -------
    tuple
        ``(divisor, unit, stem)``; ``(1.0, "-", name)`` for a name without a known suffix.
    """
    for suffix, factor, unit in _THESIS:
        if name.endswith(suffix):
            return factor, unit, name[: -len(suffix)]
    return 1.0, "-", name


def _label(column: str) -> str:
    var = column.split(".", 1)[-1]
    factor, unit, stem = thesis_units(var)
    return f"{_LABELS.get(var, column)} [{unit}]"


def load_histories(out_dir: Path, case_ids: list[int]) -> tuple[np.ndarray, dict[str, np.ndarray], list[int]]:
    """(time grid, column -> (cases x times) array, the case ids found) of the compact histories.

    Parameters
    ----------
    out_dir : pathlib.Path
        The campaign folder (its ``histories`` subfolder).
    case_ids : list of int
        The cases to load (the missing ones, and those on another grid, are left out).

    Returns
    -------
    tuple
        ``(t [s], {column: array (cases, times)}, found case ids)``; empty when none is found.
    """
    grid, stacks, found = None, {}, []
    for cid in case_ids:
        p = out_dir / "histories" / f"{case_name(cid)}.npz"
        if not p.is_file():
            continue
        with np.load(p) as d:
            t = d["time_s"]
            if grid is None:
                grid = t
            elif t.shape != grid.shape:
                continue
            for k in d.files:
                if k != "time_s":
                    stacks.setdefault(k, []).append(d[k])
        found.append(cid)
    if grid is None:
        return np.zeros(0), {}, []
    return grid, {k: np.vstack(v) for k, v in stacks.items()}, found


def percentile_bands(out_dir: Path, rows: list[dict], path: Path) -> Path | None:
    """Percentile bands of each history column over the cases, the failing cases drawn.

    Parameters
    ----------
    out_dir : pathlib.Path
        The campaign folder.
    rows : list of dict
        The case rows.
    path : pathlib.Path
        The PNG file (its folder is created).

    Returns
    -------
    pathlib.Path or None
        ``path``, or None when no history was found.
    """
    plt = _pyplot()
    ids = [int(r["case_id"]) for r in rows]
    t, stacks, found = load_histories(out_dir, ids)
    if not found:
        return None
    status = {int(r["case_id"]): r["status"] for r in rows}
    failing = [i for i, cid in enumerate(found) if status.get(cid) != "passed"]
    cols = list(stacks)
    fig, axs = plt.subplots(len(cols), 1, figsize=(11, 2.4 * len(cols) + 0.6), sharex=True, squeeze=False)
    for ax, c in zip(axs[:, 0], cols):
        factor, unit, _ = thesis_units(c.split(".", 1)[-1])
        y = stacks[c] / factor
        with warnings.catch_warnings():  # all-NaN times after every case stopped
            warnings.simplefilter("ignore", RuntimeWarning)
            p = np.nanpercentile(y, [5, 25, 50, 75, 95], axis=0)
        ax.fill_between(t, p[0], p[4], color="C0", alpha=0.2, lw=0, label="5-95 %")
        ax.fill_between(t, p[1], p[3], color="C0", alpha=0.45, lw=0, label="25-75 %")
        ax.plot(t, p[2], color="C0", lw=1.2, label="median")
        for j, i in enumerate(failing[:30]):
            ax.plot(t, y[i], color="C3", lw=0.6, alpha=0.7, label="failing cases" if j == 0 else None)
        ax.set_ylabel(_label(c))
        ax.grid(True, alpha=0.3)
    axs[0, 0].legend(fontsize=7, loc="best", ncol=4)
    axs[-1, 0].set_xlabel("time [s]")
    any_col = stacks[cols[0]]
    stopped = int(np.sum(np.isnan(any_col[:, -1])))
    fig.suptitle(f"{len(found)} cases: percentiles over the cases ({len(failing)} failing drawn in red"
                 f"{f'; {len(failing) - 30} more not drawn' if len(failing) > 30 else ''}; {stopped} stopped early)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _numeric(rows: list[dict], key: str) -> np.ndarray:
    out = []
    for r in rows:
        v = r.get(key)
        out.append(float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan)
    return np.asarray(out)


def metric_histograms(rows: list[dict], path: Path) -> Path | None:
    """Histograms (passed, failed) of the criterion margins and tracking metrics.

    Parameters
    ----------
    rows : list of dict
        The case rows.
    path : pathlib.Path
        The PNG file (its folder is created).

    Returns
    -------
    pathlib.Path or None
        ``path``, or None when no margin or metric has a finite value.
    """
    plt = _pyplot()
    keys = sorted({k for r in rows for k in r if k.startswith("margin.")}) + \
        sorted({k for r in rows for k in r if k.startswith("metric.")})
    keys = [k for k in keys if np.any(np.isfinite(_numeric(rows, k)))]
    if not keys:
        return None
    passed = np.array([r["status"] == "passed" for r in rows])
    ncol = 4
    nrow = int(math.ceil(len(keys) / ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 2.9 * nrow), squeeze=False)
    for ax, k in zip(axs.flat, keys):
        factor, unit, stem = thesis_units(k)
        v = _numeric(rows, k) / factor
        ok = np.isfinite(v)
        data = [v[ok & passed], v[ok & ~passed]]
        lo, hi = (np.min(v[ok]), np.max(v[ok]))
        bins = np.linspace(lo, hi, 21) if hi > lo else np.linspace(lo - 0.5, lo + 0.5, 3)
        ax.hist(data, bins=bins, stacked=True, color=["C0", "C3"], label=["passed", "failed"])
        if k.startswith("margin."):
            ax.axvline(0.0, color="k", lw=0.8)
        missing = int(np.sum(~ok))
        ax.set_title(stem.replace("metric.", "").replace("margin.", "margin ") + (f"  ({missing} n/a)" if missing else ""),
                     fontsize=8)
        ax.set_xlabel(f"[{unit}]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    for ax in list(axs.flat)[len(keys):]:
        ax.set_visible(False)
    axs.flat[0].legend(fontsize=7)
    fig.suptitle(f"criterion margins and tracking metrics over {len(rows)} cases (thesis units)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def pass_rate_vs_parameters(rows: list[dict], path: Path) -> Path | None:
    """Pass rate against each dispersed parameter, in equal-count bins.

    Parameters
    ----------
    rows : list of dict
        The case rows.
    path : pathlib.Path
        The PNG file (its folder is created).

    Returns
    -------
    pathlib.Path or None
        ``path``, or None without rows or dispersed parameters.
    """
    plt = _pyplot()
    keys = sorted({k for r in rows for k in r if k.startswith("param.") and not k.endswith(".noise_seed")})
    if not keys or not rows:
        return None
    passed = np.array([r["status"] == "passed" for r in rows], dtype=float)
    ncol = min(4, len(keys))
    nrow = int(math.ceil(len(keys) / ncol))
    fig, axs = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
    rng = np.random.default_rng(0)  # jitter of the case markers only
    nbins = int(np.clip(len(rows) // 10, 1, 10))
    for ax, k in zip(axs.flat, keys):
        factor, unit, stem = thesis_units(k)
        x = _numeric(rows, k) / factor
        ok = np.isfinite(x)
        ax.plot(x[ok], passed[ok] + rng.uniform(-0.04, 0.04, ok.sum()), "o", color="0.4", ms=2.5, alpha=0.5)
        edges = np.unique(np.quantile(x[ok], np.linspace(0.0, 1.0, nbins + 1))) if ok.any() else np.zeros(0)
        if edges.size >= 2:
            idx = np.clip(np.searchsorted(edges, x[ok], side="right") - 1, 0, edges.size - 2)
            rate = np.array([passed[ok][idx == b].mean() if np.any(idx == b) else np.nan for b in range(edges.size - 1)])
            count = np.array([int(np.sum(idx == b)) for b in range(edges.size - 1)])
            ax.stairs(rate, edges, color="C0", lw=1.6, label="pass rate per bin")
            for b in range(edges.size - 1):
                ax.text(0.5 * (edges[b] + edges[b + 1]), 1.08, str(count[b]), ha="center", fontsize=6, color="0.4")
        elif ok.any():
            ax.plot([x[ok].min()], [passed[ok].mean()], "o", color="C0")
        ax.set_ylim(-0.1, 1.15)
        ax.set_xlabel(f"{stem.replace('param.', '')} [{unit}]", fontsize=8)
        ax.set_ylabel("pass rate [-]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    for ax in list(axs.flat)[len(keys):]:
        ax.set_visible(False)
    fig.suptitle(f"pass rate against each dispersed parameter ({len(rows)} cases, {nbins} equal-count bin(s))\n"
                 "line: pass rate per bin (numbers: cases in it); dots: the cases, at 1 = passed, 0 = failed",
                 fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_campaign(out_dir: str | Path, plots_dir: str | Path | None = None) -> list[Path]:
    """Every campaign plot of a campaign folder (default into ``out_dir/plots``).

    Parameters
    ----------
    out_dir : str or pathlib.Path
        The campaign folder.
    plots_dir : str or pathlib.Path, optional
        Where the PNG files go (default ``out_dir/plots``).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out_dir = Path(out_dir)
    rows = load_cases(out_dir)
    dest = Path(plots_dir) if plots_dir is not None else out_dir / "plots"
    written = [percentile_bands(out_dir, rows, dest / "percentile_bands.png"),
               metric_histograms(rows, dest / "metric_histograms.png"),
               pass_rate_vs_parameters(rows, dest / "pass_rate_vs_parameters.png")]
    return [p for p in written if p is not None]
