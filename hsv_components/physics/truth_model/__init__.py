"""The truth model (TM): first-principles flexible longitudinal model of the Bolender--Doman class.

Thesis Section 2.1 and Eq. 2.1--2.6; each block is standard gas dynamics, laid out as the
components of Bolender & Doman (AIAA 2005-6255, 2005) and of the public HyperSIM student code,
GitHub F35-Vin-Desh/HyperSIM (form only: the real Bolender--Doman geometry is
not public, see :mod:`hsv_components.physics.params`).

Geometry (frame: x aft from the nose, z up, origin at the undeformed nose; per unit width)::

             upper forebody (tau_1U)      upper aftbody (tau_1U)
    nose  o-------------------------------+--------------------------o tail
           \\  lower forebody (tau_1L)     c.g.                  __/ /
            \\___________________ corner                  __/ lower aftbody (plume)
              bow shock  .        |==== engine ====| exit /     elevator ===
                     .  cowl lip  |________________|
                                   nacelle / cowl

Surfaces and their pressures:

* lower forebody: weak oblique bow shock at alpha + tau_1L (flex-corrected);
* upper forebody and upper aftbody: shock or Prandtl--Meyer expansion at
  tau_1U - alpha, then the turn between the two panels (shock-expansion theory);
* inlet: a translating cowl whose lip sits exactly on the bow shock (no spillage,
  thesis Section 2.1); the captured mass flow is the free-stream tube between the
  nose and the lip, m_dot = rho V (x_lip sin alpha + (z_nose - z_lip) cos alpha);
* scramjet (:mod:`hsv_components.physics.propulsion`): inlet turning shock, diffuser,
  Rayleigh combustor, internal nozzle; force by a momentum balance of the internal flow;
* nacelle (cowl underside): shock or expansion at alpha, from the lip to the exit;
* lower aftbody under the expanding exhaust: the plume law of
  :func:`~hsv_components.physics.aerodynamics.plume_pressure_integrals`;
* elevator: a flat plate in the free stream at alpha + delta_e, shock on one face and
  expansion on the other;
* skin friction on the wetted panels: Eckert reference temperature (optional).

Force bookkeeping.  Thrust T is the forward body-axis component of the propulsive
force (engine internal flow + plume on the aftbody).  Lift L and drag D are the
wind-axis components of everything else *plus* the body-normal part of the
propulsive force (the inlet turning force and the plume lift), so that Eq. 2.1--2.2
hold exactly with T along the body axis.  M_y is the total pitching moment about the
c.g. (nose up positive).

Dispersion multipliers (``VehicleParameters.*_multiplier``, issue 6, nominal 1):
``thrust_multiplier`` scales the propulsive force (engine internal flow and plume) at its
source, hence T, its normal part in L and D, its moment and its generalized forces;
``lift_multiplier``, ``drag_multiplier`` and ``pitch_moment_multiplier`` add (k - 1) times the
aerodynamic (external-panel) lift, drag and moment, so L = k_L L_aero + L_prop etc.; the
aerodynamic generalized forces scale with ``lift_multiplier``; eta_c, the mass (with the
inertia and the modal masses) and the inertia scale by theirs.  At k = 1 every increment is
exactly 0 and every multiplication exact: the nominal numbers are bit-identical
(``docs/truth_model.md``, "Dispersion multipliers").

Structure (:mod:`hsv_components.physics.structure`): the bending deflection
w(x) = sum phi_i(x) eta_i tilts the panels (the forebody tilt changes the bow shock,
the cowl and the inlet; the aftbody tilt changes the plume surface and the elevator's
local incidence).  Forces act at the undeformed panel positions (small deflection).
Generalized forces N_i integrate the vertical surface loads against phi_i (Eq. 2.6).

Kernel: one evaluation is a sequence of named stages (:data:`STAGES`, from
:func:`freestream_stage` to :func:`modal_forces_stage`, run by :func:`truth_model_stages`), each
a compiled function of its own returning a named tuple; the constants are read from one vector
whose layout (:data:`CONSTANTS`) and index constants ``K_*`` are generated from named fields,
and the loads come back as the named tuple :class:`KernelLoads` (``docs/truth_model.md``, "The
kernel").

Assumptions the literature leaves open are listed in ``docs/truth_model.md``.
"""
from .model import compiled_kernels, TruthModel
from .layout import (N_PLUME_NODES, INPUT_LIMIT_TOLERANCE, LOAD_FIELDS, KernelLoads, N_LOADS,
                     TruthModelLoads, CONSTANTS, N_CONSTANTS, ERR_MACH, ERR_ALTITUDE, ERR_ALPHA,
                     ERR_ELEVATOR, ERR_PHI, ERR_VELOCITY, ERR_BOW, ERR_COWL, domain_error,
                     interp_table)
from .stages import (Freestream, BentGeometry, Forebody, Engine, NozzlePlume, UpperSurfaces,
                     Nacelle, Elevator, ForceSums, Bookkeeping, ModalForces, freestream_stage,
                     bent_geometry_stage, forebody_stage, inlet_scramjet_stage, nozzle_plume_stage,
                     upper_surfaces_stage, nacelle_stage, control_surface_stage,
                     skin_friction_stage, bookkeeping_stage, modal_forces_stage, truth_model_stages,
                     truth_model_loads, truth_model_load_values, truth_model_derivatives, STAGES)

__all__ = [
    "N_PLUME_NODES",
    "INPUT_LIMIT_TOLERANCE",
    "LOAD_FIELDS",
    "KernelLoads",
    "N_LOADS",
    "TruthModelLoads",
    "CONSTANTS",
    "N_CONSTANTS",
    "ERR_MACH",
    "ERR_ALTITUDE",
    "ERR_ALPHA",
    "ERR_ELEVATOR",
    "ERR_PHI",
    "ERR_VELOCITY",
    "ERR_BOW",
    "ERR_COWL",
    "domain_error",
    "interp_table",
    "Freestream",
    "BentGeometry",
    "Forebody",
    "Engine",
    "NozzlePlume",
    "UpperSurfaces",
    "Nacelle",
    "Elevator",
    "ForceSums",
    "Bookkeeping",
    "ModalForces",
    "freestream_stage",
    "bent_geometry_stage",
    "forebody_stage",
    "inlet_scramjet_stage",
    "nozzle_plume_stage",
    "upper_surfaces_stage",
    "nacelle_stage",
    "control_surface_stage",
    "skin_friction_stage",
    "bookkeeping_stage",
    "modal_forces_stage",
    "truth_model_stages",
    "truth_model_loads",
    "truth_model_load_values",
    "truth_model_derivatives",
    "STAGES",
    "compiled_kernels",
    "TruthModel",
]
