"""Linearization of the truth model at a trim: A, B, poles and transmission zeros (thesis Section 4.1).

Jacobians by central differences (:func:`hsv_components.linear.jacobians`, step
eps^(1/3) times the larger of |z_j| and a typical magnitude; the typical magnitudes
below are the sizes the states take in flight, so that alpha = 0 or eta = 0 at the
trim does not give a degenerate step).  On the edge of the model's domain -- a trim on an
input limit (phi = 1.1 at the highest trimmable altitude, :mod:`hsv_components.operating_points.envelope`),
or on the Mach, altitude or alpha limits of thesis Table 2.2 -- a central step would leave
it and the model would raise; there the difference is one-sided and points inward
(:func:`domain_bounds`; also where a step would leave a flow regime, e.g. choke the combustor
at a trim on the thermal-choking limit; ``Linearization.one_sided`` lists where).

Outputs for the zeros: y = (M, gamma) with M = V/a(h) (so dM/dh = -V a'(h)/a^2 enters C)
and gamma = theta - alpha.  Zeros are reported for the square 2x2 system
(delta_e, phi) -> (M, gamma) and for the SISO channel delta_e -> gamma, on the full
flexible model and on the rigid-body states [V, alpha, Q, h, theta] (the Chapter 3 plant).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import OutOfDomainError
from ..linear import jacobians, poles, transmission_zeros
from ..state import RIGID, STATE_NAMES, StateIndex
from .trim import TrimResult
from ..physics.truth_model import TruthModel

_S = StateIndex
#: typical magnitudes of [V, alpha, Q, h, theta, eta1, eta1dot, ..., delta_e, phi] for the step
TYPICAL_MAGNITUDES = np.array([100.0, 0.01, 0.01, 1000.0, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01,
                               0.05, 0.2])


@dataclass(frozen=True)
class Linearization:
    """Linear model at a trim, with its poles and zeros (SI, 1/s)."""

    trim: TrimResult = field(repr=False)
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    C: np.ndarray = field(repr=False)
    poles: np.ndarray
    zeros_mach_gamma: np.ndarray
    zeros_elevator_gamma: np.ndarray
    rigid_poles: np.ndarray
    rigid_zeros_mach_gamma: np.ndarray
    rigid_zeros_elevator_gamma: np.ndarray
    #: the components of [x, u] differenced one-sidedly (on the edge of the domain):
    #: name -> "forward" or "backward"
    one_sided: dict = field(default_factory=dict)

    def classify(self) -> dict:
        """Name the modes: unstable short-period pole, phugoid, flexible pairs, RHP zeros."""
        rp = self.rigid_poles
        real = sorted([z.real for z in rp if abs(z.imag) < 1e-9 and abs(z.real) > 0.1], reverse=True)
        phugoid = [z for z in rp if z.imag > 0 and abs(z) < 0.5]
        flex = sorted([z for z in self.poles if z.imag > 5.0], key=lambda z: z.imag)
        rhp = sorted([z.real for z in self.zeros_elevator_gamma
                      if z.real > 0.1 and abs(z.imag) < 1e-6 * max(1.0, abs(z.real))])
        return {
            "short_period_rad_s": real,
            "phugoid_rad_s": [complex(z) for z in phugoid],
            "flexible_rad_s": [complex(z) for z in flex],
            "rhp_zero_elevator_gamma_rad_s": rhp,
        }

    def to_dict(self) -> dict:
        """The linearization as a JSON-able dict (matrices, eigenvalues as [re, im] pairs, their
        classification).
        """
        c = lambda arr: [[float(z.real), float(z.imag)] for z in arr]  # noqa: E731
        cls = self.classify()
        return {
            "trim": self.trim.to_dict(),
            "poles": c(self.poles),
            "zeros_mach_gamma": c(self.zeros_mach_gamma),
            "zeros_elevator_gamma": c(self.zeros_elevator_gamma),
            "rigid_poles": c(self.rigid_poles),
            "rigid_zeros_mach_gamma": c(self.rigid_zeros_mach_gamma),
            "rigid_zeros_elevator_gamma": c(self.rigid_zeros_elevator_gamma),
            "short_period_rad_s": cls["short_period_rad_s"],
            "phugoid_rad_s": c(cls["phugoid_rad_s"]),
            "flexible_rad_s": c(cls["flexible_rad_s"]),
            "rhp_zero_elevator_gamma_rad_s": cls["rhp_zero_elevator_gamma_rad_s"],
            "one_sided_differences": dict(self.one_sided),
            "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
        }


def output_matrix(model: TruthModel, trim_result: TrimResult) -> np.ndarray:
    """C of y = (M, gamma) at the trim, shape (2, 11).

    Parameters
    ----------
    model : TruthModel
        The truth model (its atmosphere gives a(h) and, by a central difference over 1 m,
        da/dh).
    trim_result : TrimResult
        The trim.

    Returns
    -------
    numpy.ndarray
        C, shape (2, 11): row 0 dM/dx (V [1/(m/s)], h [1/m]), row 1 dgamma/dx (theta, alpha).
    """
    x = trim_result.state
    h = float(x[_S.ALTITUDE])
    dh = 1.0
    a = model.atmosphere_state(h)[3]
    dadh = (model.atmosphere_state(h + dh)[3] - model.atmosphere_state(h - dh)[3]) / (2 * dh)
    v = float(x[_S.VELOCITY])
    c = np.zeros((2, len(x)))
    c[0, _S.VELOCITY] = 1.0 / a
    c[0, _S.ALTITUDE] = -v * dadh / (a * a)
    c[1, _S.PITCH_ANGLE] = 1.0
    c[1, _S.ALPHA] = -1.0
    return c


#: names of the components of z = [x, u] of the Jacobians
Z_NAMES = (*STATE_NAMES, "elevator_rad", "fuel_air_ratio")


def domain_bounds(model: TruthModel):
    """(lower, upper, inside) of z = [x, u] where ``model`` evaluates, for
    :func:`~hsv_components.linear.jacobians`.

    The box: alpha and altitude (thesis Table 2.2) if the model checks its envelope, delta_e
    and phi (Table 2.1) if it checks its inputs; ``inside(x, u)`` adds the Mach limits of
    Table 2.2, M = V / a(h), which couple V and h.  A model that checks neither is unbounded.

    Parameters
    ----------
    model : TruthModel
        The truth model (its parameters and ``check_envelope``/``check_inputs``).

    Returns
    -------
    lower, upper : numpy.ndarray
        Bounds of z = [x, u], shape (13,), in SI (-inf/inf where unbounded).
    inside : callable or None
        ``inside(x, u) -> bool``, the Mach check; None when the envelope is not checked.
    """
    p = model.params
    n = len(STATE_NAMES)
    lo = np.full(n + 2, -np.inf)
    hi = np.full(n + 2, np.inf)
    if model.check_envelope:
        lo[_S.ALPHA], hi[_S.ALPHA] = p.alpha_range_rad
        lo[_S.ALTITUDE], hi[_S.ALTITUDE] = p.altitude_range_m
    if model.check_inputs:
        lo[n], hi[n] = p.elevator_range_rad
        lo[n + 1], hi[n + 1] = p.fuel_air_ratio_range
    if not model.check_envelope:
        return lo, hi, None
    m_lo, m_hi = p.mach_range

    def inside(x, u) -> bool:
        v = float(x[_S.VELOCITY])
        return v > 0.0 and m_lo <= v / model.atmosphere_state(float(x[_S.ALTITUDE]))[3] <= m_hi

    return lo, hi, inside


def linearize(model: TruthModel, trim_result: TrimResult) -> Linearization:
    """Linearize ``model`` at ``trim_result`` (see the module docstring; one-sided differences
    where a central step would leave the model's domain, :func:`domain_bounds`).

    Parameters
    ----------
    model : TruthModel
        The truth model.
    trim_result : TrimResult
        The trim to linearize at.

    Returns
    -------
    Linearization
        A (11, 11), B (11, 2), C (2, 11) and the poles and transmission zeros of the flexible
        (rigid states only for a rigid model) and of the rigid-body model, and the directions
        of the one-sided differences.
    """
    f = lambda t, x, u, p: model.derivatives(t, x, u)  # noqa: E731
    lo, hi, inside = domain_bounds(model)
    z0 = np.concatenate((trim_result.state, trim_result.input))
    lo, hi = np.minimum(lo, z0), np.maximum(hi, z0)  # a trim within the model's input tolerance
    A, B, directions = jacobians(f, trim_result.state, trim_result.input, abs_step=TYPICAL_MAGNITUDES,
                                 lower=lo, upper=hi, inside=inside, domain_errors=(OutOfDomainError,),
                                 return_directions=True)
    one_sided = {Z_NAMES[j]: ("forward" if d > 0 else "backward") for j, d in enumerate(directions) if d}
    C = output_matrix(model, trim_result)
    D = np.zeros((2, 2))
    keep = list(range(A.shape[0])) if model.params.flexible else list(RIGID)
    Af = A[np.ix_(keep, keep)]
    Bf = B[keep, :]
    Cf = C[:, keep]
    r = list(RIGID)
    Ar, Br, Cr = A[np.ix_(r, r)], B[r, :], C[:, r]
    return Linearization(
        trim=trim_result, A=A, B=B, C=C,
        poles=poles(Af),
        zeros_mach_gamma=transmission_zeros(Af, Bf, Cf, D),
        zeros_elevator_gamma=transmission_zeros(Af, Bf[:, :1], Cf[1:2, :], D[1:2, :1]),
        rigid_poles=poles(Ar),
        rigid_zeros_mach_gamma=transmission_zeros(Ar, Br, Cr, D),
        rigid_zeros_elevator_gamma=transmission_zeros(Ar, Br[:, :1], Cr[1:2, :], D[1:2, :1]),
        one_sided=one_sided,
    )
