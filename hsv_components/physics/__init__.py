"""The truth model and its physics (thesis Chapter 2, the Bolender--Doman class vehicle).

* :mod:`~hsv_components.physics.atmosphere` -- the standard and the exponential atmospheres;
* :mod:`~hsv_components.physics.gasdynamics` -- oblique shocks, Prandtl--Meyer expansions,
  Rayleigh flow and the isentropic relations;
* :mod:`~hsv_components.physics.aerodynamics`, :mod:`~hsv_components.physics.propulsion` and
  :mod:`~hsv_components.physics.structure` -- the forces and moments of the surfaces, the
  scramjet and the bending modes;
* :mod:`~hsv_components.physics.params` -- the vehicle parameters and their calibration;
* :mod:`~hsv_components.physics.truth_model` -- the flexible longitudinal truth model.

Layer: above the base modules of :mod:`hsv_components`; imports nothing of the other
sub-packages.
"""
