r"""Trim offset of the IMC controller: its commands equal the plant's trim inputs at the trim.

Why.  The IMC law (:mod:`hsv_components.control.imc`) is designed on the CDM, a curve fit
*to* the truth model, not equal to it.  At the truth model's trim (Table 3.1: M 8.89,
104,007 ft, level flight) the law asked to hold that state returns an elevator 0.29 deg and a
fuel-to-air ratio 0.198 away from the truth model's trim inputs, so a loop started on the trim
starts with a transient (measured on the reference, 60 s hold: phi moves 0.152, alpha 0.18 deg,
then a steady gamma of 0.019 deg and 174 ft of climb) -- the model error of the design, not a
property of the plant.  The thesis has no such correction (beyond the thesis).

What.  The CDM's inputs are treated as biased against the truth model's by a constant
d = (d_elevator, d_phi): the law works in *CDM input coordinates* u_cdm = u - d.  So

* the measured fuel-to-air ratio enters the law as ``phi_measured - d_phi`` (steps 2 and 3
  use it);
* the law's admissible ranges are the actuator travel in CDM coordinates, ``phi_limits - d_phi``
  and ``elevator_limits - d_elevator`` (so that ``law + d`` still spans exactly the Table 2.1
  travel: the saturation-aware step 1 and the moment cap stay consistent);
* the commands are ``law(...) + d`` (every command-like output: raw, clipped, unconstrained,
  the step-1 bounds).

d is solved at the trim, once, at initialization (:func:`solve_trim_offset`): with the state
measured there and the commands that hold it (``M_r`` = the measured M, ``gamma_r`` = the
measured gamma; not the scenario's first command, which may already ask for a new Mach), find d
with ``law_d(x_trim) + d = u_trim`` by the fixed-point iteration d <- d + (u_trim - u(d)); the
law depends on d only through the shifted measured phi and limits, so it converges in a few
iterations (measured: |residual| < 1e-14 in 3-5).

Effect (monolithic reference, ``benchmarks/bench_master.py --trim-study``): a 60-s trim hold
moves phi by 3e-10 instead of 0.152 and alpha by 6e-12 deg instead of 0.18 deg; on the
thesis's Mach tracking the first Mach settling time drops from 1316 s to 880 s (phi at its
upper limit 884 s instead of 1331 s) and the gamma settling of the first phase grows from
1121 s to 1769 s.  An offset added to the commands only (without shifting the measured phi
and the limits) also holds the trim but fails the acceleration (the phi command runs into a
limit the law does not know: M stays 0.41 short), which is why the shift is the design.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

from .imc import ImcController, ImcOutput


@dataclass(frozen=True)
class TrimOffset:
    """The solved offset d (truth-model input minus CDM input at the trim)."""

    elevator_rad: float
    fuel_air_ratio: float
    iterations: int
    residual: float  # max |law_d(x_trim) + d - u_trim| at the solution [rad or -]


class TrimOffsetImc:
    """The IMC law in CDM input coordinates (see the module docstring); the interface of
    :class:`~hsv_components.control.imc.ImcController` (``evaluate``, ``get_state``,
    ``set_state``, ``reset``)."""

    def __init__(self, law: ImcController, offset: TrimOffset):
        self.base = law
        self.offset = offset
        de, dphi = offset.elevator_rad, offset.fuel_air_ratio
        lo, hi = law.phi_limits
        elo, ehi = law.elevator_limits_rad
        self.law = law.replace(phi_limits=(lo - dphi, hi - dphi), elevator_limits_rad=(elo - de, ehi - de))

    def __getattr__(self, name: str) -> Any:
        # the law's settings (gains, variant, ...) read through; its limits are the shifted ones
        if name in ("base", "law", "offset"):
            raise AttributeError(name)
        return getattr(self.law, name)

    # the wrapped law's warm start is the state
    def get_state(self) -> dict[str, Any]:
        """The wrapped law's state (its warm start)."""
        return self.law.get_state()

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore the wrapped law's state (a :meth:`get_state` record).

        Parameters
        ----------
        state : dict
            A record of :meth:`get_state`.

        Raises
        ------
        ValueError
            As :meth:`ImcController.set_state`.
        """
        self.law.set_state(state)

    def reset(self) -> None:
        """Reset the wrapped law's warm start."""
        self.law.reset()

    def evaluate(self, mach: float, gamma: float, alpha: float, q: float, altitude_m: float,
                 eta: Sequence[float] | None, mach_ref: float, gamma_ref: float,
                 phi_measured: float | None = None) -> ImcOutput:
        """The wrapped law's output with the trim offset applied (the arguments of
        :meth:`ImcController.evaluate`).

        Parameters
        ----------
        mach : float
            Measured Mach number [-].
        gamma : float
            Flight-path angle [rad].
        alpha : float
            Angle of attack [rad].
        q : float
            Pitch rate [rad/s].
        altitude_m : float
            Geometric altitude [m].
        eta : sequence of 3 float or None
            Modal coordinates [m].
        mach_ref : float
            Mach reference [-].
        gamma_ref : float
            Flight-path angle reference [rad].
        phi_measured : float, optional
            Measured fuel-to-air ratio [-] (the offset is removed before the law sees it).

        Returns
        -------
        ImcOutput
            The commands, elevator [rad] and fuel-to-air ratio [-], with the offset added.
        """
        de, dphi = self.offset.elevator_rad, self.offset.fuel_air_ratio
        out = self.law.evaluate(mach, gamma, alpha, q, altitude_m, eta, mach_ref, gamma_ref,
                                phi_measured=None if phi_measured is None else phi_measured - dphi)
        return dataclasses.replace(
            out, elevator_cmd_rad=out.elevator_cmd_rad + de, fuel_air_ratio_cmd=out.fuel_air_ratio_cmd + dphi,
            elevator_cmd_clipped_rad=out.elevator_cmd_clipped_rad + de,
            fuel_air_ratio_cmd_clipped=out.fuel_air_ratio_cmd_clipped + dphi,
            fuel_air_ratio_unconstrained=out.fuel_air_ratio_unconstrained + dphi,
            phi_lower_bound=out.phi_lower_bound + dphi, phi_upper_bound=out.phi_upper_bound + dphi)


def solve_trim_offset(law: ImcController, mach: float, gamma: float, alpha: float, q: float,
                      altitude_m: float, eta: Sequence[float] | None, trim_elevator_rad: float,
                      trim_fuel_air_ratio: float, *, tol: float = 1e-13,
                      max_iterations: int = 50) -> TrimOffsetImc:
    """The law with the offset that makes its commands equal the trim inputs at the trim state.

    Parameters
    ----------
    law : ImcController
        The law as designed (its limits are the actuator travel of Table 2.1).
    mach, gamma, alpha, q, altitude_m, eta : the trim state as the controller measures it.
    trim_elevator_rad, trim_fuel_air_ratio : the plant's trim inputs.
    tol : float, optional
        Largest residual of the commands (elevator [rad], fuel-air ratio [-]) accepted.
    max_iterations : int, optional
        Largest number of fixed-point iterations.

    Returns
    -------
    TrimOffsetImc
        The law with its offset (reset).

    Raises
    ------
    ValueError
        A trim input outside the law's limits or not finite (naming it, its value and the
        range), or no convergence within ``max_iterations`` (with the last residual).
    """
    for name, v, (lo, hi) in (("trim_elevator_rad", trim_elevator_rad, law.elevator_limits_rad),
                              ("trim_fuel_air_ratio", trim_fuel_air_ratio, law.phi_limits)):
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ValueError(f"{name}={v!r}: the trim input must lie in the actuator range [{lo:.6g}, {hi:.6g}]")
    for name, v in (("mach", mach), ("gamma", gamma), ("alpha", alpha), ("q", q), ("altitude_m", altitude_m)):
        if not math.isfinite(v):
            raise ValueError(f"{name}={v!r}: the trim state must be finite")
    d = [0.0, 0.0]
    res = math.inf
    ctrl = None
    for n in range(1, max_iterations + 1):
        ctrl = TrimOffsetImc(law, TrimOffset(d[0], d[1], n, res))
        out = ctrl.evaluate(mach, gamma, alpha, q, altitude_m, eta, mach, gamma, phi_measured=trim_fuel_air_ratio)
        r = (trim_elevator_rad - out.elevator_cmd_rad, trim_fuel_air_ratio - out.fuel_air_ratio_cmd)
        res = max(abs(r[0]), abs(r[1]))
        if res <= tol:
            ctrl.offset = TrimOffset(d[0], d[1], n, res)
            ctrl.reset()
            return ctrl
        d = [d[0] + r[0], d[1] + r[1]]
    raise ValueError(f"trim offset: no convergence in {max_iterations} iterations (last residual {res:.3g}, "
                     f"d = ({d[0]:.6g} rad, {d[1]:.6g})): the law cannot reach the trim inputs")
