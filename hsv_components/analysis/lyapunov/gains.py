"""The gains checked against the bound matrix: the check of one gain set and the searches over
a grid of gains.
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from ...design_model.cdm import CdmModel
from ...control.imc import routh_check
from ...thesis import NOMINAL_MACH, SCENARIO_MACH_COMMANDS
from .region import default_cdm, scenario_trims_for
from .bounds import MATRIX_POLICIES, bound_matrix, bounding_constants, matrix_constants
from .vdot import local_vdot_matrix


def _matrix_summary(gains, b) -> dict[str, Any]:
    mat = bound_matrix(gains, b)
    ev = np.linalg.eigvalsh(0.5 * (mat + mat.T))
    d = -float(gains[0]) + b[11] + b[12] + b[13] + b[18]
    return {"matrix": mat.tolist(), "eigenvalues": [float(v) for v in ev],
            "max_eigenvalue": float(ev[-1]), "negative_definite": bool(ev[-1] < 0.0),
            "symmetric": bool(np.array_equal(mat, mat.T)), "denominator_D": d}


def _routh_margins(gains, cdm: CdmModel) -> dict[str, Any]:
    out = {}
    for mach, tr in scenario_trims_for(cdm).items():
        r = routh_check(gains, cdm, tr.mach, tr.altitude_m, trim=tr)
        out[f"{mach:g}"] = {"a2_minus_K2": r["margin"], "stable": r["stable"],
                            "max_real_part": r["max_real_part"]}
    return {"per_mach": out, "stable_everywhere": all(v["stable"] for v in out.values())}


def check_gains(gains: Sequence[float], constants: Mapping[str, Any] | None = None, *,
                variant: str = "thesis", policy: str = "zero", cdm: CdmModel | None = None,
                n_samples: int = 6000, seed: int = 4590, linear: bool = True) -> dict[str, Any]:
    """The thesis's gain test: is the bound matrix (4.175--4.210) negative definite?

    Parameters
    ----------
    gains : 4 floats
        (K1, K2, K3, K4) [1/s].
    constants : dict, optional
        :func:`bounding_constants` result; default: computed for these gains and variant (the
        b's depend on the gains through the controller's signals).
    variant : {"thesis", "exact"}
        Used when ``constants`` is computed here.
    policy : {"zero", "edge"}
        The policy of the top-level entries; both are always reported under ``"policies"``.
    cdm : CdmModel, optional
    n_samples, seed : int
        Passed to :func:`bounding_constants` when ``constants`` is computed here.
    linear : bool
        Also report the reduced Routh check (:func:`~hsv_components.control.imc.routh_check`)
        at the scenario trims, the truth the matrix should agree with.

    Returns
    -------
    dict
        ``gains``, ``policy``, ``matrix``, ``eigenvalues`` (ascending), ``max_eigenvalue``,
        ``negative_definite``, ``symmetric``, ``denominator_D``, ``policies`` (the same per
        policy), ``constants_gains`` (the gains the b's were computed with) and ``linear``.
    """
    if policy not in MATRIX_POLICIES:
        raise ValueError(f"policy={policy!r} is not allowed: choose one of {MATRIX_POLICIES}")
    cdm = cdm if cdm is not None else default_cdm()
    if constants is None:
        constants = bounding_constants(gains, variant, cdm=cdm, n_samples=n_samples, seed=seed)
    pol = {p: _matrix_summary(gains, matrix_constants(constants, p)) for p in MATRIX_POLICIES}
    out = {"gains": [float(v) for v in gains], "policy": policy, **pol[policy], "policies": pol,
           "constants_gains": constants.get("gains")}
    if linear:
        out["linear"] = _routh_margins(gains, cdm)
    return out


#: Gain grid of :func:`gain_search`: each of K1..K4 over these values [1/s] (2401 sets): a
#: factor-of-two ladder from 1/4 to 16, which spans the thesis's Table 4.3 (1, 7, 1, 4) and the
#: project's defaults (1, 1, 1, 4) with a decade of room either way.
GAIN_GRID: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)


def gain_search(constants: Mapping[str, Any], values: Sequence[float] = GAIN_GRID, *,
                policy: str = "zero", cdm: CdmModel | None = None, top: int = 10,
                linear: bool = True, local: bool = True,
                local_mach: float = NOMINAL_MACH) -> dict[str, Any]:
    """Grid search over K1..K4 for a negative definite bound matrix.

    Parameters
    ----------
    constants : dict
        :func:`bounding_constants` result; the b's are held fixed over the grid (the thesis
        treats them as gain-independent; :func:`lyapunov_report` re-checks the best set with
        its own b's).
    values : floats
        Grid values of each gain [1/s].
    policy : {"zero", "edge"}
    cdm : CdmModel, optional
        For the linear check of the gain sets found.
    top : int
        How many sets (most negative largest eigenvalue first) to return.
    linear : bool
        Also run the reduced Routh check on the sets found.
    local : bool
        Also compute the exact local quadratic form of V_dot (:func:`local_vdot_matrix`, the
        constants' variant, at ``local_mach``) for *every* negative definite set.
    local_mach : float
        Equilibrium of the local check.

    Returns
    -------
    dict
        ``grid``, ``policy``, ``n_candidates``, ``n_negative_definite``, ``found`` (list of
        ``{"gains", "max_eigenvalue", "linear"...}``), ``best`` (or None), and, with ``linear``,
        ``n_found_linearly_unstable``: how many of the *returned* sets the Routh check calls
        unstable (a negative definite matrix that certifies an unstable loop is no bound);
        with ``local``, ``local_check``: of all negative definite sets, how many have an
        indefinite exact local V_dot form (``n_local_vdot_indefinite``: the matrix claims
        V_dot < 0 where it is not) and how many are linearly unstable.
    """
    b = matrix_constants(constants, policy)
    vals = [float(v) for v in values]
    rows = []
    n = 0
    for k1 in vals:
        for k2 in vals:
            for k3 in vals:
                for k4 in vals:
                    n += 1
                    mat = bound_matrix((k1, k2, k3, k4), b)
                    ev = np.linalg.eigvalsh(mat)
                    if ev[-1] < 0.0:
                        rows.append(([k1, k2, k3, k4], float(ev[-1])))
    rows.sort(key=lambda r: r[1])
    cdm = cdm if cdm is not None else default_cdm()
    found = []
    for g, mx in rows[:max(0, int(top))]:
        item = {"gains": g, "max_eigenvalue": mx}
        if linear:
            item["linear"] = _routh_margins(g, cdm)
        found.append(item)
    out = {"grid": vals, "policy": policy, "n_candidates": n, "n_negative_definite": len(rows),
           "found": found, "best": found[0] if found else None,
           "constants_gains": constants.get("gains")}
    if linear:
        out["n_found_linearly_unstable"] = sum(not f["linear"]["stable_everywhere"] for f in found)
    if local and rows:
        # is the "certified" V_dot really negative near the equilibrium? (exact local form)
        variant = constants.get("variant", "thesis")
        lv = [local_vdot_matrix(g, variant, local_mach, cdm=cdm) for g, _ in rows]
        out["local_check"] = {
            "mach_ref": local_mach, "variant": variant,
            "n_local_vdot_indefinite": sum(not r["V_dot_negative_definite"] for r in lv),
            "n_linearly_unstable": sum(not r["linearly_stable"] for r in lv),
            "n_checked": len(lv)}
    return out


def local_gain_search(values: Sequence[float] = GAIN_GRID, variant: str = "exact", *,
                      mach_refs: Sequence[float] = (NOMINAL_MACH, SCENARIO_MACH_COMMANDS[2], SCENARIO_MACH_COMMANDS[1]), cdm: CdmModel | None = None,
                      top: int = 10) -> dict[str, Any]:
    """Grid search over K1..K4 for gains making V_dot *really* negative definite near the manifold.

    The exact local quadratic form of V_dot (:func:`local_vdot_matrix`) is computed at the first
    of ``mach_refs`` for every set of the grid; the sets where it is negative definite are then
    checked at the others.  This is what a correct local version of the thesis's test would find.

    Parameters
    ----------
    values : floats
        Grid values of each gain [1/s].
    variant : {"thesis", "exact"}
        Controller variant (with "thesis" the equilibrium is not at e = 0, see
        :func:`local_vdot_matrix`).
    mach_refs : floats
        Equilibria (trim Machs) checked.
    cdm : CdmModel, optional
    top : int
        How many sets (most negative largest eigenvalue first) to return.

    Returns
    -------
    dict
        ``n_candidates``, ``n_linearly_stable`` (this 4-state loop, ideal actuators, first Mach),
        ``n_negative_definite`` (rad) and ``n_negative_definite_deg`` (angle errors in degrees),
        both at the first Mach; ``n_negative_definite_all_machs``; ``found`` (the best sets with
        their largest eigenvalue per Mach), ``best`` (or None).
    """
    cdm = cdm if cdm is not None else default_cdm()
    vals = [float(v) for v in values]
    m0 = float(mach_refs[0])
    rows = []
    n = n_st = n_deg = 0
    for k1 in vals:
        for k2 in vals:
            for k3 in vals:
                for k4 in vals:
                    n += 1
                    r = local_vdot_matrix((k1, k2, k3, k4), variant, m0, cdm=cdm)
                    n_st += r["linearly_stable"]
                    n_deg += r["V_dot_negative_definite_deg"]
                    if r["V_dot_negative_definite"]:
                        rows.append(([k1, k2, k3, k4], r["symmetric_part_eigenvalues"][-1]))
    rows.sort(key=lambda r: r[1])
    found = []
    for g, mx in rows:
        per = {f"{m0:g}": mx}
        for m in mach_refs[1:]:
            per[f"{float(m):g}"] = local_vdot_matrix(g, variant, float(m), cdm=cdm)[
                "symmetric_part_eigenvalues"][-1]
        found.append({"gains": g, "max_eigenvalue": per,
                      "all_negative": all(v < 0.0 for v in per.values())})
    good = [f for f in found if f["all_negative"]]
    return {"grid": vals, "variant": variant, "mach_refs": [float(m) for m in mach_refs],
            "n_candidates": n, "n_linearly_stable": int(n_st), "n_negative_definite": len(rows),
            "n_negative_definite_deg": int(n_deg), "n_negative_definite_all_machs": len(good),
            "found": found[:max(0, int(top))], "best": good[0] if good else None}
