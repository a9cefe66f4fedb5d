"""Tests of hsv_components.linear: finite-difference Jacobians, poles, transmission zeros."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hsv_components.linear import DEFAULT_REL_STEP, jacobians, poles, transmission_zeros


# --------------------------------------------------------------------------- Jacobians
def _f(t, x, u, params):
    """A smooth nonlinear test function with state and input coupling and a parameter."""
    k = params["k"]
    return np.array([
        math.sin(x[0]) * x[1] + u[0] ** 2 + k * t,
        math.exp(0.3 * x[1]) - x[0] * x[2] * u[1],
        x[2] ** 3 / (1.0 + x[0] ** 2) + math.cos(u[0] * u[1]),
    ])


def _jac_analytic(t, x, u, params):
    x0, x1, x2 = x
    u0, u1 = u
    a = np.array([
        [math.cos(x0) * x1, math.sin(x0), 0.0],
        [-x2 * u1, 0.3 * math.exp(0.3 * x1), -x0 * u1],
        [-2.0 * x0 * x2 ** 3 / (1.0 + x0 ** 2) ** 2, 0.0, 3.0 * x2 ** 2 / (1.0 + x0 ** 2)],
    ])
    b = np.array([
        [2.0 * u0, 0.0],
        [0.0, -x0 * x2],
        [-u1 * math.sin(u0 * u1), -u0 * math.sin(u0 * u1)],
    ])
    return a, b


@pytest.mark.parametrize("seed", range(5))
def test_jacobian_matches_analytic(seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-2.0, 2.0, 3)
    u = rng.uniform(-2.0, 2.0, 2)
    params = {"k": 0.7}
    a, b = jacobians(_f, x, u, params, t=1.3)
    a_ref, b_ref = _jac_analytic(1.3, x, u, params)
    scale = max(np.max(np.abs(a_ref)), np.max(np.abs(b_ref)))
    np.testing.assert_allclose(a, a_ref, rtol=1e-8, atol=1e-8 * scale)
    np.testing.assert_allclose(b, b_ref, rtol=1e-8, atol=1e-8 * scale)


def test_jacobian_at_zero_state_uses_typical_scale():
    """At x = 0 the step comes from abs_step; tiny typical scales still give accurate slopes."""
    x = np.zeros(3)
    u = np.array([0.5, -0.25])
    params = {"k": 0.0}
    a_ref, b_ref = _jac_analytic(0.0, x, u, params)
    for typical in (1.0, 1e-3, np.array([1e-2, 1e-2, 1e-2, 1.0, 1.0])):
        a, b = jacobians(_f, x, u, params, abs_step=typical)
        np.testing.assert_allclose(a, a_ref, rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(b, b_ref, rtol=1e-8, atol=1e-9)


def test_jacobian_linear_system_exact_and_default_step():
    rng = np.random.default_rng(3)
    a_true = rng.normal(size=(4, 4))
    b_true = rng.normal(size=(4, 2))

    def lin(t, x, u, params):
        return a_true @ x + b_true @ u

    a, b = jacobians(lin, rng.normal(size=4) * 3.0, rng.normal(size=2))
    np.testing.assert_allclose(a, a_true, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(b, b_true, rtol=1e-8, atol=1e-9)
    assert DEFAULT_REL_STEP == pytest.approx(np.finfo(float).eps ** (1.0 / 3.0))


def test_jacobian_bad_arguments():
    with pytest.raises(ValueError, match="abs_step"):
        jacobians(_f, np.zeros(3), np.zeros(2), {"k": 1.0}, abs_step=[1.0, 1.0])
    with pytest.raises(ValueError, match="rel_step"):
        jacobians(_f, np.zeros(3), np.zeros(2), {"k": 1.0}, rel_step=-1e-6)


class _Outside(ValueError):
    """The test function's "outside the domain" error."""


def _f_bounded(t, x, u, params):
    """_f, defined only for x[0] <= 0.5 and u[1] >= -0.2 (raises _Outside beyond)."""
    if x[0] > 0.5 or u[1] < -0.2:
        raise _Outside(f"x0={x[0]!r}, u1={u[1]!r}")
    return _f(t, x, u, params)


def test_jacobian_one_sided_on_the_bounds():
    """On the edge of a box a central step would leave, the difference is one-sided (second
    order, pointing inward) and matches the analytic Jacobian nearly as well as the central one."""
    params = {"k": 0.7}
    x = np.array([0.5, -0.3, 0.8])
    u = np.array([0.4, -0.2])
    lower = [-np.inf, -np.inf, -np.inf, -np.inf, -0.2]
    upper = [0.5, np.inf, np.inf, np.inf, np.inf]
    with pytest.raises(_Outside):
        jacobians(_f_bounded, x, u, params)
    a, b, d = jacobians(_f_bounded, x, u, params, lower=lower, upper=upper, return_directions=True)
    a_ref, b_ref = _jac_analytic(0.0, x, u, params)
    np.testing.assert_allclose(a, a_ref, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(b, b_ref, rtol=1e-8, atol=1e-9)
    assert d.tolist() == [-1, 0, 0, 0, 1]
    # the same from the domain errors alone, and from an inside() predicate
    a2, b2 = jacobians(_f_bounded, x, u, params, domain_errors=(_Outside,))
    np.testing.assert_array_equal(a2, a)
    np.testing.assert_array_equal(b2, b)
    a3, b3 = jacobians(_f_bounded, x, u, params, inside=lambda xx, uu: xx[0] <= 0.5 and uu[1] >= -0.2)
    np.testing.assert_array_equal(a3, a)
    # a box as wide as the step: the first-order two-point difference, still close
    h = DEFAULT_REL_STEP * max(0.5, 1.0)  # the step of x[0]: relative step x its typical size 1
    a4, _ = jacobians(_f_bounded, x, u, params, lower=[0.5 - 1.5 * h, *lower[1:]], upper=upper)
    np.testing.assert_allclose(a4[:, 0], a_ref[:, 0], rtol=1e-4, atol=1e-5)


def test_jacobian_one_sided_errors():
    x, u = np.array([0.5, -0.3, 0.8]), np.array([0.4, 0.1])
    with pytest.raises(ValueError, match=r"z0\[0\]=0.5 is outside the allowed range"):
        jacobians(_f, x, u, {"k": 1.0}, upper=[0.4, np.inf, np.inf, np.inf, np.inf])
    with pytest.raises(ValueError, match="component 0 .* cannot be stepped"):
        jacobians(_f, x, u, {"k": 1.0}, lower=[0.5] + [-np.inf] * 4, upper=[0.5] + [np.inf] * 4)
    with pytest.raises(ValueError, match="upper has shape"):
        jacobians(_f, x, u, {"k": 1.0}, upper=[1.0, 2.0])


# --------------------------------------------------------------------------- poles
def test_poles_sorted_by_real_part_descending():
    a = np.diag([-3.0, 2.0, -0.5])
    a = np.block([[a, np.zeros((3, 2))], [np.zeros((2, 3)), np.array([[-1.0, 4.0], [-4.0, -1.0]])]])
    p = poles(a)
    np.testing.assert_allclose(p, [2.0, -0.5, -1.0 + 4.0j, -1.0 - 4.0j, -3.0], atol=1e-12)
    with pytest.raises(ValueError):
        poles(np.zeros((2, 3)))


# --------------------------------------------------------------------------- zeros
def _companion(den):
    """Controllable canonical (A, B) of a monic denominator polynomial (highest power first)."""
    n = len(den) - 1
    a = np.zeros((n, n))
    a[:-1, 1:] = np.eye(n - 1)
    a[-1, :] = -np.asarray(den[1:], dtype=float)[::-1]
    b = np.zeros((n, 1))
    b[-1, 0] = 1.0
    return a, b


def test_siso_textbook_zero_at_plus_one():
    """(s - 1)/((s + 2)(s + 3)) in controllable canonical form has a single zero at +1."""
    a, b = _companion([1.0, 5.0, 6.0])
    c = np.array([[-1.0, 1.0]])
    z = transmission_zeros(a, b, c, np.zeros((1, 1)))
    np.testing.assert_allclose(z, [1.0], atol=1e-12)
    np.testing.assert_allclose(poles(a), [-2.0, -3.0], atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_high_relative_degree_no_spurious_zeros(seed):
    """(s + 4)/((s+1.5)(s+2)(s+3)(s+4.5)(s+5)), relative degree 4, in a random basis: the
    infinite zeros of index 5 must not surface as huge finite values."""
    a, b = _companion(np.poly([-1.5, -2.0, -3.0, -4.5, -5.0]))
    c = np.array([[4.0, 1.0, 0.0, 0.0, 0.0]])
    t = np.random.default_rng(seed).normal(size=(5, 5)) * 10.0
    ti = np.linalg.inv(t)
    z = transmission_zeros(t @ a @ ti, t @ b, c @ ti, np.zeros((1, 1)))
    np.testing.assert_allclose(z, [-4.0], atol=1e-6)


def test_siso_with_feedthrough():
    den = np.poly([-1.0, -2.0, -3.0])
    a, b = _companion(den)
    c = np.array([[4.0, 1.0, 0.0]])  # numerator s + 4
    d = np.array([[2.0]])
    z = transmission_zeros(a, b, c, d)
    expected = np.roots(np.polyadd(2.0 * den, [1.0, 4.0]))
    np.testing.assert_allclose(np.sort_complex(z), np.sort_complex(expected), atol=1e-10)


def test_mimo_2x2_known_zero():
    """G(s) = [[1/(s+1), 2/(s+3)], [1/(s+1), 1/(s+1)]]: det G = (1 - s)/((s+1)^2 (s+3)),
    so the minimal realization below has exactly one transmission zero, at s = +1 (a
    non-minimum-phase MIMO zero although no element of G has one)."""
    a = np.diag([-1.0, -1.0, -3.0])
    b = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    c = np.array([[1.0, 0.0, 2.0], [1.0, 1.0, 0.0]])
    z = transmission_zeros(a, b, c, np.zeros((2, 2)))
    np.testing.assert_allclose(z, [1.0], atol=1e-12)


def test_mimo_2x2_with_invertible_d():
    rng = np.random.default_rng(7)
    a = rng.normal(size=(4, 4))
    b = rng.normal(size=(4, 2))
    c = rng.normal(size=(2, 4))
    d = np.array([[2.0, 0.5], [-0.3, 1.5]])
    z = transmission_zeros(a, b, c, d)
    expected = np.linalg.eigvals(a - b @ np.linalg.solve(d, c))
    np.testing.assert_allclose(np.sort_complex(z), np.sort_complex(expected), atol=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_random_mimo_zeros_make_system_matrix_singular(seed):
    """For a random strictly proper 3x3 system with 6 states there are n - m = 3 finite
    zeros (CB invertible); at each one the Rosenbrock matrix drops rank."""
    rng = np.random.default_rng(seed)
    n, m = 6, 3
    a, b, c = rng.normal(size=(n, n)), rng.normal(size=(n, m)), rng.normal(size=(m, n))
    d = np.zeros((m, m))
    z = transmission_zeros(a, b, c, d)
    assert z.size == n - m
    for s in z:
        p = np.block([[a - s * np.eye(n), b], [c, d]])
        sv = np.linalg.svd(p, compute_uv=False)
        assert sv[-1] < 1e-9 * sv[0]


def test_no_finite_zeros_and_errors():
    a, b = _companion([1.0, 3.0, 2.0])
    c = np.array([[1.0, 0.0]])  # 1/((s+1)(s+2)): no finite zero
    assert transmission_zeros(a, b, c, np.zeros((1, 1))).size == 0
    with pytest.raises(ValueError, match="square"):
        transmission_zeros(a, b, np.eye(2), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="degenerate"):
        transmission_zeros(a, b, np.zeros((1, 2)), np.zeros((1, 1)))
