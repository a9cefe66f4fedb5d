"""The embedded Runge--Kutta pairs of hsv_components.integrators (Dormand--Prince 5(4),
Tsitouras 5(4)): the order conditions of both solutions of each tableau from the rooted trees
(J. C. Butcher, "Numerical Methods for Ordinary Differential Equations", Wiley, Ch. 3), the
observed convergence order on a linear ODE with a known solution, and Tsitouras's pair on the
truth model (compiled and plain Python step for step, error following the tolerance)."""
from __future__ import annotations

import math
from fractions import Fraction
from functools import lru_cache

import numpy as np
import pytest
from scipy.linalg import expm

from hsv_components.integrators import DOPRI54, PAIRS, TSIT54, bind_pair, embedded_pair

EPS = np.finfo(float).eps


@lru_cache(maxsize=None)
def rooted_trees(order: int) -> tuple:
    """The rooted trees with ``order`` vertices, each a sorted tuple of its subtrees."""
    if order == 1:
        return ((),)
    found = set()

    def forests(remaining: int, smallest: tuple):
        # multisets of trees of total order ``remaining``, non-decreasing in (order, tree)
        if remaining == 0:
            yield ()
            return
        for k in range(smallest[0], remaining + 1):
            for tree in rooted_trees(k):
                key = (k, tree)
                if key < smallest:
                    continue
                for rest in forests(remaining - k, key):
                    yield (key,) + rest

    for forest in forests(order - 1, (1, ())):
        found.add(tuple(sorted(forest)))
    return tuple(sorted(found))


def density(tree: tuple) -> int:
    """gamma(t): the tree's order times its subtrees' densities."""
    order = 1 + sum(k for k, _ in tree)
    return order * math.prod(density(sub) for _, sub in tree)


def stage_weights(tree: tuple, a: list) -> list:
    """Phi_i(t) for every stage (exact rational arithmetic on the float coefficients)."""
    s = len(a)
    v = [Fraction(1)] * s
    for _, sub in tree:
        w = stage_weights(sub, a)
        aw = [sum((a[i][j] * w[j] for j in range(s)), Fraction(0)) for i in range(s)]
        v = [v[i] * aw[i] for i in range(s)]
    return v


def residuals(pair, weights, order: int):
    """max over the trees of ``order`` of |sum_i w_i Phi_i(t) - 1/gamma(t)|, and the same
    relative to the sum of the terms' magnitudes (the rounding scale of the condition)."""
    s = pair.stages
    a = [[Fraction(pair.a[i * s + j]) for j in range(s)] for i in range(s)]
    worst, worst_rel = 0.0, 0.0
    for tree in rooted_trees(order):
        phi = stage_weights(tree, a)
        terms = [weights[i] * phi[i] for i in range(s)]
        r = abs(float(sum(terms) - Fraction(1, density(tree))))
        scale = float(sum(abs(t) for t in terms))
        worst, worst_rel = max(worst, r), max(worst_rel, r / max(scale, 1.0))
    return worst, worst_rel


def test_tree_counts():
    assert [len(rooted_trees(n)) for n in range(1, 7)] == [1, 1, 2, 4, 9, 20]
    assert density(((1, ()), (1, ()))) == 3 and density(((2, ((1, ()),)),)) == 6


@pytest.mark.parametrize("pair", list(PAIRS.values()), ids=list(PAIRS))
def test_order_conditions_hold_to_rounding_and_the_orders_are_exact(pair):
    s = pair.stages
    b = [Fraction(v) for v in pair.b]
    b_embedded = [Fraction(pair.b[i]) - Fraction(pair.e[i]) for i in range(s)]
    assert pair.order == 5 and pair.embedded_order == 4 and s == 7
    for order in range(1, 6):
        _, rel = residuals(pair, b, order)
        assert rel < 16 * EPS, (pair.key, "b", order, rel)
    for order in range(1, 5):
        _, rel = residuals(pair, b_embedded, order)
        assert rel < 16 * EPS, (pair.key, "b^", order, rel)
    # and not one order more: the pair is exactly 5(4)
    assert residuals(pair, b, 6)[0] > 1e-5
    assert residuals(pair, b_embedded, 5)[0] > 1e-5
    # FSAL: the last row is b at node 1; the nodes are the row sums
    assert pair.c[0] == 0.0 and abs(pair.c[-1] - 1.0) < 4 * EPS


def test_tsitouras_nodes_and_error_weights_derive_from_the_tableau():
    """The paper's nodes (c2..c5) are the row sums of its a, and its error weights are what the
    order-4 conditions on b^ = b - e give with b^_7 = 1/66 (least squares in exact arithmetic
    over the 8 conditions for the 6 unknowns e_1..e_6)."""
    c = TSIT54.c
    for got, want in zip(c[1:5], (0.161, 0.327, 0.9, 0.9800255409045097)):
        assert abs(got - want) < 1e-15
    s = 7
    a = [[Fraction(TSIT54.a[i * s + j]) for j in range(s)] for i in range(s)]
    rows = [stage_weights(t, a) for n in range(1, 5) for t in rooted_trees(n)]
    e7 = Fraction(-1, 66)  # e = b - b^ and b_7 = 0
    normal = [[sum(r[i] * r[j] for r in rows) for j in range(6)] for i in range(6)]
    rhs = [sum(-r[i] * r[6] * e7 for r in rows) for i in range(6)]
    for col in range(6):  # Gauss-Jordan, exact
        piv = max(range(col, 6), key=lambda i: abs(normal[i][col]))
        normal[col], normal[piv] = normal[piv], normal[col]
        rhs[col], rhs[piv] = rhs[piv], rhs[col]
        for i in range(6):
            if i != col:
                f = normal[i][col] / normal[col][col]
                normal[i] = [normal[i][j] - f * normal[col][j] for j in range(6)]
                rhs[i] -= f * rhs[col]
    derived = [float(rhs[i] / normal[i][i]) for i in range(6)]
    assert TSIT54.e[6] == float(e7)
    assert np.max(np.abs(np.array(derived) - np.array(TSIT54.e[:6]))) < 1e-13


def _linear_model(k, aux, x, u, out):
    for i in range(len(x)):
        acc = 0.0
        for j in range(len(x)):
            acc += k[i][j] * x[j]
        out[i] = acc


@pytest.mark.parametrize("key", list(PAIRS))
def test_fixed_steps_converge_with_order_five_on_a_linear_ode(key):
    """x' = A x (a damped oscillator and a decaying mode) over 1 s: with the tolerance loose
    and the step bound at T/N, the steps are fixed; halving them divides the error at T by 32."""
    a = np.array([[0.0, 1.0, 0.0], [-9.0, -0.6, 0.0], [0.0, 0.0, -2.0]])
    x0 = [1.0, 0.0, 1.0]
    exact = expm(a) @ np.array(x0)
    step = bind_pair(_linear_model, key)
    errors = []
    for n in (32, 64, 128):  # past Tsitouras's pre-asymptotic range on this problem (~6.6 at 8->16)
        out, stats = [0.0] * 3, [0.0, 0.0, 0.0]
        h_max = 1.0 / n
        step(a.tolist(), None, list(x0), None, 1.0, 0.5, [1e6] * 3, h_max, h_max, out, stats)
        assert stats[0] == n and stats[1] == 0 and stats[2] == 6 * n + 1  # fixed steps, FSAL
        errors.append(float(np.max(np.abs(np.array(out) - exact))))
    orders = [math.log2(e0 / e1) for e0, e1 in zip(errors[:-1], errors[1:])]
    assert all(4.7 < p < 5.3 for p in orders), orders  # measured 4.89, 4.86 (DP); 5.11, 5.07 (Ts)


def test_an_unknown_pair_is_refused_with_the_allowed_ones():
    with pytest.raises(ValueError, match="'rk45'.*dopri54, tsit54"):
        embedded_pair("rk45")
    assert embedded_pair("dopri54") is DOPRI54


@pytest.fixture(scope="module")
def truth_case():
    from hsv_components.operating_points.trim import trim
    from hsv_components.physics.truth_model import TruthModel
    model = TruthModel()
    tr = trim(model, mach=8.89, altitude_m=31701.3, gamma_rad=0.0)
    return model, np.array(tr.state), np.array(tr.input) + np.array([0.002, 0.0])


def test_tsitouras_on_the_truth_model_compiled_and_python_alike_and_following_the_tolerance(truth_case):
    from hsv_components.integrators import ADAPTIVE_STATE_SCALE
    from hsv_components.physics.truth_model import TruthModel
    model, x0, u = truth_case
    if model.jit:
        a = model.advance_adaptive(x0, u, 0.0137, rtol=1e-8, h_try_s=0.002, pair="tsit54")
        b = TruthModel(jit=False).advance_adaptive(x0, u, 0.0137, rtol=1e-8, h_try_s=0.002, pair="tsit54")
        assert np.array_equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2]
    ref = x0.copy()
    for _ in range(50):  # 0.5 s of RK4 at 0.1 ms
        ref = model.advance(ref, u, 0.01, h_max_s=1e-4)
    errs = {}
    for rtol in (1e-6, 1e-8, 1e-10):
        x, h_next = x0.copy(), 0.0
        for _ in range(5):
            x, h_next, _ = model.advance_adaptive(x, u, 0.1, rtol=rtol, h_try_s=h_next, pair="tsit54")
        errs[rtol] = float(np.max(np.abs(x - ref) / np.array(ADAPTIVE_STATE_SCALE)))
    assert errs[1e-6] > 10 * errs[1e-8] > 100 * errs[1e-10]
    with pytest.raises(ValueError, match="pair"):
        model.advance_adaptive(x0, u, 0.1, pair="dopri853")


# ---------------------------------------------------------------------------------------
# hold_error: the local error of a held input (the plants' coupling-error estimate)
def test_hold_error_is_the_held_inputs_local_error_to_third_order_on_a_linear_ode():
    """x' = A x + B u: holding u0 over h where u ramps to u1 errs by
    int_0^h e^(A (h - s)) B du s / h ds (exact, by the augmented-matrix exponential);
    hold_error's (h/2) df + (h^2/6) A df misses it by O(h^3 df) against an error of O(h df): the
    relative miss falls 4x per halving (measured 3.9x; the first term alone would fall 2x)."""
    from hsv_components.integrators import bind_to_model, hold_error
    a = np.array([[-0.5, 1.0, 0.0], [-4.0, -0.8, 0.3], [0.0, 2.0, -3.0]])
    b = np.array([[0.0, 0.2], [1.5, 0.0], [0.0, 0.7]])

    def linear(_k, _aux, x, u, out):
        out[:] = a @ np.asarray(x) + b @ np.asarray(u)

    held_error = bind_to_model(hold_error, linear)
    x = np.array([0.3, -0.1, 0.2])
    u0, u1 = np.array([0.1, -0.2]), np.array([0.25, 0.1])
    misses = []
    for h in (0.2, 0.1, 0.05):
        # [x; u; du/dt]' = [[A, B, 0], [0, 0, I], [0, 0, 0]] [x; u; du/dt]: x(h) for a ramp
        big = np.zeros((7, 7))
        big[:3, :3], big[:3, 3:5], big[3:5, 5:7] = a, b, np.eye(2)
        ramp = expm(big * h) @ np.concatenate([x, u0, (u1 - u0) / h])
        held = expm(big * h) @ np.concatenate([x, u0, np.zeros(2)])
        exact = ramp[:3] - held[:3]
        est = np.empty(3)
        held_error(None, None, x, u0, u1, h, est)
        misses.append(np.max(np.abs(est - exact)) / np.max(np.abs(exact)))
    assert misses[0] < 0.05
    assert 3.5 < misses[0] / misses[1] < 4.5 and 3.5 < misses[1] / misses[2] < 4.5


def test_the_truth_models_hold_error_is_the_same_compiled_and_plain_and_names_its_errors():
    from hsv_components.errors import OutOfDomainError
    from hsv_components.operating_points.trim import trim
    from hsv_components.physics.truth_model import TruthModel
    from hsv_components.thesis import NOMINAL_ALTITUDE_M, NOMINAL_MACH
    fast, slow = TruthModel(jit=True), TruthModel(jit=False)
    tr = trim(slow, mach=NOMINAL_MACH, altitude_m=NOMINAL_ALTITUDE_M, gamma_rad=0.0)
    x = np.array(tr.state) + np.array([1.0, 1e-3, 1e-3, 5.0, 1e-3, 1e-3, 1e-2, 1e-4, 1e-2, 1e-5, 1e-3])
    u0, u1, h = tuple(tr.input), (tr.input[0] + 0.003, tr.input[1] - 0.02), 0.05
    f0 = slow.derivatives(0.0, x, u0)
    d1 = (0.5 * h) * (slow.derivatives(0.0, x, u1) - f0)
    formula = d1 + (h / 3.0) * (slow.derivatives(0.0, x + d1, u0) - f0)
    assert np.array_equal(fast.hold_error(x, u0, u1, h), formula)
    assert np.array_equal(slow.hold_error(x, u0, u1, h), formula)
    for model in (fast, slow):
        with pytest.raises(OutOfDomainError, match="fuel"):
            model.hold_error(x, u0, (u0[0], 5.0), h)
