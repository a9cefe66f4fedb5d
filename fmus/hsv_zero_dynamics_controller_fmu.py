"""FMU ``HsvZeroDynamicsController``: the zero-dynamics law of thesis Section 4.2 (Eq. 4.30--4.31).

A thin adapter (STYLE G6) around :func:`hsv_components.control.zero_dynamics.zero_dynamics_law`: the
elevator and fuel-to-air ratio that make the compact CDM's M_dot and gamma_dot zero, i.e. that
hold the *current* Mach number and flight-path angle (no reference: whatever M and gamma are
measured are held), with the thesis's Eq. 4.23--4.31 re-derived with corrected signs (see that
module's docstring), on the CDM fitted to the truth model (:func:`~hsv_components.design_model.cdm_fit.
fitted_cdm_model`).  The law is evaluated from the inputs present at each doStep and at
initialization (direct feedthrough: the outputs declare their dependency on the inputs the law
uses), so a Gauss--Seidel master that steps the plant first gives the controller the plant's
outputs at the end of the step, and the plant holds the law of the state at the start of each
of its steps (zero-order hold).

Inputs
    ``mach`` [-], ``flight_path_angle_rad``, ``alpha_rad`` [rad], ``altitude_m`` [m],
    ``eta1_m``..``eta3_m`` [m]: the measured states the law uses.  ``pitch_rate_rad_s``
    [rad/s] and ``fuel_air_ratio`` [-] are accepted (the measured inputs of
    ``HsvImcController``, so a scenario's plant -> controller connections survive a swap of the
    controller) and not used: no output depends on them.  A non-finite input is refused
    (``ValueError``, fmi2Error) with its name and value.
Outputs (computed from the current inputs)
    ``elevator_cmd_rad`` [rad] (Eq. 4.30, the regular root, corrected) and
    ``fuel_air_ratio_cmd`` [-] (Eq. 4.31, corrected, or from the M_dot equation): the law's
    values, not clipped -- ``elevator_cmd_beyond_limit`` / ``fuel_air_ratio_cmd_beyond_limit``
    say when they are outside Table 2.1 (a plant fed directly refuses such a step; an actuator
    limits it).  ``law_status`` (0 ok, 1 no real root: B^2 - 4AC < 0, 2 singular alpha: Eq. 4.31
    is 0/0 for |alpha| < ``singular_alpha_rad``, 3 degenerate: A = B = 0 or c1 = 0),
    ``no_real_root``, ``singular_alpha``, ``singular`` (law_status != 0) and
    ``discriminant_ratio`` = (B^2 - 4AC) / (B^2 + 4|AC|) [-] of the quadratic 4.23, a margin
    in [-1, 1]: 1 for AC <= 0, 0 at a double root, < 0 no real root (0 where the quadratic is
    not finite).
Where the law is undefined (``law_status`` != 0)
    both commands **hold their last valid values** (the pair of the last evaluation with
    ``law_status`` 0, also across a saved and restored FMU state: the outputs are part of it)
    and the flags say why; nothing is NaN.  A warning is logged when the law becomes undefined
    and an info message when it is defined again.  At initialization there is no valid command
    to hold: a law that is undefined at the initial inputs is refused (``ValueError``,
    fmi2Error, with the inputs and the reason).  With ``phi_equation = 0`` the elevator of Eq.
    4.30 is defined inside the singular-alpha band, but the held pair is kept together (an
    elevator without its phi holds neither M nor gamma).
Parameters
    ``small_angle`` (Boolean, default False: exact trigonometry; True: the thesis's small-angle
    step 4.22 with the corrected signs), ``phi_equation`` (Integer, 0 = Eq. 4.31 from gamma_dot,
    the thesis's choice, default; 1 = from the M_dot equation, regular at alpha = 0),
    ``singular_alpha_rad`` (|alpha| below it is ``singular_alpha`` with ``phi_equation`` 0;
    default 0.01 deg).
"""
from __future__ import annotations

import math

from hsv_components.design_model.cdm_fit import fitted_cdm_model
from hsv_components.physics.params import default_parameters
from hsv_components.control.zero_dynamics import (DEFAULT_SINGULAR_ALPHA_RAD, LAW_STATUSES,
                                                  PHI_EQUATIONS, TABLE_4_1_ALTITUDE_M,
                                                  TABLE_4_1_GAMMA_RAD, TABLE_4_1_MACH,
                                                  zero_dynamics_law)
from hsv_fmu_support.slave import HsvSlave
from hsv_fmu_support.table import PARAMETERS, boolean, integer, real

#: the inputs the law uses (the outputs' dependencies)
_USED = ("mach", "flight_path_angle_rad", "alpha_rad", "altitude_m", "eta1_m", "eta2_m", "eta3_m")
_DEPS = _USED
_INIT = (PARAMETERS, *_USED)
_STATUS_CODE = {s: i for i, s in enumerate(LAW_STATUSES)}
_P = default_parameters()
_DE_LO, _DE_HI = _P.elevator_range_rad
_PHI_LO, _PHI_HI = _P.fuel_air_ratio_range


def _out(name: str, description: str, **kw):
    return real(name, "output", description, depends_on=_DEPS, initial_depends_on=_INIT, **kw)


def _flag(name: str, description: str):
    return boolean(name, "output", description, depends_on=_DEPS, initial_depends_on=_INIT)


class HsvZeroDynamicsController(HsvSlave):
    """Zero-dynamics controller FMU (see the module docstring)."""

    description = ("hsv-cosim zero-dynamics law (thesis Eq. 4.30-4.31, sign-corrected): the elevator"
                   " and fuel-to-air ratio that hold the current Mach number and flight-path angle,"
                   " on the CDM fitted to the truth model")
    VARIABLES = (
        # start values: near the truth-model trim at Table 4.1 (M 10.75, 98,859 ft, level)
        real("mach", "input", "measured Mach number [-]", start=TABLE_4_1_MACH),
        real("flight_path_angle_rad", "input", "measured flight-path angle gamma [rad]",
             start=TABLE_4_1_GAMMA_RAD),
        real("alpha_rad", "input", "measured angle of attack [rad]", start=0.02),
        real("pitch_rate_rad_s", "input", "measured pitch rate Q [rad/s]; not used by the law"
             " (accepted for the IMC controller's connections)", start=0.0),
        real("altitude_m", "input", "measured altitude [m]", start=TABLE_4_1_ALTITUDE_M),
        real("eta1_m", "input", "measured modal coordinate of bending mode 1 [m]", start=0.06),
        real("eta2_m", "input", "measured modal coordinate of bending mode 2 [m]", start=0.0033),
        real("eta3_m", "input", "measured modal coordinate of bending mode 3 [m]", start=-0.0015),
        real("fuel_air_ratio", "input", "measured fuel-to-air ratio (actuator position) [-]; not"
             " used by the law (accepted for the IMC controller's connections)", start=0.67),
        _out("elevator_cmd_rad", "elevator command of Eq. 4.30 (corrected, regular root) [rad], not"
             " clipped; the last valid value while law_status != 0"),
        _out("fuel_air_ratio_cmd", "fuel-to-air ratio command of Eq. 4.31 (corrected; phi_equation 1:"
             " from M_dot = 0) [-], not clipped; the last valid value while law_status != 0"),
        _out("discriminant_ratio", "(B^2 - 4AC) / (B^2 + 4|AC|) of the quadratic 4.23 (corrected)"
             " [-], in [-1, 1]: 1 for AC <= 0, 0 double root, < 0 no real root (0 if not finite)"),
        integer("law_status", "output", "0 ok; the law is undefined at the inputs (commands held):"
                " 1 no real root, 2 singular alpha (Eq. 4.31 is 0/0), 3 degenerate",
                min=0, max=len(LAW_STATUSES) - 1, depends_on=_DEPS, initial_depends_on=_INIT),
        _flag("no_real_root", "the quadratic 4.23 has no real root (B^2 - 4AC < 0): commands held"),
        _flag("singular_alpha", "|alpha| < singular_alpha_rad with phi_equation 0: Eq. 4.31 is 0/0,"
              " commands held"),
        _flag("singular", "the law is undefined at the inputs (law_status != 0): the commands hold"
              " their last valid values"),
        _flag("elevator_cmd_beyond_limit", "the elevator command is outside Table 2.1 (+-15 deg)"),
        _flag("fuel_air_ratio_cmd_beyond_limit", "the fuel-to-air ratio command is outside Table 2.1"
              " ([0.1, 1.1])"),
        boolean("small_angle", "parameter", "True: the thesis's small-angle quadratic 4.22 (corrected"
                " signs); False: exact trigonometry (default)", start=False),
        integer("phi_equation", "parameter", "phi from: 0 = the gamma_dot equation, Eq. 4.31 (thesis,"
                " default); 1 = the M_dot equation (regular at alpha = 0)", start=0, min=0, max=1),
        real("singular_alpha_rad", "parameter", "with phi_equation 0, |alpha| below this is singular"
             " (Eq. 4.31 is 0/0) [rad], >= 0", start=DEFAULT_SINGULAR_ALPHA_RAD, min=0.0),
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._cdm = None

    # ---- adapter
    def _check_parameters(self) -> None:
        if int(self.phi_equation) not in (0, 1):
            raise ValueError(f"{self.instance_name}: phi_equation={self.phi_equation!r}; allowed 0"
                             " (gamma_dot, Eq. 4.31) or 1 (M_dot)")
        s = self.singular_alpha_rad
        if not (math.isfinite(s) and s >= 0.0):
            raise ValueError(f"{self.instance_name}: singular_alpha_rad={s!r}; allowed a finite"
                             " number >= 0 [rad]")

    def _law(self):
        for name in _USED:
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ValueError(f"{self.instance_name}: input {name}={v!r} is not finite; the"
                                 " zero-dynamics law needs finite measured states")
        try:
            return zero_dynamics_law(
                self._cdm, self.mach, self.flight_path_angle_rad, self.alpha_rad, self.altitude_m,
                (self.eta1_m, self.eta2_m, self.eta3_m), small_angle=bool(self.small_angle),
                phi_equation=PHI_EQUATIONS[int(self.phi_equation)],
                singular_alpha_rad=self.singular_alpha_rad)
        except ValueError as exc:  # mach <= 0, altitude outside the atmosphere model
            raise ValueError(f"{self.instance_name}: zero-dynamics law at mach={self.mach!r},"
                             f" altitude_m={self.altitude_m!r}: {exc}") from exc

    def _evaluate(self, initial: bool) -> None:
        law = self._law()
        a, b, c = law.quadratic
        scale = b * b + 4.0 * abs(a * c)
        ratio = float(law.discriminant / scale) if scale > 0.0 else 0.0
        self.discriminant_ratio = ratio if math.isfinite(ratio) else 0.0
        was = int(self.law_status)
        self.law_status = _STATUS_CODE[law.status]
        self.no_real_root = law.status == "no_real_root"
        self.singular_alpha = law.status == "singular_alpha"
        self.singular = not law.ok
        if law.ok:
            self.elevator_cmd_rad = float(law.elevator_rad)
            self.fuel_air_ratio_cmd = float(law.fuel_air_ratio)
            if was != 0 and not initial:
                self.log_info("zero-dynamics law defined again; commands follow it")
        elif initial:
            raise ValueError(
                f"{self.instance_name}: the zero-dynamics law is undefined at the initial inputs"
                f" (status {law.status!r}: B^2 - 4AC = {law.discriminant!r}) at mach={self.mach!r},"
                f" flight_path_angle_rad={self.flight_path_angle_rad!r}, alpha_rad={self.alpha_rad!r},"
                f" altitude_m={self.altitude_m!r}; there is no valid command to start from (allowed:"
                " inputs where the law has a real root and, with phi_equation 0, |alpha| >="
                f" singular_alpha_rad={self.singular_alpha_rad!r})")
        elif was == 0:
            self.log_warning(f"zero-dynamics law undefined ({law.status}) at alpha_rad="
                             f"{self.alpha_rad!r}, mach={self.mach!r}: holding the last valid"
                             f" commands elevator_cmd_rad={self.elevator_cmd_rad!r},"
                             f" fuel_air_ratio_cmd={self.fuel_air_ratio_cmd!r}")
        de, phi = self.elevator_cmd_rad, self.fuel_air_ratio_cmd
        self.elevator_cmd_beyond_limit = not (_DE_LO <= de <= _DE_HI)
        self.fuel_air_ratio_cmd_beyond_limit = not (_PHI_LO <= phi <= _PHI_HI)

    def _ensure_cdm(self) -> None:
        if self._cdm is None:
            self._cdm = fitted_cdm_model()

    def initialize(self) -> None:
        self._check_parameters()
        self._ensure_cdm()
        self.law_status = 0
        self._evaluate(initial=True)

    FEEDTHROUGH = True

    def refresh_outputs(self) -> None:
        """Direct feedthrough: the law's inputs at the current measurements (it has no state)."""
        self._ensure_cdm()
        self._evaluate(initial=False)

    def step(self, current_time: float, step_size: float) -> bool:
        self._ensure_cdm()
        self._evaluate(initial=False)
        return True

    def on_state_restored(self) -> None:
        self._ensure_cdm()
