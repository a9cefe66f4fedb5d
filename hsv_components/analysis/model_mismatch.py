"""The design model against the truth model along a trajectory, not only at trims.

The control design model (CDM, thesis Eq. 2.21--2.24 fitted to the truth model) is validated at
trims by thesis Table 2.4 (``hsv-cosim cdm-validate``).  The controller flies transients: this
module compares the rates the IMC law inverts, ``M_dot`` (= V_dot / v_s, as the CDM defines
it), ``gamma_dot`` and ``Q_dot``, between the truth model and the CDM at every sample of a
closed-loop trajectory (the same state, the same actuator positions), and, for the limit-aware
law, what is left after the disturbance observer's estimate is added to the CDM (the mismatch
the inversion does not see).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..state import N_STATES, StateIndex
from ..units import DEG

__all__ = ["ChannelError", "MismatchReport", "trajectory_mismatch"]

_S = StateIndex
_CHANNELS = (("mach_dot_1_s", 1.0, "1/s"), ("gamma_dot_deg_s", DEG, "deg/s"),
             ("q_dot_deg_s2", DEG, "deg/s^2"))


@dataclass(frozen=True)
class ChannelError:
    """Statistics of one rate's error over the samples (in the channel's display unit)."""

    rms: float
    max_abs: float
    p95_abs: float
    mean: float

    @staticmethod
    def of(err: np.ndarray) -> "ChannelError":
        """The statistics of an error series: RMS, largest absolute value, 95th percentile of the
        absolute value, mean.

        Parameters
        ----------
        err : numpy.ndarray
            The error series (not empty), in the channel's unit.

        Returns
        -------
        ChannelError
            The statistics, in the unit of ``err``.
        """
        a = np.abs(err)
        return ChannelError(float(np.sqrt(np.mean(err * err))), float(np.max(a)),
                            float(np.percentile(a, 95.0)), float(np.mean(err)))


@dataclass(frozen=True)
class MismatchReport:
    """``cdm``: truth model minus CDM; ``matched``: truth model minus (CDM + observer estimate)
    (None without a recorded estimate); per channel of :data:`_CHANNELS`."""

    samples: int
    time_range_s: tuple[float, float]
    cdm: dict[str, ChannelError]
    matched: dict[str, ChannelError] | None

    def to_dict(self) -> dict[str, Any]:
        """The report as a JSON-able dict (per channel, with units)."""
        def part(d):
            return None if d is None else {k: vars(v) for k, v in d.items()}
        return {"samples": self.samples, "time_range_s": list(self.time_range_s),
                "units": {n: u for n, _, u in _CHANNELS}, "truth_minus_cdm": part(self.cdm),
                "truth_minus_cdm_plus_estimate": part(self.matched)}


def trajectory_mismatch(result, law=None, params=None, every: int = 1) -> MismatchReport:
    """Compare the rates along a reference result (:func:`hsv_components.analysis.reference.simulate`).

    Parameters
    ----------
    result : ReferenceResult
        Its ``z`` holds the truth-model state and the actuator positions per sample; a
        limit-aware run also holds the observer's estimate (``extra["controller"]``).
    law : ImcController, optional
        The design model's owner (default: the fitted CDM through the default law).
    params : VehicleParameters, optional
        The truth model's parameters (default: the nominal ones).
    every : int
        Use every n-th sample.
    """
    from ..control.imc import ImcController
    from ..physics.params import default_parameters
    from ..physics.truth_model import TruthModel
    law = law if law is not None else ImcController(variant="exact")
    tm = TruthModel(params or default_parameters(), check_envelope=False)
    z = result.z[::every]
    t = result.t[::every]
    if t.size == 0:
        raise ValueError("trajectory_mismatch: the result has no samples")
    est = result.extra.get("controller") or {}
    has_est = all(k in est for k in ("d_mach_1_s", "d_gamma_rad_s", "d_q_rad_s2"))
    err = np.zeros((t.size, 3))
    res = np.zeros((t.size, 3))
    for i, zi in enumerate(z):
        x = zi[:N_STATES]
        u = (float(zi[N_STATES]), float(zi[N_STATES + 1]))
        xd = tm.derivatives(0.0, x, u)
        h = float(x[_S.ALTITUDE])
        vs = tm.atmosphere_state(h)[3]
        mach = float(x[_S.VELOCITY]) / vs
        gamma = float(x[_S.PITCH_ANGLE] - x[_S.ALPHA])
        truth = (xd[_S.VELOCITY] / vs, xd[_S.PITCH_ANGLE] - xd[_S.ALPHA], xd[_S.PITCH_RATE])
        p = law.prepare(mach, gamma, float(x[_S.ALPHA]), h,
                        (float(x[_S.ETA1]), float(x[_S.ETA2]), float(x[_S.ETA3])))
        cdm = law.rates(p, u[0], u[1])
        err[i] = [truth[j] - cdm[j] for j in range(3)]
        if has_est:
            k = i * every
            d = (est["d_mach_1_s"][k], est["d_gamma_rad_s"][k], est["d_q_rad_s2"][k])
            res[i] = [err[i, j] - d[j] for j in range(3)]
    def stats(e):
        return {name: ChannelError.of(e[:, j] / f) for j, (name, f, _) in enumerate(_CHANNELS)}
    return MismatchReport(int(t.size), (float(t[0]), float(t[-1])), stats(err),
                          stats(res) if has_est else None)
