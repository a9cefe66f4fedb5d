"""hsv_components: physics and control library of hsv-cosim (no FMI in it).

Truth model of the Bolender--Doman class (first-principles, flexible,
longitudinal), its trim and linearization, and the control design model (CDM)
curve-fitted to it, after Chapter 2 of the thesis *Control Design for a Non-Minimum Phase
Hypersonic Vehicle Model* (McKenna, MS thesis, UW, 2016).
"""
__version__ = "0.1.0"
