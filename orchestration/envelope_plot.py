"""The figure of the trimmable envelope (``hsv-cosim envelope -o DIR`` -> ``DIR/envelope.png``).

Left: the trim phi over Mach x altitude [ft] (filled contours where the vehicle trims), the
highest trimmable altitude (phi = 1.1, or thermal choking below about M 8.5) and the ceilings
at the stored phi margins.  Right: the choking margin 1 - Tt3/Tt* at full throttle (phi = 1.1
with the trim alpha and elevator), with its zero contour (full throttle chokes on the side
below zero).  Matplotlib with the Agg backend (no display).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hsv_components.units import FT


def plot_envelope(emap, path: str | Path) -> Path:
    """Draw :class:`~hsv_components.operating_points.envelope.EnvelopeMap` ``emap`` into ``path`` (PNG); returns it.

    Parameters
    ----------
    emap : EnvelopeMap
        The envelope map.
    path : str or pathlib.Path
        The PNG file.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    # lazy: matplotlib.pyplot costs 0.36 s to import (measured, -X importtime); only the plotting
    # functions need it, not the modules that import this one for its data helpers
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as matplotlib above

    machs = np.array(emap.machs)
    h_ft = np.array(emap.altitudes_ft)

    def field(name):
        return np.array([[np.nan if getattr(pt, name) is None else getattr(pt, name) for pt in row]
                         for row in emap.points]).T  # (altitude, mach)

    full = field("full_throttle_choking_margin")
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 5.2), sharey=True)
    top_m = [lim.mach for lim in emap.limits if lim.max_trim_altitude_m is not None]
    top_h = [lim.max_trim_altitude_m / FT for lim in emap.limits if lim.max_trim_altitude_m is not None]
    # trim phi on the trimmed grid points and the refined ceiling points (which reach the
    # boundary), triangulated in normalized coordinates; triangles above the boundary masked
    xs, ys, zs = [], [], []
    for row in emap.points:
        for pt in row:
            if pt.trimmed:
                xs.append(pt.mach), ys.append(pt.altitude_m / FT), zs.append(pt.fuel_air_ratio)
    for lim in emap.limits:
        for c in lim.ceilings:
            xs.append(lim.mach), ys.append(c.altitude_m / FT), zs.append(c.fuel_air_ratio)
    xs, ys, zs = np.array(xs), np.array(ys), np.array(zs)
    if len(xs) >= 3 and len(top_m) >= 2:
        # lazy: matplotlib.pyplot costs 0.36 s to import (measured); only this drawing needs it
        import matplotlib.tri as mtri
        span = lambda v: (v - v.min()) / max(np.ptp(v), 1e-12)  # noqa: E731
        tri = mtri.Triangulation(xs, ys, mtri.Triangulation(span(xs), span(ys)).triangles)
        cx, cy = xs[tri.triangles].mean(axis=1), ys[tri.triangles].mean(axis=1)
        tri.set_mask(cy > np.interp(cx, top_m, top_h) + 1.0)
        cs = ax1.tricontourf(tri, zs, levels=np.linspace(0.3, emap.phi_max, 17), cmap="viridis",
                             extend="both")
        fig.colorbar(cs, ax=ax1, label="trim fuel-to-air ratio phi [-]")
    for ax in (ax1, ax2):
        ax.plot(top_m, top_h, "k-", lw=2.2,
                label=f"highest trim (phi = {emap.phi_max:g}, or thermal choking)")
    styles = ["--", "-.", ":", (0, (5, 1, 1, 1))]
    for k, m in enumerate([m for m in emap.phi_margins if m > 0.0]):
        pts = [(lim.mach, c.altitude_m / FT) for lim in emap.limits for c in lim.ceilings
               if abs(c.phi_margin - m) < 1e-12]
        if pts:
            xs, ys = zip(*pts)
            ax1.plot(xs, ys, color="w", ls=styles[k % len(styles)], lw=1.4, label=f"ceiling, phi margin {m:g}")
    ax1.set_title("Trim phi in level flight; untrimmable above the black line")
    ax1.set_xlabel("Mach number [-]")
    ax1.set_ylabel("altitude [ft]")
    ax1.legend(loc="upper left", fontsize=7, facecolor="0.7")
    lim = np.ceil(20.0 * np.nanmax(np.abs(full))) / 20.0 if np.any(np.isfinite(full)) else 1.0
    cs2 = ax2.contourf(machs, h_ft, full, levels=np.linspace(-lim, lim, 21), cmap="RdBu")
    fig.colorbar(cs2, ax=ax2, label="choking margin 1 - Tt3/Tt* at phi = 1.1 [-]")
    if np.nanmin(full) < 0.0 < np.nanmax(full):
        ax2.contour(machs, h_ft, full, levels=[0.0], colors="k", linewidths=1.0, linestyles="--")
        ax2.plot([], [], "k--", lw=1.0, label="full throttle chokes on the red side")
    ax2.set_title("Full-throttle choking margin (trim alpha and elevator)")
    ax2.set_xlabel("Mach number [-]")
    ax2.legend(loc="upper left", fontsize=7)
    fig.suptitle(f"Trimmable envelope of the truth model (parameters '{emap.parameters_label}')")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
