"""Structural model: two cantilever beams clamped at the c.g. (thesis Section 2.1, Eq. 2.6).

Bolender and Doman's 2005 model treats the fuselage as a forebody beam and an
aftbody beam, each clamped at the centre of mass and free at its end (the nose,
the tail).  Each of the three modes used here bends *both* beams with the
shape of the i-th uniform-cantilever mode (Euler--Bernoulli),

    psi_i(xi) = cosh(b_i xi) - cos(b_i xi) - s_i (sinh(b_i xi) - sin(b_i xi)),

xi = distance from the clamp over the beam length, b_i L = 1.8751, 4.6941,
7.8548 (the roots of cos b cosh b = -1) and s_i = (cosh b_i + cos b_i)/(sinh b_i + sin b_i).
The shape is scaled so that the nose deflects by +1 (up) and the tail by
``a_i`` (``mode_aft_to_fore_amplitude``): the modal coordinate eta_i is the
nose deflection of mode i in metres.

The natural frequencies are *parameters* (the recalled 21.17, 53.92, 109.1
rad/s), not derived from a stiffness: their ratios 1 : 2.55 : 5.15 do not follow
from uniform cantilevers (1 : 6.27 : 17.5) and are close to a free-free beam's
(1 : 2.76 : 5.40), which suggests they come from the later free-free Bolender--Doman
model.  This is documented as an inconsistency of the recalled data, kept
because the frequencies are what the thesis's Fig. 4.1 shows.

Modal mass M_i = integral of m'(x) phi_i(x)^2 dx with the mass spread uniformly
along the length (m' = m / L per unit width, an assumption).  The generalized
force of Eq. 2.6 is N_i = (integral of f_z(x) phi_i(x) dx) / M_i, f_z the
vertical aerodynamic load per unit length.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import VehicleParameters

#: b_i L of the first three clamped-free modes (roots of cos b cosh b + 1 = 0).
CANTILEVER_BETA = (1.875104068711961, 4.694091132974175, 7.854757438237613)


def _exact_dot(weights: np.ndarray, values: np.ndarray) -> float:
    """sum(weights * values), correctly rounded (``math.fsum``), the same bits on every machine.

    ``np.dot`` goes to OpenBLAS's ``ddot``, whose kernel is chosen by CPU at run time
    (``DYNAMIC_ARCH``): the Zen, Haswell and SkylakeX kernels add the products in different
    orders, so a modal mass or a mean mode shape differed in its last bit from one machine to
    the next (measured with ``OPENBLAS_CORETYPE``), and with it every trim and FMU start value
    downstream.  Each product is one IEEE multiplication and ``fsum`` rounds once, so the
    result depends on the inputs only.
    """
    return math.fsum((np.asarray(weights, dtype=float) * np.asarray(values, dtype=float)).tolist())


def _sigma(b: float) -> float:
    return (math.cosh(b) + math.cos(b)) / (math.sinh(b) + math.sin(b))


def cantilever_shape(mode: int, xi: np.ndarray | float) -> np.ndarray | float:
    """Uniform cantilever mode shape psi (unnormalized) at xi = (distance from clamp)/length.

    Parameters
    ----------
    mode : int
        0, 1 or 2.
    xi : array or float
        Position along the beam in [0, 1] (0 at the clamp, 1 at the free end).
    """
    b = CANTILEVER_BETA[mode]
    s = _sigma(b)
    bx = b * np.asarray(xi, dtype=float)
    return np.cosh(bx) - np.cos(bx) - s * (np.sinh(bx) - np.sin(bx))


def cantilever_slope(mode: int, xi: np.ndarray | float) -> np.ndarray | float:
    """d psi / d xi of :func:`cantilever_shape`.

    Parameters
    ----------
    mode : int
        Mode index into :data:`CANTILEVER_BETA` (0, 1 or 2).
    xi : float or numpy.ndarray
        Normalised position along the beam, x/L [-]; arrays are evaluated elementwise.

    Returns
    -------
    float or numpy.ndarray
        d psi / d xi [-], the same shape as ``xi``.
    """
    b = CANTILEVER_BETA[mode]
    s = _sigma(b)
    bx = b * np.asarray(xi, dtype=float)
    return b * (np.sinh(bx) + np.sin(bx) - s * (np.cosh(bx) - np.cos(bx)))


@dataclass(frozen=True)
class ModalModel:
    """Mode shapes phi_i(x) on the body (x aft from the nose) and the modal masses."""

    length_m: float
    cg_x_m: float
    aft_amplitude: tuple[float, float, float]
    modal_mass_kg_m: tuple[float, float, float]

    def shape(self, mode: int, x_m: np.ndarray | float) -> np.ndarray:
        """phi_mode(x) [-]: +1 at the nose, ``aft_amplitude`` at the tail, 0 at the c.g.

        Parameters
        ----------
        mode : int
            Mode index (0, 1 or 2).
        x_m : float or numpy.ndarray
            Body-axis station x [m] from the nose, in [0, length_m].

        Returns
        -------
        numpy.ndarray
            phi_mode(x) [-], the shape of ``x_m``.
        """
        x = np.asarray(x_m, dtype=float)
        lf = self.cg_x_m
        la = self.length_m - self.cg_x_m
        tip = float(cantilever_shape(mode, 1.0))
        fore = cantilever_shape(mode, np.clip((lf - x) / lf, 0.0, 1.0)) / tip
        aft = self.aft_amplitude[mode] * cantilever_shape(mode, np.clip((x - lf) / la, 0.0, 1.0)) / tip
        return np.where(x <= lf, fore, aft)

    def slope(self, mode: int, x_m: np.ndarray | float) -> np.ndarray:
        """d phi_mode / dx [1/m].

        Parameters
        ----------
        mode : int
            Mode index (0, 1 or 2).
        x_m : float or numpy.ndarray
            Body-axis station x [m] from the nose, in [0, length_m].

        Returns
        -------
        numpy.ndarray
            d phi_mode / dx [1/m], the shape of ``x_m``.
        """
        x = np.asarray(x_m, dtype=float)
        lf = self.cg_x_m
        la = self.length_m - self.cg_x_m
        tip = float(cantilever_shape(mode, 1.0))
        fore = -cantilever_slope(mode, np.clip((lf - x) / lf, 0.0, 1.0)) / (tip * lf)
        aft = self.aft_amplitude[mode] * cantilever_slope(mode, np.clip((x - lf) / la, 0.0, 1.0)) / (tip * la)
        return np.where(x <= lf, fore, aft)

    def mean_shape(self, mode: int, x0_m: float, x1_m: float, n: int = 64) -> float:
        """Mean of phi over [x0, x1] (Gauss--Legendre, exact to round-off for these smooth shapes
        on each side of the c.g.; the interval is split at the c.g.).

        Parameters
        ----------
        mode : int
            Mode index (0, 1 or 2).
        x0_m, x1_m : float
            The interval [m], x0 < x1.
        n : int, optional
            Gauss--Legendre nodes per piece.

        Returns
        -------
        float
            The mean of phi over [x0, x1] [-].

        Raises
        ------
        ValueError
            If x1 <= x0.
        """
        if x1_m <= x0_m:
            raise ValueError(f"mean_shape: need x0 < x1, got {x0_m}, {x1_m}")
        total = 0.0
        pieces = [(x0_m, x1_m)]
        if x0_m < self.cg_x_m < x1_m:
            pieces = [(x0_m, self.cg_x_m), (self.cg_x_m, x1_m)]
        nodes, weights = np.polynomial.legendre.leggauss(n)
        for a, b in pieces:
            xs = 0.5 * (b - a) * nodes + 0.5 * (a + b)
            total += 0.5 * (b - a) * _exact_dot(weights, self.shape(mode, xs))
        return total / (x1_m - x0_m)

    def cumulative_table(self, mode: int, n: int = 401) -> tuple[np.ndarray, np.ndarray]:
        """(x, integral_0^x phi dx) on n equispaced points, for interpolated partial integrals.

        Parameters
        ----------
        mode : int
            Mode index (0, 1 or 2).
        n : int, optional
            Number of points from 0 to ``length_m``.

        Returns
        -------
        x : numpy.ndarray
            Stations [m], shape (n,).
        cum : numpy.ndarray
            Integral of phi from 0 to x [m] (trapezoidal rule), shape (n,).
        """
        x = np.linspace(0.0, self.length_m, n)
        phi = self.shape(mode, x)
        cum = np.concatenate(([0.0], np.cumsum(0.5 * (phi[1:] + phi[:-1]) * np.diff(x))))
        return x, cum


def modal_model(p: VehicleParameters) -> ModalModel:
    """Build the :class:`ModalModel` of a parameter record (modal masses by quadrature).

    Parameters
    ----------
    p : VehicleParameters
        The parameter record; uses ``length_m`` [m], ``cg_x_m`` [m],
        ``mode_aft_to_fore_amplitude`` and ``dispersed_mass_kg_m`` [kg/m] (96-point
        Gauss-Legendre quadrature on each side of the centre of gravity).

    Returns
    -------
    ModalModel
        The modal model with the three modal masses [kg].
    """
    proto = ModalModel(p.length_m, p.cg_x_m, tuple(p.mode_aft_to_fore_amplitude), (1.0, 1.0, 1.0))
    mass_per_length = p.dispersed_mass_kg_m / p.length_m  # with mass_multiplier
    nodes, weights = np.polynomial.legendre.leggauss(96)
    masses = []
    for i in range(3):
        total = 0.0
        for a, b in ((0.0, p.cg_x_m), (p.cg_x_m, p.length_m)):
            xs = 0.5 * (b - a) * nodes + 0.5 * (a + b)
            total += 0.5 * (b - a) * _exact_dot(weights, proto.shape(i, xs) ** 2)
        masses.append(mass_per_length * total)
    return ModalModel(p.length_m, p.cg_x_m, tuple(p.mode_aft_to_fore_amplitude), tuple(masses))
