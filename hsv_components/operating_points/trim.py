"""Trim of the truth model (and of any model with the same ``f(t, x, u)``).

At a flight condition (Mach or V, h, gamma) find alpha, delta_e, phi and the static
bending deflections eta_i such that every state derivative of Eq. 2.1--2.6 vanishes
with Q = 0 and eta_dot = 0 (a steady climb/descent at constant V along gamma; h changes
at V sin gamma, which is the only non-zero derivative when gamma != 0).

The unknowns are bounded by the input limits (thesis Table 2.1) and the alpha
envelope (Table 2.2).  A condition whose trim would need an input beyond its limit
is untrimmable: :class:`~hsv_components.errors.TrimError` says which input, the value
it ran to and the limit.  Nothing is clipped.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from ..errors import HsvError, OutOfDomainError, TrimError
from ..state import N_STATES, StateIndex
from ..physics.truth_model import TruthModel, TruthModelLoads

_S = StateIndex
#: residual tolerance of a converged trim: |V_dot|/g, |gamma_dot| V/g, |Q_dot| I/(m g L)
#: and |eta_dot_dot|/omega^2 in metres, all below this
TRIM_TOLERANCE = 1e-9


@dataclass(frozen=True)
class TrimResult:
    """A converged trim (SI)."""

    mach: float
    altitude_m: float
    gamma_rad: float
    velocity_m_s: float
    alpha_rad: float
    elevator_rad: float
    fuel_air_ratio: float
    eta_m: tuple[float, float, float]
    state: np.ndarray = field(repr=False)
    input: np.ndarray = field(repr=False)
    residual: np.ndarray = field(repr=False)
    loads: TruthModelLoads = field(repr=False)
    evaluations: int = 0
    wall_time_s: float = 0.0

    def to_dict(self) -> dict:
        """JSON-able summary in SI and in the thesis's units."""
        from ..units import DEG, FT
        return {
            "mach": self.mach, "altitude_m": self.altitude_m, "altitude_ft": self.altitude_m / FT,
            "gamma_deg": self.gamma_rad / DEG, "velocity_m_s": self.velocity_m_s,
            "velocity_ft_s": self.velocity_m_s / FT,
            "alpha_deg": self.alpha_rad / DEG, "elevator_deg": self.elevator_rad / DEG,
            "fuel_air_ratio": self.fuel_air_ratio, "eta_m": list(self.eta_m),
            "thrust_N_m": self.loads.thrust_N_m, "lift_N_m": self.loads.lift_N_m,
            "drag_N_m": self.loads.drag_N_m, "dynamic_pressure_Pa": self.loads.dynamic_pressure_Pa,
            "cowl_lip_x_m": self.loads.cowl_lip_x_m, "choking_ratio": self.loads.choking_ratio,
            "residual": {name: float(v) for name, v in zip(_RESIDUAL_NAMES, self.residual)},
            "evaluations": self.evaluations, "wall_time_s": self.wall_time_s,
        }


_RESIDUAL_NAMES = ("velocity_dot_m_s2", "alpha_dot_rad_s", "pitch_rate_dot_rad_s2", "altitude_dot_m_s",
                   "pitch_angle_dot_rad_s", "eta1_dot_m_s", "eta1_ddot_m_s2", "eta2_dot_m_s",
                   "eta2_ddot_m_s2", "eta3_dot_m_s", "eta3_ddot_m_s2")


def trim(model: TruthModel, *, mach: float | None = None, velocity_m_s: float | None = None,
         altitude_m: float, gamma_rad: float = 0.0, guess: TrimResult | None = None) -> TrimResult:
    """Trim ``model`` at (Mach or V, h, gamma).

    Parameters
    ----------
    model : TruthModel
    mach, velocity_m_s : float
        Exactly one of them.
    altitude_m : float
        Geometric altitude [m].
    gamma_rad : float
        Flight-path angle [rad].
    guess : TrimResult, optional
        Starting point (e.g. a neighbouring trim).

    Returns
    -------
    TrimResult

    Raises
    ------
    TrimError
        If no trim within the input limits and the alpha envelope exists or was found;
        the message names the limiting quantity.  Its attributes say it without parsing:
        ``bounds``, the unknowns the solver ended on a bound of, as
        ``(name, "lower" | "upper", value, lower, upper)``; ``model_error``, the last
        :class:`~hsv_components.errors.OutOfDomainError` met on the way (e.g. thermal
        choking) or None; ``scaled_residual``.
    OutOfDomainError
        If the flight condition itself is outside the envelope.
    """
    p = model.params
    if (mach is None) == (velocity_m_s is None):
        raise ValueError("trim: give exactly one of mach= or velocity_m_s=")
    t0 = time.perf_counter()
    _, _, _, a = model.atmosphere_state(altitude_m)
    v = velocity_m_s if velocity_m_s is not None else mach * a
    mach = v / a
    model.check_state(v, 0.5 * sum(p.alpha_range_rad), altitude_m, a)  # the condition itself
    flex = p.flexible
    n_unknown = 6 if flex else 3
    g = p.gravity_m_s2
    scale_q = p.pitch_inertia_kg_m2_m / (p.dispersed_mass_kg_m * g * p.length_m)
    w2 = [w * w for w in p.mode_frequencies_rad_s]
    eta_scale = 0.01  # m

    def build(z):
        x = np.zeros(N_STATES)
        x[_S.VELOCITY] = v
        x[_S.ALPHA] = z[0]
        x[_S.ALTITUDE] = altitude_m
        x[_S.PITCH_ANGLE] = gamma_rad + z[0]
        if flex:
            x[_S.ETA1], x[_S.ETA2], x[_S.ETA3] = z[3], z[4], z[5]
        return x, np.array([z[1], z[2]])

    evals = [0]
    failures: list[OutOfDomainError] = []

    def residual(z):
        evals[0] += 1
        x, u = build(z)
        try:
            xd = model.derivatives(0.0, x, u)
        except OutOfDomainError as exc:
            failures.append(exc)
            return np.full(n_unknown, 1e3)
        r = [xd[_S.VELOCITY] / g, xd[_S.ALPHA] * v / g, xd[_S.PITCH_RATE] * scale_q]
        if flex:
            r += [xd[_S.ETA1_DOT] / (w2[0] * eta_scale), xd[_S.ETA2_DOT] / (w2[1] * eta_scale),
                  xd[_S.ETA3_DOT] / (w2[2] * eta_scale)]
        return np.array(r)

    lo = [p.alpha_range_rad[0], p.elevator_range_rad[0], p.fuel_air_ratio_range[0]]
    hi = [p.alpha_range_rad[1], p.elevator_range_rad[1], p.fuel_air_ratio_range[1]]
    if guess is not None:
        z0 = [guess.alpha_rad, guess.elevator_rad, guess.fuel_air_ratio]
        z0 += list(guess.eta_m) if flex else []
    else:
        z0 = [0.5 * math.pi / 180 * 4.0, 0.1, 0.5] + ([0.0, 0.0, 0.0] if flex else [])
    if flex:
        lo += [-1.0, -1.0, -1.0]
        hi += [1.0, 1.0, 1.0]
    z0 = np.clip(np.asarray(z0, dtype=float), np.asarray(lo) + 1e-9, np.asarray(hi) - 1e-9)
    x_scale = np.array([0.01, 0.05, 0.2] + ([0.01] * 3 if flex else []))
    sol = least_squares(residual, z0, bounds=(lo, hi), x_scale=x_scale, method="trf",
                        xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400, diff_step=1e-7)
    z = sol.x
    x, u = build(z)
    try:
        xd = model.derivatives(0.0, x, u)
        loads = model.loads(x, u)
    except HsvError as exc:
        err = TrimError(f"trim at mach={mach:.6g}, altitude_m={altitude_m:.6g}, gamma_rad={gamma_rad:.6g}"
                        f" ended in an invalid state: {exc}")
        err.bounds = []  # type: ignore[attr-defined]
        err.model_error = exc  # type: ignore[attr-defined]
        err.scaled_residual = float("nan")  # type: ignore[attr-defined]
        raise err from exc
    res = residual(z)
    if not np.all(np.abs(res) < TRIM_TOLERANCE * 1e3):
        names = ["alpha_rad", "elevator_rad", "fuel_air_ratio", "eta1_m", "eta2_m", "eta3_m"]
        bounds = [(names[i], "upper" if hi[i] - z[i] <= z[i] - lo[i] else "lower", float(z[i]),
                   float(lo[i]), float(hi[i]))
                  for i in range(len(z)) if min(z[i] - lo[i], hi[i] - z[i]) < 1e-6 * (hi[i] - lo[i])]
        at_bound = [f"{q}={v:.6g} (limit [{a:.6g}, {b:.6g}])" for q, _, v, a, b in bounds]
        why = ("it runs into " + ", ".join(at_bound)) if at_bound else "the solver did not converge"
        extra = f"; last model error: {failures[-1]}" if failures else ""
        err = TrimError(f"untrimmable: mach={mach:.6g}, altitude_m={altitude_m:.6g},"
                        f" gamma_rad={gamma_rad:.6g}: {why} (scaled residual {np.max(np.abs(res)):.3g})"
                        f"{extra}")
        # machine-readable details (hsv_components.operating_points.envelope.binding_limit): the unknowns the
        # solver ended on a bound of, (name, "lower" | "upper", value, lower, upper), and the
        # last model error met on the way (e.g. ThermalChokingError), or None
        err.bounds = bounds  # type: ignore[attr-defined]
        err.model_error = failures[-1] if failures else None  # type: ignore[attr-defined]
        err.scaled_residual = float(np.max(np.abs(res)))  # type: ignore[attr-defined]
        raise err
    eta = (float(z[3]), float(z[4]), float(z[5])) if flex else (0.0, 0.0, 0.0)
    return TrimResult(mach=mach, altitude_m=altitude_m, gamma_rad=gamma_rad, velocity_m_s=v,
                      alpha_rad=float(z[0]), elevator_rad=float(z[1]), fuel_air_ratio=float(z[2]),
                      eta_m=eta, state=x, input=u, residual=xd, loads=loads, evaluations=evals[0],
                      wall_time_s=time.perf_counter() - t0)
