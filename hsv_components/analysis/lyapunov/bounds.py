"""The bounding constants b1..b30 of the Lyapunov analysis sampled over D, and the bound
matrix of thesis Eq. 4.175--4.210 built from them.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np
from scipy.optimize import minimize

from ...design_model.cdm import CdmModel, coefficient_groups, compact_coefficients
from ...control.imc import DEFAULT_GAINS, ImcController
from .region import (ClosedLoop, FLAG_ALPHA_REF_CLAMPED, FLAG_ELEVATOR_OUT, FLAG_NOT_CONVERGED,
                     FLAG_PHI_SATURATED, OperatingRegion, REGION)


# ----------------------------------------------------------------------------------------
# The bounding constants b1..b30
# ----------------------------------------------------------------------------------------
class _Constant(NamedTuple):
    equation: str
    printed: str  # the term as the thesis prints it
    evaluated: str  # the term evaluated here (sign-corrected)
    error: str  # "M", "gamma", "alpha": the error on the right-hand side
    note: str


#: The thirty inequalities: equation, printed term, evaluated (sign-corrected) term, error.
CONSTANTS: dict[int, _Constant] = {
    1: _Constant("4.90", "c0(a,M) - c0(a_r,M)", "c0(a) - c0(a_r)", "alpha", ""),
    2: _Constant("4.91", "c1(a,M) phi cos a - c1(a_r,M) phi cos a_r",
                 "c1(a) phi cos a - c1(a_r) phi cos a_r", "alpha", ""),
    3: _Constant("4.92", "[c2 de - c2 de_z] + [c3 de^2 - c3 de_z^2]",
                 "-c2 (de - de_z) - c3 (de^2 - de_z^2)", "alpha",
                 "SIGN 4.89: M_dot has -c2 de - c3 de^2. "
                 "de - de_z = (de_psi - de_z) - K4 (Q - Q_r)/c10 depends on Q - Q_r (and on K4): "
                 "it does not vanish at alpha = alpha_r"),
    4: _Constant("4.100", "c5(a) - c5(a_r)", "c5(a) - c5(a_r) (c5 with t0 sin a + l0)", "alpha",
                 ""),
    5: _Constant("4.101", "c1(a)/M phi sin a - c1(a_r)/M phi sin a_r",
                 "c1(a)/M phi sin a - c1(a_r)/M phi sin a_r", "alpha", ""),
    6: _Constant("4.102", "-c6 de + c6 de_z", "+c6 (de - de_z)", "alpha",
                 "SIGN 4.99: gamma_dot has +c6 de. Depends on Q - Q_r through de"),
    7: _Constant("4.110", "c6 de - c6 de_psi", "-c6 (de - de_psi) = c6 K4 (Q - Q_r)/c10", "alpha",
                 "SIGN 4.109: alpha_dot has -c6 de. The term is exactly proportional to Q - Q_r "
                 "and independent of alpha - alpha_r"),
    8: _Constant("4.117", "-rho M v_s S p7 / m", "-rho M v_s S p7 / m", "M",
                 "d(-k p7)/dM; a non-zero constant at fixed M"),
    9: _Constant("4.118", "c6 de_z rho v_s S l1 / (2 m)", "-c6 de_z rho v_s S l1 / (2 m)", "M",
                 "SIGN 4.59 (z2 has -M c6 de_z). Dimensionally not "
                 "d(M c6 de_z)/dM = rho M v_s S l1 de_z / m"),
    10: _Constant("4.119", "-2 M c7 cos(gamma)", "-2 M c7 cos(gamma)", "M", "d(-M^2 c7 cos g)/dM"),
    11: _Constant("4.121", "-qbar S s3 / (m v_s)  [term of z1]", "-k s3", "M", ""),
    12: _Constant("4.121", "-c2 de_z  [term of z1]", "+c2 de_z", "M", "SIGN 4.58"),
    13: _Constant("4.121", "-c3 de_z^2  [term of z1]", "+c3 de_z^2", "M",
                  "SIGN 4.58. z1's fourth term, c4 sin(gamma), has no constant: 4.121 drops it"),
    14: _Constant("4.124", "-qbar S p7 / (m v_s)  [term of z2]", "-k p7", "M", ""),
    15: _Constant("4.124", "+M c6 de_z  [term of z2]", "-M c6 de_z", "M", "SIGN 4.59"),
    16: _Constant("4.124", "c4 cos(gamma)  [term of z2]", "c4 cos(gamma)", "gamma", ""),
    17: _Constant("4.124", "-M^2 c7 cos(gamma)  [term of z2]", "-M^2 c7 cos(gamma)", "M", ""),
    18: _Constant("4.126", "-qbar S s1/(m v_s) + qbar S p6/(m v_s)", "k (p6 - s1)", "M",
                  "the constant part of the denominator of 4.70"),
    19: _Constant("4.127", "-rho M v_s S s3 / m", "-rho M v_s S s3 / m", "M", "d(-k s3)/dM"),
    20: _Constant("4.128", "-rho M v_s S d1 de_z / m", "+rho M v_s S d1 de_z / m", "M",
                  "SIGN 4.58"),
    21: _Constant("4.129", "-rho M v_s S d2 de_z^2 / m", "+rho M v_s S d2 de_z^2 / m", "M",
                  "SIGN 4.58"),
    22: _Constant("4.130", "-rho M v_s S s1 / m + rho M v_s S p6 / m", "rho M v_s S (p6 - s1) / m",
                  "M", ""),
    23: _Constant("4.131", "-c4 sin(gamma)", "-c4 sin(gamma)", "gamma",
                  "vanishes at gamma = 0 only because gamma_r = 0"),
    24: _Constant("4.132", "M^2 c7 sin(gamma)", "M^2 c7 sin(gamma)", "gamma", "as b23"),
    25: _Constant("4.133", "-c4 cos(gamma)", "-c4 cos(gamma)", "gamma", ""),
    26: _Constant("4.157", "-M^-2 c1 phi sin a", "-M^-2 c1(a) phi sin a", "alpha",
                  "a function of alpha, not of alpha - alpha_r"),
    27: _Constant("4.158", "rho v_s S t1 phi sin a / m", "rho v_s S t1(a) phi sin a / m", "alpha",
                  "a function of alpha, not of alpha - alpha_r"),
    28: _Constant("4.159", "rho v_s S l1 de_psi / (2 m)", "rho v_s S l1 de_psi / (2 m)", "M",
                  "4.154 prints it with '-' (from -c6 de_psi in 4.75); SIGN 4.75 makes it '+', "
                  "as 4.159"),
    29: _Constant("4.160", "M^-2 c4 cos(gamma) + c7 cos(gamma)",
                  "M^-2 c4 cos(gamma) + c7 cos(gamma)", "M", ""),
    30: _Constant("4.161", "c4/M sin(gamma) - c7 M sin(gamma)", "(c4/M - c7 M) sin(gamma)", "gamma",
                  "as b23"),
}

#: The constants that can be defined at all (their term vanishes with its error), as derived in
#: the module docstring; :func:`bounding_constants` decides it numerically and the tests compare.
DEFINED_EXPECTED: tuple[int, ...] = (1, 2, 4, 5, 23, 24, 30)

_ERR_INDEX = {"M": 0, "gamma": 1, "alpha": 2}
_DEFINED_REL = 1e-6  # max |f| on the zero set / max |f| over D below which f "vanishes"
_E_TINY = 1e-9  # |e| below which a sample does not enter the ratios


def _sample_region(loop: ClosedLoop, n: int, seed: int) -> dict[str, np.ndarray]:
    """Seeded sample of D with the controller's signals (see :func:`bounding_constants`)."""
    reg = loop.region
    rng = np.random.default_rng(seed)
    groups = ("uniform", "mach_equals_ref", "gamma_zero", "alpha_equals_ref", "near_alpha_ref")
    cols = {k: [] for k in ("M", "Mr", "g", "a", "q", "ar", "qr", "de", "dz", "dpsi", "phi",
                            "flags", "group")}
    ctl = loop.controller
    h, eta, gr = loop.altitude_m, loop.eta, loop.gamma_ref
    for i in range(n):
        grp = i % len(groups)
        m = rng.uniform(*reg.mach)
        mr = rng.uniform(*reg.mach_ref)
        g = rng.uniform(*reg.gamma_rad)
        a = rng.uniform(*reg.alpha_rad)
        q = rng.uniform(*reg.q_rad_s)
        if grp == 1:
            mr = min(max(m, reg.mach_ref[0]), reg.mach_ref[1])
            m = mr
        elif grp == 2:
            g = 0.0 if reg.gamma_rad[0] <= 0.0 <= reg.gamma_rad[1] else g
        if grp in (3, 4):
            # alpha = alpha_r(M, gamma, alpha): fixed point (the moment cap makes alpha_r depend
            # on alpha); kept only where it converges inside D_alpha
            aa = a
            ok = False
            for _ in range(12):
                out = ctl.evaluate(m, g, aa, q, h, eta, mr, gr)
                if abs(out.alpha_ref_rad - aa) < 1e-13:
                    ok = True
                    break
                aa = out.alpha_ref_rad
            if ok and reg.alpha_rad[0] <= aa <= reg.alpha_rad[1]:
                if grp == 3:
                    a = aa
                else:
                    a = aa + rng.choice((-1.0, 1.0)) * 10.0 ** rng.uniform(-6.0, -2.5)
                    a = min(max(a, reg.alpha_rad[0]), reg.alpha_rad[1])
            else:
                grp = 0
        _append_point(loop, cols, m, mr, g, a, q, grp)
    return _finish_sample(loop, cols)


_COLUMNS = ("M", "Mr", "g", "a", "q", "ar", "qr", "de", "dz", "dpsi", "phi", "flags", "group")


def _append_point(loop: ClosedLoop, cols: dict, m, mr, g, a, q, grp) -> None:
    out = loop.controller.evaluate(m, g, a, q, loop.altitude_m, loop.eta, mr, loop.gamma_ref)
    for k, v in zip(_COLUMNS, (m, mr, g, a, q, out.alpha_ref_rad, out.q_ref_rad_s,
                               out.elevator_cmd_rad, out.delta_e_zeta_rad, out.delta_e_psi_rad,
                               out.fuel_air_ratio_cmd, out.flags, grp)):
        cols[k].append(v)


def _finish_sample(loop: ClosedLoop, cols: dict) -> dict[str, np.ndarray]:
    h, eta = loop.altitude_m, loop.eta
    s = {k: np.array(v) for k, v in cols.items()}
    s["flags"] = s["flags"].astype(np.int64)
    s["group"] = s["group"].astype(np.int64)
    # CDM quantities at alpha and at alpha_r
    ca = np.array([compact_coefficients(loop.cdm, m, h, a, eta) for m, a in zip(s["M"], s["a"])])
    cr = np.array([compact_coefficients(loop.cdm, m, h, a, eta) for m, a in zip(s["M"], s["ar"])])
    s["c_a"], s["c_ar"] = ca.reshape(-1, 11), cr.reshape(-1, 11)
    s["t1_a"] = np.array([coefficient_groups(loop.cdm.coefficients, a, eta)[8] for a in s["a"]])
    return s


def _point_ratio(loop: ClosedLoop, kk: int, z: np.ndarray) -> float:
    """|f_k / e_k| at the point z = (M, M_r, gamma, alpha, Q) clipped to D (0 where |e| tiny)."""
    reg = loop.region
    lo = (reg.mach[0], reg.mach_ref[0], reg.gamma_rad[0], reg.alpha_rad[0], reg.q_rad_s[0])
    hi = (reg.mach[1], reg.mach_ref[1], reg.gamma_rad[1], reg.alpha_rad[1], reg.q_rad_s[1])
    m, mr, g, a, q = (min(max(float(v), l_), h_) for v, l_, h_ in zip(z, lo, hi))
    cols = {k: [] for k in _COLUMNS}
    _append_point(loop, cols, m, mr, g, a, q, 0)
    f, e = _terms(loop, _finish_sample(loop, cols))[kk]
    return float(abs(f[0] / e[0])) if abs(e[0]) > _E_TINY else 0.0


def _refine_sup(loop: ClosedLoop, kk: int, s: Mapping[str, np.ndarray], ratio: np.ndarray,
                idx: np.ndarray, starts: int) -> float:
    """Local maximisation (Nelder-Mead) of |f_k/e_k| from the best sample points."""
    reg = loop.region
    scale = np.array([np.ptp(reg.mach), np.ptp(reg.mach_ref), np.ptp(reg.gamma_rad),
                      np.ptp(reg.alpha_rad), np.ptp(reg.q_rad_s)])
    best = 0.0
    for j in idx[np.argsort(-ratio)[:starts]]:
        z0 = np.array([s["M"][j], s["Mr"][j], s["g"][j], s["a"][j], s["q"][j]])
        res = minimize(lambda u: -_point_ratio(loop, kk, z0 + u * scale), np.zeros(5),
                       method="Nelder-Mead",
                       options={"initial_simplex": np.vstack([np.zeros(5), 0.02 * np.eye(5)]),
                                "maxfev": 250, "xatol": 1e-7, "fatol": 1e-12})
        best = max(best, -float(res.fun))
    return best


def _terms(loop: ClosedLoop,
           s: Mapping[str, np.ndarray]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """(f_k, e_k) arrays of the thirty inequalities (sign-corrected terms) over a sample."""
    cdm = loop.cdm
    veh, co = cdm.vehicle, cdm.coefficients
    _, _, rho, vs = cdm.atmosphere_state(loop.altitude_m)
    s_m = veh.reference_area_m2_m / veh.mass_kg_m  # S / m
    f = loop.fits
    m, g, a = s["M"], s["g"], s["a"]
    ca, cr = s["c_a"], s["c_ar"]
    de, dz, dpsi, phi = s["de"], s["dz"], s["dpsi"], s["phi"]
    c = [ca[:, i] for i in range(11)]
    k = 0.5 * rho * (m * vs) ** 2 * s_m / vs  # qbar S / (m v_s)
    rmvs = rho * m * vs * s_m  # rho M v_s S / m  = dk/dM
    e_m = m - s["Mr"]
    e_g = g - loop.gamma_ref
    e_a = a - s["ar"]
    c4, c7 = c[4], c[7]
    cg, sg = np.cos(g), np.sin(g)
    out = {
        1: (ca[:, 0] - cr[:, 0], e_a),
        2: (ca[:, 1] * phi * np.cos(a) - cr[:, 1] * phi * np.cos(s["ar"]), e_a),
        3: (-c[2] * (de - dz) - c[3] * (de * de - dz * dz), e_a),
        4: (ca[:, 5] - cr[:, 5], e_a),
        5: (ca[:, 1] / m * phi * np.sin(a) - cr[:, 1] / m * phi * np.sin(s["ar"]), e_a),
        6: (c[6] * (de - dz), e_a),
        7: (-c[6] * (de - dpsi), e_a),
        8: (-rmvs * f.p7, e_m),
        9: (-c[6] * dz * rho * vs * s_m * co.cl_de / 2.0, e_m),
        10: (-2.0 * m * c7 * cg, e_m),
        11: (-k * f.s3, e_m),
        12: (c[2] * dz, e_m),
        13: (c[3] * dz * dz, e_m),
        14: (-k * f.p7, e_m),
        15: (-m * c[6] * dz, e_m),
        16: (c4 * cg, e_g),
        17: (-m * m * c7 * cg, e_m),
        18: (k * (f.p6 - f.s1), e_m),
        19: (-rmvs * f.s3, e_m),
        20: (rmvs * co.cd_de * dz, e_m),
        21: (rmvs * co.cd_de2 * dz * dz, e_m),
        22: (rmvs * (f.p6 - f.s1), e_m),
        23: (-c4 * sg, e_g),
        24: (m * m * c7 * sg, e_g),
        25: (-c4 * cg, e_g),
        26: (-c[1] * phi * np.sin(a) / (m * m), e_a),
        27: (rho * vs * s_m * s["t1_a"] * phi * np.sin(a), e_a),
        28: (rho * vs * s_m * co.cl_de * dpsi / 2.0, e_m),
        29: (c4 * cg / (m * m) + c7 * cg, e_m),
        30: ((c4 / m - c7 * m) * sg, e_g),
    }
    return {kk: (np.asarray(v[0], dtype=float) * np.ones_like(m), np.asarray(v[1], dtype=float))
            for kk, v in out.items()}


def _mean_value_bounds(loop: ClosedLoop, s: Mapping[str, np.ndarray]) -> dict[int, float]:
    """Upper bounds of the defined constants by the mean value theorem (certificates).

    For ``f = g(a) - g(a_r)`` (times phi for b2, b5), ``|f/e| <= max |g'| (x phi_max)`` over
    the convex hull of alpha and the sampled alpha_r, on a grid of M (33) x alpha (601); for
    the gamma terms the closed forms ``c4`` (b23), ``max M^2 c7`` (b24),
    ``max |c4/M - c7 M|`` (b30).  The sampled value lies between 0.5x and 1x of these when
    the sample is dense (tested).
    """
    reg = loop.region
    cdm, h, eta = loop.cdm, loop.altitude_m, loop.eta
    a_lo = min(reg.alpha_rad[0], float(np.min(s["ar"])))
    a_hi = max(reg.alpha_rad[1], float(np.max(s["ar"])))
    alphas = np.linspace(a_lo, a_hi, 601)
    machs = np.linspace(reg.mach[0], reg.mach[1], 33)
    phi_max = float(np.max(np.abs(s["phi"])))
    slopes = {1: 0.0, 2: 0.0, 4: 0.0, 5: 0.0}
    c4 = c7 = 0.0
    m2c7 = b30 = 0.0
    for m in machs:
        c = np.array([compact_coefficients(cdm, m, h, a, eta) for a in alphas])
        da = np.diff(alphas)
        for k, g in ((1, c[:, 0]), (2, c[:, 1] * np.cos(alphas)), (4, c[:, 5]),
                     (5, c[:, 1] / m * np.sin(alphas))):
            slopes[k] = max(slopes[k], float(np.max(np.abs(np.diff(g) / da))))
        c4, c7 = float(c[0, 4]), float(c[0, 7])
        m2c7 = max(m2c7, m * m * c7)
        b30 = max(b30, abs(c4 / m - c7 * m))
    # the grid slope is a chord slope; 1 % covers its difference from the true max |g'|
    return {1: 1.01 * slopes[1], 2: 1.01 * slopes[2] * phi_max, 4: 1.01 * slopes[4],
            5: 1.01 * slopes[5] * phi_max, 23: c4, 24: m2c7, 30: b30}


def value_stats(x: np.ndarray) -> dict[str, float]:
    """Smallest, largest and largest absolute value of an array.

    Parameters
    ----------
    x : numpy.ndarray
        The values, not empty.

    Returns
    -------
    dict of str to float
        ``min``, ``max`` and ``max_abs``.
    """
    return {"min": float(np.min(x)), "max": float(np.max(x)), "max_abs": float(np.max(np.abs(x)))}


def bounding_constants(gains: Sequence[float] = DEFAULT_GAINS, variant: str = "thesis", *,
                       cdm: CdmModel | None = None, region: OperatingRegion = REGION,
                       n_samples: int = 6000, seed: int = 4590, refine: int = 4,
                       controller_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Numerical estimates of the bounding constants b1..b30 of thesis Eq. 4.90--4.161.

    Parameters
    ----------
    gains : 4 floats
        (K1, K2, K3, K4) [1/s] of the controller whose signals enter the terms.
    variant : {"thesis", "exact"}
        Controller variant.
    cdm : CdmModel, optional
        Default the fitted CDM.
    region : OperatingRegion
        D.
    n_samples : int
        Sample size (a fifth each: uniform, M = M_r, gamma = 0, alpha = alpha_r, alpha within
        1e-6 .. 3e-3 rad of alpha_r).
    seed : int
        Seed of the sample (the result is a deterministic function of the arguments).
    refine : int
        For each defined constant, local maximisations (Nelder-Mead over the five coordinates
        of D, 250 evaluations each) of |f/e| started from this many best sample points; 0: the
        sample supremum only.
    controller_options : dict, optional
        Further controller arguments.

    Returns
    -------
    dict
        ``constants``: ``{"b1": {...}, ...}`` with ``equation``, ``printed``, ``evaluated``,
        ``error``, ``note``, ``defined``, ``value`` (sup |f/e| over the sample and the
        refinement, None if not defined), ``value_sample`` (the sample's alone),
        ``signed_interval``, ``signed_feasible``, ``term_range`` (min/max/max_abs of f over D),
        ``max_abs_at_zero_error``, ``zero_set_samples``, ``edge_surrogate``, ``upper_bound``
        (defined constants: a mean-value-theorem certificate >= the true supremum, see
        :func:`_mean_value_bounds`; None otherwise), ``reason``; ``defined`` and
        ``not_defined`` (lists of k); ``sample`` (sizes, fraction of samples with phi saturated,
        alpha_r clamped, the elevator command beyond +-15 deg, the fixed point not converged;
        ranges of the errors); ``gains``, ``variant``, ``region``.
    """
    loop = ClosedLoop(gains, variant, cdm, region=region, controller_options=controller_options)
    s = _sample_region(loop, int(n_samples), int(seed))
    terms = _terms(loop, s)
    e_all = {"M": s["M"] - s["Mr"], "gamma": s["g"] - loop.gamma_ref, "alpha": s["a"] - s["ar"]}
    e_max = {"M": region.to_dict()["max_abs_mach_error"],
             "gamma": max(abs(region.gamma_rad[0] - loop.gamma_ref),
                          abs(region.gamma_rad[1] - loop.gamma_ref)),
             "alpha": float(np.max(np.abs(e_all["alpha"])))}
    certified = _mean_value_bounds(loop, s)
    consts: dict[str, Any] = {}
    defined, not_defined = [], []
    for kk, (fk, ek) in terms.items():
        meta = CONSTANTS[kk]
        zero = np.abs(ek) < 1e-13
        fmax = float(np.max(np.abs(fk)))
        fz = float(np.max(np.abs(fk[zero]))) if zero.any() else math.nan
        is_def = bool(zero.any() and fz <= _DEFINED_REL * max(fmax, 1e-300))
        use = np.abs(ek) > _E_TINY
        r = fk[use] / ek[use]
        pos, neg = ek[use] > 0.0, ek[use] < 0.0
        lo = float(np.max(r[pos])) if pos.any() else -math.inf
        hi = float(np.min(r[neg])) if neg.any() else math.inf
        sup_sample = float(np.max(np.abs(r))) if is_def else None
        value = sup_sample
        if is_def and refine > 0:
            value = max(sup_sample,
                        _refine_sup(loop, kk, s, np.abs(r), np.flatnonzero(use), refine))
        entry = {
            "equation": meta.equation, "printed": meta.printed, "evaluated": meta.evaluated,
            "error": meta.error, "note": meta.note, "defined": is_def,
            "value": value, "value_sample": sup_sample,
            "signed_interval": [lo, hi], "signed_feasible": bool(is_def and lo <= hi),
            "term_range": value_stats(fk), "max_abs_at_zero_error": fz,
            "zero_set_samples": int(zero.sum()),
            "edge_surrogate": fmax / e_max[meta.error],
            "upper_bound": certified.get(kk),
            "reason": (f"vanishes with {meta.error} - {meta.error}_r; "
                       f"value = sup |f/e| over the sample"
                       if is_def else
                       f"does not vanish where {meta.error} - {meta.error}_r = 0 (max |term| there "
                       f"{fz:.3g}, term range [{float(np.min(fk)):.3g}, {float(np.max(fk)):.3g}]): "
                       f"no finite constant satisfies the inequality"),
        }
        consts[f"b{kk}"] = entry
        (defined if is_def else not_defined).append(kk)
    fl = s["flags"]
    sample = {
        "n": int(len(s["M"])),
        "groups": {g: int(np.sum(s["group"] == i)) for i, g in enumerate(
            ("uniform", "mach_equals_ref", "gamma_zero", "alpha_equals_ref", "near_alpha_ref"))},
        "phi_saturated_fraction": float(np.mean((fl & FLAG_PHI_SATURATED) != 0)),
        "alpha_ref_clamped_fraction": float(np.mean((fl & FLAG_ALPHA_REF_CLAMPED) != 0)),
        "elevator_beyond_limits_fraction": float(np.mean((fl & FLAG_ELEVATOR_OUT) != 0)),
        "fixed_point_not_converged": int(np.sum((fl & FLAG_NOT_CONVERGED) != 0)),
        "error_ranges": {"M": value_stats(e_all["M"]), "gamma_rad": value_stats(e_all["gamma"]),
                         "alpha_rad": value_stats(e_all["alpha"]), "q_rad_s": value_stats(s["q"] - s["qr"])},
        "alpha_ref_rad": value_stats(s["ar"]), "error_maxima_used_for_edge": e_max,
    }
    return {"gains": list(loop.gains), "variant": variant, "region": region.to_dict(),
            "controller": _controller_summary(loop.controller), "constants": consts,
            "defined": defined, "not_defined": not_defined, "sample": sample, "seed": int(seed)}


def _controller_summary(ctl: ImcController) -> dict[str, Any]:
    return {"gains": list(ctl.gains), "variant": ctl.variant,
            "saturation_aware": ctl.saturation_aware, "moment_cap_deg": ctl.moment_cap_deg,
            "phi_limits": list(ctl.phi_limits),
            "alpha_ref_limits_rad": list(ctl.alpha_ref_limits_rad)}


# ----------------------------------------------------------------------------------------
# The bound matrix 4.175--4.210
# ----------------------------------------------------------------------------------------
MATRIX_POLICIES = ("zero", "edge")


def matrix_constants(constants: Mapping[str, Any], policy: str = "zero") -> dict[int, float]:
    """The thirty numbers entering the bound matrix under a policy for the undefined ones.

    Parameters
    ----------
    constants : dict
        :func:`bounding_constants` result (or its ``"constants"`` entry).
    policy : {"zero", "edge"}
        ``"zero"``: undefined constants are 0 (the matrix with the defined constants only);
        ``"edge"``: undefined constants are their ``edge_surrogate``.

    Returns
    -------
    dict
        ``{k: b_k}`` for k = 1..30.
    """
    if policy not in MATRIX_POLICIES:
        raise ValueError(f"policy={policy!r} is not allowed: choose one of {MATRIX_POLICIES}")
    c = constants.get("constants", constants)
    out = {}
    for kk in range(1, 31):
        e = c[f"b{kk}"]
        if e["defined"]:
            out[kk] = float(e["value"])
        else:
            out[kk] = 0.0 if policy == "zero" else float(e["edge_surrogate"])
    return out


def bound_matrix(gains: Sequence[float], b: Mapping[int, float]) -> np.ndarray:
    """The bound matrix of thesis Eq. 4.175--4.210, transcribed literally.

    Parameters
    ----------
    gains : 4 floats
        (K1, K2, K3, K4) [1/s].
    b : mapping k -> b_k
        All thirty constants (see :func:`matrix_constants`).

    Returns
    -------
    ndarray (4, 4)
        Symmetric; order (M, gamma, alpha, Q).  Entries not listed by the thesis are 0.

    Notes
    -----
    ``D = -K1 + b11 + b12 + b13 + b18`` is the thesis's bound on the (denominator of alpha_r) /
    (M - M_r); it appears in denominators.  The M-alpha coupling ``(b1 + b2 + b3)/2`` of 4.95 is
    put by the thesis at (2, 1), the M-gamma position (4.176); transcribed as printed.  4.202
    starts with "=", read as "+".
    """
    k1, k2, k3, k4 = (float(v) for v in gains)
    missing = [kk for kk in range(1, 31) if kk not in b]
    if missing:
        raise ValueError(f"b lacks constants {missing}: all of b1..b30 are needed")
    bb = {kk: float(b[kk]) for kk in range(1, 31)}
    if not all(math.isfinite(v) for v in bb.values()):
        raise ValueError("b has non-finite entries: choose a policy for the undefined constants")
    b123 = bb[1] + bb[2] + bb[3]
    b456 = bb[4] + bb[5] + bb[6]
    b810 = bb[8] + bb[10]
    b14 = bb[14] + bb[15] + bb[17]
    b19 = bb[19] + bb[20] + bb[21] + bb[22]
    b2324 = bb[23] + bb[24]
    b7, b9, b16, b25 = bb[7], bb[9], bb[16], bb[25]
    b26, b27, b28, b29, b30 = bb[26], bb[27], bb[28], bb[29], bb[30]
    d = -k1 + bb[11] + bb[12] + bb[13] + bb[18]
    d2 = d * d
    m = np.zeros((4, 4))
    m[0, 0] = -k1  # 4.175
    m[1, 0] = m[0, 1] = b123 / 2.0  # 4.176-4.177
    m[1, 1] = -k2  # 4.178
    m[0, 2] = m[2, 0] = (  # 4.179-4.184
        -b810 * (4.0 * k1**2 - 30.0 * k1 * b123 - k1 * b9) / (2.0 * d)
        + k1**2 * (b16 - 8.0 * k2) / (32.0 * d2) - k1**2 * b14 / (8.0 * d2)
        - 4.0 * k1**2 * b14 * b19 / (2.0 * d2)
        + 15.0 * k1 * b123 * b14 * b19 / d2
        + 8.0 * k2 * d / (32.0 * d2))
    m[1, 2] = m[2, 1] = (  # 4.185-4.195
        b456 / 2.0 - (4.0 * k1 * k2 - 15.0 * k2 * b123) / (8.0 * d)
        - 4.0 * k1**2 * (8.0 * k2 + b16) * b19 / (2.0 * d2)
        + 15.0 * k1 * (8.0 * k2 + b16) * b19 * b123 / (2.0 * d2)
        - 15.0 * (8.0 * k2 + b16) * b19 * b123 / (8.0 * d2)
        + 15.0 * k2 * b2324 * d / (8.0 * d2)
        - 15.0 * b456 * b2324 * d / (8.0 * d2)
        + 225.0 * k2 * b25 * (-8.0 * k2 + b16) / (32.0 * d2)
        - 225.0 * b25 * b456 * (-8.0 * k2 + b16) / (32.0 * d2)
        + 15.0 * k2 * b25 * b14 / (8.0 * d2)
        - 15.0 * b25 * b456 * b14 / (8.0 * d2))
    m[2, 2] = (  # 4.196-4.200
        -k3 + b7 - (15.0 * b810 * b123**2 + b9 * b123) / (2.0 * d)
        - k1 * (b16 - 8.0 * k2) * b123 / (32.0 * d2) + k1 * b14 * b123 / (8.0 * d2)
        - 15.0 * b123**2 * b14 * b19 / (2.0 * d2)
        - b123 * 15.0 * b26 + k1 * b26 + 120.0 * k1 * b27 * b123
        + 225.0 * b27 * b123**2 - 60.0 * b28 * b123**2 - 4.0 * b29 * b123)
    m[0, 3] = m[3, 0] = ((-60.0 * k1**2 * b27 - 16.0 * k1**2 * b28) / 2.0  # 4.201-4.203
                         + 60.0 * k1 * b28 * b123 + 4.0 * k1 * b29 / 2.0)
    m[1, 3] = m[3, 1] = -225.0 * k2**2 * b30 / 2.0 + 225.0 * k2 * b30 * b456  # 4.204-4.205
    m[2, 3] = m[3, 2] = (  # 4.206-4.209
        0.5 - (b123 * 15.0 * b26 + k1 * b26 + 120.0 * k1 * b27 * b123) / 2.0
        + (225.0 * b27 * b123**2 - 60.0 * b28 * b123**2 - 4.0 * b29 * b123) / 2.0
        - 225.0 * b30 * b456**2 / 2.0 - (k3**2 - k3 * b7) / 2.0)
    m[3, 3] = -k4 - k3  # 4.210
    return m
