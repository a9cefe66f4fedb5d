"""The compiled kernels (hsv_components.jit) give the plain-Python numbers and the same errors."""
from __future__ import annotations

import numpy as np
import pytest

from hsv_components.design_model import cdm
from hsv_components.design_model.cdm_fit import fitted_cdm_model
from hsv_components.errors import EnvelopeError, ThermalChokingError
from hsv_components.jit import JIT_ENABLED
from hsv_components.physics.params import default_parameters
from hsv_components.physics.truth_model import TruthModel
from hsv_components.units import DEG, FT

pytestmark = pytest.mark.skipif(not JIT_ENABLED, reason="numba not available or HSV_COSIM_JIT=0")


def _random_states(model, n, seed=7):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        h = rng.uniform(88_000, 130_000) * FT
        mach = rng.uniform(8.2, 11.8)
        x = np.zeros(11)
        x[0] = mach * model.atmosphere_state(h)[3]
        x[1] = rng.uniform(-4, 9) * DEG
        x[2] = rng.uniform(-0.1, 0.1)
        x[3] = h
        x[4] = x[1] + rng.uniform(-0.02, 0.02)
        x[5:] = rng.uniform(-0.02, 0.02, 6) * np.array([3, 1, 1, 1, 0.3, 1])
        u = np.array([rng.uniform(-14, 14) * DEG, rng.uniform(0.15, 0.7)])
        out.append((x, u))
    return out


def test_truth_model_kernel_is_bit_identical_to_python():
    fast = TruthModel(default_parameters())
    slow = TruthModel(default_parameters(), jit=False)
    assert fast.jit and not slow.jit
    for x, u in _random_states(fast, 200):
        np.testing.assert_array_equal(fast.derivatives(0.0, x, u), slow.derivatives(0.0, x, u))
        assert fast.loads(x, u) == slow.loads(x, u)


def test_kernel_cache_key_covers_every_source_file(tmp_path):
    """numba checks a cached function only against its own file, and a compiled caller inlines
    its callees: the digest of all the kernel's files in the compiled names makes an edit of a
    callee (the truth model) recompile its callers (rk4_advance) instead of reusing them."""
    import importlib.util
    from hsv_components.jit import _sources_digest

    def load(name, text):
        path = tmp_path / f"{name}.py"
        path.write_text(text)
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    caller = load("kernel_caller", "def f(x):\n    return g(x)\n")
    callee = load("kernel_callee", "def g(x):\n    return x\n")
    before = _sources_digest([caller.f, callee.g])
    assert _sources_digest([callee.g, caller.f]) == before
    (tmp_path / "kernel_callee.py").write_text("def g(x):\n    return 2.0 * x\n")
    assert _sources_digest([caller.f, callee.g]) != before
    assert TruthModel()._k_rk4.py_func.__qualname__.startswith("rk4_advance__truth_model_")


def test_truth_model_kernel_raises_the_named_errors():
    fast = TruthModel(default_parameters())
    x, u = _random_states(fast, 1)[0]
    x = x.copy()
    x[0] = 7.0 * fast.atmosphere_state(x[3])[3]
    with pytest.raises(EnvelopeError, match=r"mach=7 is outside the allowed range \[8, 12\]"):
        fast.derivatives(0.0, x, u)
    choking = TruthModel(default_parameters().replace(combustion_efficiency=1.0, diffuser_area_ratio=0.6))
    x2 = np.zeros(11)
    x2[3] = 85_000 * FT
    x2[0] = 8.0 * choking.atmosphere_state(x2[3])[3]
    with pytest.raises(ThermalChokingError, match="total_temperature_ratio_to_choking"):
        choking.derivatives(0.0, x2, [0.0, 1.1])


def test_cdm_kernel_matches_python():
    model = fitted_cdm_model()
    fast = cdm.CDM_KERNEL["cdm_derivatives_flat"]
    for x, u in _random_states(TruthModel(), 100):
        a = np.empty(11)
        b = np.empty(11)
        fast(model._k, x, u, a)
        cdm.cdm_derivatives_flat(model._k, list(x), list(u), b)
        np.testing.assert_array_equal(a, b)


def test_advance_kernel_is_bit_identical_to_python():
    from hsv_components.operating_points.trim import trim
    fast = TruthModel(default_parameters())
    slow = TruthModel(default_parameters(), jit=False)
    tr = trim(fast, mach=9.5, altitude_m=100_000 * FT)
    u = tr.input + np.array([0.1 * DEG, 0.01])
    np.testing.assert_array_equal(fast.advance(tr.state, u, 0.037), slow.advance(tr.state, u, 0.037))
