"""The independent check of the Lyapunov derivative: V_dot on a grid, along trajectories and its
local quadratic form.
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from ...control.actuator import ELEVATOR, FUEL_AIR_RATIO
from ...design_model.cdm import CdmModel
from ...control.imc import DEFAULT_GAINS, ImcFlag
from ...thesis import NOMINAL_MACH
from ...units import DEG
from .region import (ClosedLoop, FLAG_ELEVATOR_OUT, FLAG_PHI_SATURATED, OperatingRegion, REGION,
                     nearest_trim_alpha)
from .bounds import bound_matrix, matrix_constants


# ----------------------------------------------------------------------------------------
# Independent check: V_dot on a grid, along trajectories, and its local quadratic form
# ----------------------------------------------------------------------------------------
def _bound_value(mat: np.ndarray, e: np.ndarray) -> float:
    a = np.abs(e)
    return float(a @ mat @ a)


_FLAG_NAMES = ("PHI_SATURATED_HIGH", "PHI_SATURATED_LOW", "MOMENT_CAP_ACTIVE",
               "MOMENT_CAP_INFEASIBLE", "ALPHA_REF_CLAMPED", "ELEVATOR_ABOVE_LIMIT",
               "ELEVATOR_BELOW_LIMIT")


def _flag_shares(flags: np.ndarray, pos: np.ndarray) -> dict[str, Any]:
    out = {}
    for name in _FLAG_NAMES:
        f = (flags & int(ImcFlag[name])) != 0
        out[name] = {"overall": float(np.mean(f)),
                     "where_positive": float(np.mean(f[pos])) if pos.any() else None}
    return out


def _fraction(x: np.ndarray, sel: np.ndarray) -> float | None:
    return float(np.mean(x[sel])) if sel.any() else None


def _where_positive(rows: np.ndarray, pos: np.ndarray, sat: np.ndarray,
                    terms: np.ndarray) -> dict[str, Any]:
    """Where V_dot > 0: by |M - M_r| band, phi saturation and the largest positive term."""
    em = np.abs(rows[:, 0])
    bands = [0.0, 1e-3, 1e-2, 0.1, 0.5, 1.0, np.inf]
    by_band = {}
    for lo, hi in zip(bands[:-1], bands[1:]):
        sel = (em >= lo) & (em < hi)
        if sel.any():
            by_band[f"{lo:g}..{hi:g}"] = {"n": int(sel.sum()),
                                          "fraction_positive": float(np.mean(pos[sel]))}
    names = ("M", "gamma", "alpha", "Q")
    dom = {}
    if pos.any():
        idx = np.argmax(terms[pos], axis=1)
        dom = {names[i]: float(np.mean(idx == i)) for i in range(4)}
    return {
        "by_abs_mach_error": by_band,
        "phi_saturated": {"n": int(sat.sum()), "fraction_positive": _fraction(pos, sat)},
        "phi_unsaturated": {"n": int((~sat).sum()), "fraction_positive": _fraction(pos, ~sat)},
        "largest_term_where_positive": dom,
        "mach_error_sign_where_positive": {"positive": _fraction(rows[:, 0] > 0, pos)},
    }


def vdot_grid(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis", *,
              cdm: CdmModel | None = None, region: OperatingRegion = REGION, n_per_axis: int = 5,
              constants: Mapping[str, Any] | None = None,
              controller_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """V_dot (4.84) of the closed loop (ideal actuators) on a grid of D.

    Parameters
    ----------
    gains : 4 floats
    variant : {"thesis", "exact"}
    cdm : CdmModel, optional
    region : OperatingRegion
    n_per_axis : int
        Points per axis of (M, M_r, gamma, alpha, Q), end points included (n^5 points).
    constants : dict, optional
        :func:`bounding_constants` result: when given, the bound |e|^T B |e| (policy "zero") is
        compared with V_dot at every point (``bound_violated_fraction``).
    controller_options : dict, optional

    Returns
    -------
    dict
        ``n``, ``fraction_positive`` (rad), ``fraction_positive_deg`` (angle errors in degrees),
        ``max_V_dot``, ``min_V_dot``, ``where`` (see the source), ``flags`` (share of each
        controller flag overall and where V_dot > 0), ``example_positive`` (the state
        of the largest V_dot), ``fraction_phi_saturated``, ``fraction_elevator_beyond_limits``
        and, with ``constants``, ``bound_violated_fraction`` (V_dot above the bound) and the same
        over the phi-unsaturated points.
    """
    loop = ClosedLoop(gains, variant, cdm, region=region, controller_options=controller_options)
    n = max(2, int(n_per_axis))
    ax = [np.linspace(*rng, n) for rng in (region.mach, region.mach_ref, region.gamma_rad,
                                            region.alpha_rad, region.q_rad_s)]
    mat = None
    if constants is not None:
        mat = bound_matrix(loop.gains, matrix_constants(constants, "zero"))
    rows, vd, vdd, terms, sat, deo, viol, flags = [], [], [], [], [], [], [], []
    for m in ax[0]:
        for mr in ax[1]:
            for g in ax[2]:
                for a in ax[3]:
                    for q in ax[4]:
                        r = loop.vdot((m, g, a, q), mr)
                        rows.append(r["errors"])
                        vd.append(r["V_dot"])
                        vdd.append(r["V_dot_deg"])
                        terms.append(r["terms"])
                        fl = r["signals"].flags
                        flags.append(fl)
                        sat.append((fl & FLAG_PHI_SATURATED) != 0)
                        deo.append((fl & FLAG_ELEVATOR_OUT) != 0)
                        if mat is not None:
                            viol.append(r["V_dot"] > _bound_value(mat, r["errors"]))
    rows, vd, vdd = np.array(rows), np.array(vd), np.array(vdd)
    terms, sat = np.array(terms), np.array(sat)
    pos = vd > 0.0
    i = int(np.argmax(vd))
    out = {
        "gains": list(loop.gains), "variant": variant, "n_per_axis": n, "n": int(vd.size),
        "fraction_positive": float(np.mean(pos)),
        "fraction_positive_deg": float(np.mean(vdd > 0.0)),
        "max_V_dot": float(vd.max()), "min_V_dot": float(vd.min()),
        "where": _where_positive(rows, pos, sat, terms),
        "flags": _flag_shares(np.array(flags, dtype=np.int64), pos),
        "example_positive": {"errors": rows[i].tolist(), "V_dot": float(vd[i]),
                             "terms": terms[i].tolist()},
        "fraction_phi_saturated": float(np.mean(sat)),
        "fraction_elevator_beyond_limits": float(np.mean(deo)),
    }
    if mat is not None:
        viol = np.array(viol)
        out["bound_violated_fraction"] = float(np.mean(viol))
        out["bound_violated_fraction_unsaturated"] = _fraction(viol, ~sat)
    return out


def _on_manifold(loop: ClosedLoop, mach: float, gamma: float, mach_ref: float,
                 alpha0: float) -> tuple[float, float]:
    """(alpha, Q) with alpha = alpha_r and Q = Q_r at (M, gamma) (fixed point in alpha)."""
    a = alpha0
    extra = (0.0, 0.5) if loop.n_states == 6 else ()
    for _ in range(60):
        s = loop.evaluate((mach, gamma, a, 0.0) + extra, mach_ref)
        if abs(s.alpha_ref - a) < 1e-15:
            break
        a = s.alpha_ref
    return a, s.q_ref


#: Initial offsets of the near-manifold trajectories: (M - M_r, gamma [rad], alpha - alpha_r
#: [rad], Q - Q_r [rad/s]).  Mach errors stay below the throttle headroom (~1e-3 at M 8.89, where
#: the trim phi is 0.95 of at most 1.1), so phi is not saturated at the start.
NEAR_MANIFOLD_OFFSETS: tuple[tuple[float, float, float, float], ...] = (
    (3e-4, 0.02 * DEG, 0.05 * DEG, 0.05 * DEG),
    (-3e-4, -0.02 * DEG, -0.05 * DEG, 0.05 * DEG),
    (3e-4, -0.02 * DEG, 0.05 * DEG, -0.05 * DEG),
    (-3e-4, 0.02 * DEG, -0.05 * DEG, -0.05 * DEG),
)


def _trajectory(loop: ClosedLoop, x0: np.ndarray, mach_ref: float, t_end: float, n_out: int,
                rtol: float) -> dict[str, Any]:
    def leave(t, x, mr):
        # a wide envelope (Table 2.2 alpha, 5x the region's gamma and Q): the run ends there
        return min(x[2] - (-5.0 * DEG), 10.0 * DEG - x[2], 2.5 * DEG - abs(x[1]),
                   10.0 * DEG - abs(x[3]))

    leave.terminal = True
    t_eval = np.linspace(0.0, t_end, n_out)
    scale = np.array([1e-4, 1e-5, 1e-5, 1e-5, 1e-5, 1e-4][:loop.n_states])
    sol = solve_ivp(loop.rhs, (0.0, t_end), x0, method="RK45", t_eval=t_eval, args=(mach_ref,),
                    rtol=rtol, atol=scale * 1e-3, events=leave, max_step=0.5)
    v, vd, inside = [], [], []
    for k in range(sol.t.size):
        x = sol.y[:, k]
        r = loop.vdot(x, mach_ref)
        v.append(r["V"])
        vd.append(r["V_dot"])
        inside.append(loop.region.contains(x[0], x[1], x[2], x[3]))
    v, vd = np.array(v), np.array(vd)
    pos = vd > 0.0
    # increments of V below 1e-12 V(0) are the integrator's and round-off noise (V -> 1e-20)
    dv = np.diff(v)
    dv = np.where(np.abs(dv) <= 1e-12 * v[0], 0.0, dv)
    first_pos = float(sol.t[np.argmax(pos)]) if pos.any() else None
    return {
        "t_end_s": float(sol.t[-1]), "completed": bool(sol.status == 0),
        "left_envelope": bool(sol.status == 1), "nfev": int(sol.nfev),
        "V0": float(v[0]), "V_end": float(v[-1]),
        "V_ratio": float(v[-1] / v[0]) if v[0] > 0 else None,
        "V_max": float(v.max()), "fraction_V_dot_positive": float(np.mean(pos)),
        "max_V_dot": float(vd.max()), "first_time_V_dot_positive_s": first_pos,
        "V_monotone_decreasing": bool(np.all(dv <= 0.0)),
        "fraction_steps_V_increases": float(np.mean(dv > 0.0)) if dv.size else 0.0,
        "left_region": bool(not all(inside)),
        "final_errors": loop.errors(sol.y[:, -1], mach_ref).tolist(),
    }


def vdot_trajectories(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis", *,
                      cdm: CdmModel | None = None, region: OperatingRegion = REGION,
                      actuators: str = "ideal", mach_refs: Sequence[float] = (8.9, 9.5, 10.49),
                      offsets: Sequence[Sequence[float]] = NEAR_MANIFOLD_OFFSETS,
                      n_region: int = 4, seed: int = 84, t_end_s: float = 20.0,
                      t_end_region_s: float = 60.0, n_out: int = 401, rtol: float = 1e-8,
                      controller_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """V and V_dot along closed-loop trajectories of the compact CDM + IMC.

    Two families: from the manifold (alpha = alpha_r, Q = Q_r at M_r + dM, gamma) plus the
    small ``offsets`` at each ``mach_refs``; and ``n_region`` seeded uniform initial states of D
    with seeded commands M_r in D (up to the full 1.61 step).

    Parameters
    ----------
    gains : 4 floats
    variant : {"thesis", "exact"}
    cdm : CdmModel, optional
    region : OperatingRegion
    actuators : {"ideal", "first_order"}
    mach_refs : floats
        Commands of the near-manifold family (default just inside D_M, so that the offset
        starts lie in D).
    offsets : 4-tuples
        (M - M_r, gamma, alpha - alpha_r, Q - Q_r) at the start [-, rad, rad, rad/s].
    n_region : int
        Number of uniform initial states of D.
    seed : int
    t_end_s, t_end_region_s : float
        Horizons of the two families [s].
    n_out : int
        Output points per trajectory (V, V_dot are evaluated there).
    rtol : float
        Relative tolerance of ``solve_ivp`` (RK45).
    controller_options : dict, optional

    Returns
    -------
    dict
        ``near_manifold`` and ``region``: lists of per-trajectory summaries (``V0``, ``V_end``,
        ``V_ratio``, ``fraction_V_dot_positive``, ``max_V_dot``, ``V_monotone_decreasing``,
        ``left_envelope``, ``left_region``, ...) and ``summary`` per family.
    """
    loop = ClosedLoop(gains, variant, cdm, region=region, actuators=actuators,
                      controller_options=controller_options)
    near = []
    for mr in mach_refs:
        a0 = nearest_trim_alpha(loop.cdm, mr)
        for off in offsets:
            m0 = mr + off[0]
            g0 = loop.gamma_ref + off[1]
            a_m, q_m = _on_manifold(loop, m0, g0, mr, a0)
            x0 = [m0, g0, a_m + off[2], q_m + off[3]]
            if loop.n_states == 6:
                s = loop.evaluate(x0 + [0.0, 0.5], mr)
                x0 += [s.elevator_cmd, s.phi_cmd]
                s = loop.evaluate(x0, mr)
                x0[4] = s.elevator_cmd
            r = _trajectory(loop, np.array(x0, dtype=float), mr, t_end_s, n_out, rtol)
            r.update(mach_ref=mr, offset=list(off))
            near.append(r)
    rng = np.random.default_rng(seed)
    far = []
    for _ in range(int(n_region)):
        x0 = [rng.uniform(*region.mach), rng.uniform(*region.gamma_rad),
              rng.uniform(*region.alpha_rad), rng.uniform(*region.q_rad_s)]
        mr = float(rng.uniform(*region.mach_ref))
        if loop.n_states == 6:
            s = loop.evaluate(x0 + [0.0, 0.5], mr)
            x0 += [min(max(s.elevator_cmd, ELEVATOR.position_min), ELEVATOR.position_max),
                   min(max(s.phi_cmd, FUEL_AIR_RATIO.position_min), FUEL_AIR_RATIO.position_max)]
        r = _trajectory(loop, np.array(x0, dtype=float), mr, t_end_region_s, n_out, rtol)
        r.update(mach_ref=mr, initial_state=list(x0))
        far.append(r)

    def summary(rs):
        if not rs:
            return {}
        return {"n": len(rs), "all_V_decrease": all(r["V_monotone_decreasing"] for r in rs),
                "n_V_monotone_decreasing": sum(r["V_monotone_decreasing"] for r in rs),
                "n_V_end_below_V0": sum(r["V_end"] < r["V0"] for r in rs),
                "n_left_envelope": sum(r["left_envelope"] for r in rs),
                "n_left_region": sum(r["left_region"] for r in rs),
                "fraction_V_dot_positive": float(np.mean([r["fraction_V_dot_positive"]
                                                           for r in rs])),
                "max_V_ratio": max((r["V_ratio"] or 0.0) for r in rs)}

    return {"gains": list(loop.gains), "variant": variant, "actuators": actuators,
            "near_manifold": near, "region": far,
            "summary": {"near_manifold": summary(near), "region": summary(far)}}


def local_vdot_matrix(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis",
                      mach_ref: float = NOMINAL_MACH, *, cdm: CdmModel | None = None,
                      region: OperatingRegion = REGION,
                      controller_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The exact local quadratic form of V_dot at the closed-loop equilibrium (ideal actuators).

    With x the state, e(x) the errors (a triangular change of coordinates with unit diagonal),
    ``A = df/dx`` and ``T = de/dx`` at the equilibrium x*, the error dynamics are
    ``e_dot ~ A_e (e - e*)`` with ``A_e = T A T^-1``, so near x* with e* = 0,
    ``V_dot ~ e^T A_e e``: negative definite only if the symmetric part of ``A_e`` is.

    Parameters
    ----------
    gains : 4 floats
    variant : {"thesis", "exact"}
    mach_ref : float
        Command (and trim) Mach number.
    cdm : CdmModel, optional
    region : OperatingRegion
    controller_options : dict, optional

    Returns
    -------
    dict
        ``equilibrium`` (state), ``equilibrium_errors`` (e*: non-zero for the fitted law),
        ``equilibrium_residual``, ``eigenvalues_A`` (linear stability of this 4-state loop),
        ``A_e``, ``symmetric_part_eigenvalues`` (angles in rad) and ``_deg`` (angle errors in
        degrees in V), ``V_dot_negative_definite`` / ``_deg``, ``worst_direction`` (unit error
        vector of the largest eigenvalue).
    """
    loop = ClosedLoop(gains, variant, cdm, region=region, controller_options=controller_options)
    a0 = nearest_trim_alpha(loop.cdm, mach_ref)

    def f(x):
        return loop.rhs(0.0, x, mach_ref)

    sc = np.array([1e-3, 1e-4, 1e-4, 1e-4])
    sol = fsolve(lambda z: f(z * sc) / sc, np.array([mach_ref, 0.0, a0, 0.0]) / sc, xtol=1e-13,
                 full_output=True)
    xs = sol[0] * sc
    res = f(xs)
    h = np.array([1e-6, 1e-7, 1e-7, 1e-7])
    a_mat = np.zeros((4, 4))
    t_mat = np.zeros((4, 4))
    for j in range(4):
        dx = np.zeros(4)
        dx[j] = h[j]
        a_mat[:, j] = (f(xs + dx) - f(xs - dx)) / (2.0 * h[j])
        t_mat[:, j] = (loop.errors(xs + dx, mach_ref)
                       - loop.errors(xs - dx, mach_ref)) / (2.0 * h[j])
    a_e = t_mat @ a_mat @ np.linalg.inv(t_mat)
    sym = 0.5 * (a_e + a_e.T)
    w = np.diag([1.0, DEG**-2, DEG**-2, DEG**-2])
    sym_deg = 0.5 * (w @ a_e + (w @ a_e).T)
    ev, vec = np.linalg.eigh(sym)
    ev_deg = np.linalg.eigvalsh(sym_deg)
    ea = np.linalg.eigvals(a_mat)
    ea = ea[np.argsort(-ea.real)]
    return {
        "gains": list(loop.gains), "variant": variant, "mach_ref": mach_ref,
        "equilibrium": xs.tolist(), "equilibrium_errors": loop.errors(xs, mach_ref).tolist(),
        "equilibrium_residual": float(np.max(np.abs(res / sc))),
        "eigenvalues_A": [[float(z.real), float(z.imag)] for z in ea],
        "linearly_stable": bool(ea[0].real < 0.0),
        "A_e": a_e.tolist(), "T": t_mat.tolist(),
        "symmetric_part_eigenvalues": [float(v) for v in ev],
        "symmetric_part_eigenvalues_deg": [float(v) for v in ev_deg],
        "V_dot_negative_definite": bool(ev[-1] < 0.0),
        "V_dot_negative_definite_deg": bool(ev_deg[-1] < 0.0),
        "worst_direction": vec[:, -1].tolist(),
    }
