"""Control design model (CDM) of the flexible air-breathing hypersonic vehicle (thesis Section 2.2).

The CDM keeps the equations of motion of the truth model (thesis Eq. 2.1--2.6) and
replaces the aerodynamic and propulsive forces, the pitching moment and the generalized
modal forces by curve fits in the angle of attack ``alpha``, the elevator ``delta_e``, the
fuel-to-air (equivalence) ratio ``phi`` and the modal coordinates ``eta_i`` (Eq. 2.12--2.15,
fits 2.21--2.24).

SI inside, per unit width of the 2-D vehicle: mass kg/m, inertia kg m^2/m, forces N/m,
moments N m/m, reference area m^2/m; angles in rad; the modal coordinates in m (state.py).

Contents

* :class:`CdmCoefficients` -- every curve-fit coefficient (Eq. 2.21--2.24, z_T of Eq. 2.15,
  generalized modal forces of Eq. 2.6), JSON-able.
* :class:`CdmVehicle` -- mass properties, reference geometry, gravity, Earth radius,
  atmosphere, structural modes.
* :class:`CdmModel` -- both together; the ``params`` argument of :func:`cdm_derivatives`.
* :func:`coefficient_groups` (Table 2.3), :func:`forces` (Eq. 2.12--2.15),
  :func:`modal_forces` (Eq. 2.6), :func:`cdm_derivatives` (Eq. 2.1--2.6, V-form),
  :func:`compact_coefficients` (Eq. 2.30--2.40), :func:`compact_derivatives`
  (sign-corrected Eq. 2.41--2.45 / 4.8--4.9).
* :func:`parker_2007_coefficients`, :func:`parker_2007_vehicle`, :func:`parker_2007_model` --
  the published rigid Parker et al. (2007, J. Guid. Control Dyn. 30(3)) set, as transcribed in
  public MATLAB codes.
* :func:`trim_cdm` -> :class:`CdmTrim`; :func:`fit_cdm` (linear least squares on samples).

The functions on the hot path (:func:`coefficient_groups`, :func:`forces`,
:func:`modal_forces`, :func:`cdm_derivatives`, :func:`compact_coefficients`,
:func:`compact_derivatives`) are scalar ``math`` code; the only allocation is the returned
``xdot`` array of :func:`cdm_derivatives`.
"""
from ...thesis import ELEVATOR_LIMITS_RAD, FUEL_AIR_RATIO_LIMITS
from .model import (CdmCoefficients, CdmVehicle, CdmModel, parker_2007_coefficients,
                    parker_2007_vehicle, parker_2007_model, PARKER_THRUST_QBAR_PA)
from .derivatives import (coefficient_groups, forces, modal_forces, cdm_derivatives,
                          compact_coefficients, compact_derivatives, cdm_advance,
                          cdm_advance_adaptive, cdm_derivatives_flat, CDM_KERNEL)
from .trim import CdmTrim, trim_cdm
from .fit import fit_cdm


from .derivatives import cdm_derivatives_aux
from .model import PARKER_REFERENCE_AREA_M2_M

__all__ = [
    "cdm_derivatives_aux",
    "PARKER_REFERENCE_AREA_M2_M",
    "CdmCoefficients",
    "CdmVehicle",
    "CdmModel",
    "CdmTrim",
    "coefficient_groups",
    "forces",
    "modal_forces",
    "cdm_derivatives",
    "compact_coefficients",
    "compact_derivatives",
    "parker_2007_coefficients",
    "parker_2007_vehicle",
    "parker_2007_model",
    "trim_cdm",
    "fit_cdm",
    "ELEVATOR_LIMITS_RAD",
    "FUEL_AIR_RATIO_LIMITS",
    "cdm_advance",
    "cdm_advance_adaptive",
    "cdm_derivatives_flat",
    "CDM_KERNEL",
    "PARKER_THRUST_QBAR_PA",
]
