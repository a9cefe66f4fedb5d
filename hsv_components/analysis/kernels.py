"""Every compiled kernel of the library, compiled (or loaded from the cache) ahead of time.

:func:`warm_kernels` calls each kernel's entry points once with the argument types the models
use, so that numba compiles them now (the FMU build ships the cache files inside the FMUs,
``fmus/build.py``) rather than in a user's first run.  It sits in the top layer: it uses the
truth model, the design model and the controller.
"""
from __future__ import annotations

from typing import Iterable

import numpy as np

from .. import jit
from ..control.limit_aware import Measurement, build_controller
from ..design_model import cdm
from ..design_model.cdm_fit import fitted_cdm_model
from ..operating_points.trim import trim
from ..physics.truth_model import TruthModel
from ..state import StateIndex as S
from ..thesis import NOMINAL_ALTITUDE_M, NOMINAL_MACH

#: the kernels :func:`warm_kernels` knows
KERNEL_TAGS = ("truth_model", "cdm", "limit_aware")


def warm_kernels(tags: Iterable[str] = KERNEL_TAGS) -> dict[str, str]:
    """Compile (or load from the cache) every kernel of the truth model, the CDM and/or the IMC
    controller (``tags``, of :data:`KERNEL_TAGS`; ``limit_aware``: the thesis's law and the
    limit-aware step, one kernel) with the argument types the models use: trims at the
    default condition (thesis Table 4.2), then one call of each derivative and integrator (and
    of the truth model's coupling-error estimate) and of each of the controller's entry points (the FMU's step, the reference's right-hand side,
    the thesis law's evaluation).  ``fmus/build.py`` calls it to ship the cache inside the FMUs.

    Parameters
    ----------
    tags : iterable of str, optional
        Kernels to warm, of :data:`KERNEL_TAGS` (default: all).

    Returns
    -------
    dict of str to str
        Tag -> cache folder (:data:`hsv_components.jit.KERNEL_FOLDERS`); empty without numba.

    Raises
    ------
    ValueError
        For a tag that is not in :data:`KERNEL_TAGS`.
    """
    tags = tuple(tags)
    bad = [t for t in tags if t not in KERNEL_TAGS]
    if bad:
        raise ValueError(f"warm_kernels: unknown kernel(s) {bad}; allowed: {list(KERNEL_TAGS)}")
    if not jit.JIT_ENABLED:
        return {}
    mach, altitude_m = NOMINAL_MACH, NOMINAL_ALTITUDE_M
    if "truth_model" in tags or "limit_aware" in tags:  # the controller is warmed at this trim
        model = TruthModel()
        tr = trim(model, mach=mach, altitude_m=altitude_m, gamma_rad=0.0)
    if "truth_model" in tags:
        model.loads(tr.state, tr.input)
        model.derivatives(0.0, tr.state, tr.input)
        model.advance(tr.state, tr.input, 0.01)
        model.advance_adaptive(tr.state, tr.input, 0.01)
        model.hold_error(tr.state, tr.input, tr.input, 0.01)  # the coupling-error estimate
    if "cdm" in tags:
        design = fitted_cdm_model()
        speed_of_sound_m_s = design.atmosphere_state(altitude_m)[3]
        ct = cdm.trim_cdm(design, mach * speed_of_sound_m_s, altitude_m, 0.0)
        x, u = np.asarray(ct.x, dtype=float), np.asarray(ct.u, dtype=float)
        cdm.cdm_derivatives(0.0, x, u, design)
        cdm.cdm_advance(design, x, u, 0.01)
        cdm.cdm_advance_adaptive(design, x, u, 0.01)
    if "limit_aware" in tags:
        x = tr.state
        meas = Measurement(mach, 0.0, float(x[S.ALPHA]), 0.0, altitude_m,
                           (float(x[S.ETA1]), float(x[S.ETA2]), float(x[S.ETA3])),
                           float(tr.input[0]), float(tr.input[1]))
        law = build_controller({})
        law.initialize(meas, mach, 0.0)
        law.step_vector(mach, 0.0, meas.alpha_rad, 0.0, altitude_m, *meas.eta_m, meas.elevator_rad,
                        meas.fuel_air_ratio, mach, 0.0, 0.01)
        law.advance(meas, mach, 0.0, 0.01)
        law.rhs(meas, mach, 0.0)
        build_controller({"limit_aware": False}).evaluate(mach, 0.0, meas.alpha_rad, 0.0, altitude_m, meas.eta_m,
                                                         mach, 0.0, phi_measured=meas.fuel_air_ratio)
    return {t: jit.KERNEL_FOLDERS[t] for t in tags if t in jit.KERNEL_FOLDERS}
