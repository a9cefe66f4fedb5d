"""The controllers and the loop's instruments, designed on the control design model (CDM).

* :mod:`~hsv_components.control.actuator` and :mod:`~hsv_components.control.sensor` -- the
  actuator and sensor models of the loop;
* :mod:`~hsv_components.control.imc` -- the Indirect Manifold Construction controller of
  thesis Section 4.3 (sign-corrected, saturation-aware, with a throttle moment cap), its
  driver-function fits (Eq. 4.53--4.55), the reduced Routh check and the closed-loop
  eigenvalues used to choose its gains;
* :mod:`~hsv_components.control.governor`, :mod:`~hsv_components.control.observer` and
  :mod:`~hsv_components.control.limit_aware` -- the limit-aware IMC law;
* :mod:`~hsv_components.control.trim_offset` -- the trim offset between the CDM and the truth
  model;
* :mod:`~hsv_components.control.lqr` -- the LQR baseline of thesis Chapter 3;
* :mod:`~hsv_components.control.zero_dynamics` -- the zero-dynamics controller.

Layer: above :mod:`hsv_components.design_model`.
"""
