"""The embedded Dormand--Prince 5(4) integrator (hsv_components.integrators.dopri54_advance)
on the truth model: accuracy against a fine RK4 reference, cost against the fixed RK4, the
compiled and the plain-Python kernels bit for bit, and the model's named errors."""
from __future__ import annotations

import numpy as np
import pytest

from hsv_components.errors import OutOfDomainError
from hsv_components.operating_points.trim import trim
from hsv_components.integrators import ADAPTIVE_STATE_SCALE
from hsv_components.physics.truth_model import TruthModel

SCALE = np.array(ADAPTIVE_STATE_SCALE)


@pytest.fixture(scope="module")
def case():
    model = TruthModel()
    tr = trim(model, mach=8.89, altitude_m=31701.3, gamma_rad=0.0)
    x0 = np.array(tr.state)
    u = np.array(tr.input) + np.array([0.002, 0.0])  # an elevator step: all modes move
    ref = x0.copy()
    for _ in range(100):  # 1 s of RK4 at 0.1 ms: the reference
        ref = model.advance(ref, u, 0.01, h_max_s=1e-4)
    return model, x0, u, ref


def _run(model, x0, u, rtol, h=0.1, n=10):
    x, h_next, evals = x0.copy(), 0.0, 0
    for _ in range(n):
        x, h_next, (acc, rej, ev) = model.advance_adaptive(x, u, h, rtol=rtol, h_try_s=h_next)
        evals += ev
        assert acc >= 1 and 0.0 < h_next <= 0.05
    return x, evals


def test_error_follows_the_tolerance_and_beats_fixed_rk4_at_equal_cost(case):
    model, x0, u, ref = case
    errors, costs = {}, {}
    for rtol in (1e-6, 1e-8, 1e-10):
        x, evals = _run(model, x0, u, rtol)
        errors[rtol], costs[rtol] = float(np.max(np.abs(x - ref) / SCALE)), evals
    assert errors[1e-6] > errors[1e-8] > errors[1e-10]
    assert errors[1e-8] < 5e-6 and errors[1e-10] < 5e-8  # measured 4.0e-7 and 4.0e-9
    x_rk4 = x0.copy()
    for _ in range(10):
        x_rk4 = model.advance(x_rk4, u, 0.1)  # 40 RK4 steps of 2.5 ms: 1,600 evaluations
    rk4_error = float(np.max(np.abs(x_rk4 - ref) / SCALE))
    assert costs[1e-6] < 1600 / 1.5  # measured 700
    assert costs[1e-8] <= 1.1 * 1600 and errors[1e-8] < rk4_error  # measured 1,516; 4.0e-7 vs 9.6e-7


def test_compiled_and_plain_python_take_the_same_steps(case):
    model, x0, u, _ = case
    if not model.jit:
        pytest.skip("numba not available")
    a = model.advance_adaptive(x0, u, 0.0137, rtol=1e-8, h_try_s=0.002)
    b = TruthModel(jit=False).advance_adaptive(x0, u, 0.0137, rtol=1e-8, h_try_s=0.002)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2]


def test_leaving_the_domain_raises_the_named_error_and_bad_arguments_are_refused(case):
    model, x0, u, _ = case
    with pytest.raises(OutOfDomainError, match="elevator"):
        model.advance_adaptive(x0, np.array([0.5, u[1]]), 0.1)  # outside Table 2.1
    with pytest.raises(ValueError, match="h_s"):
        model.advance_adaptive(x0, u, 0.0)
    with pytest.raises(ValueError, match="rtol"):
        model.advance_adaptive(x0, u, 0.1, rtol=0.0)


def test_the_cdm_uses_the_same_integrator():
    from hsv_components.design_model.cdm import cdm_advance, cdm_advance_adaptive
    from hsv_components.design_model.cdm_fit import fitted_cdm_model
    model = fitted_cdm_model()
    x0 = np.array([2692.0, 0.035, 0.0, 31701.0, 0.035, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    u = np.array([0.19, 0.75])
    ref = cdm_advance(model, x0, u, 0.2, h_max_s=1e-4)
    x, h_next, (acc, rej, ev) = cdm_advance_adaptive(model, x0, u, 0.2, rtol=1e-9)
    assert np.max(np.abs(x - ref) / SCALE) < 1e-6 and acc >= 1 and 0.0 < h_next <= 0.05
