"""Generic linear-analysis tools: finite-difference Jacobians, poles, transmission zeros.

No physics lives here.  The functions work on any right-hand side in the
python-control convention ``f(t, x, u, params) -> xdot`` and on plain
state-space matrices.

* :func:`jacobians` -- ``A = df/dx`` and ``B = df/du`` by central differences
  with a per-component step; one-sided (second order, pointing inward) where a central step
  would leave the domain of ``f`` (a box, or an ``inside`` predicate).
* :func:`poles` -- eigenvalues of ``A``, sorted by real part, largest first.
* :func:`transmission_zeros` -- invariant zeros of ``(A, B, C, D)`` from the
  Rosenbrock system pencil.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np
import scipy.linalg

__all__ = ["jacobians", "poles", "transmission_zeros", "DEFAULT_REL_STEP"]

#: Default relative step eps**(1/3) (about 6.06e-6) of the central differences in :func:`jacobians`.
DEFAULT_REL_STEP: float = float(np.finfo(float).eps) ** (1.0 / 3.0)


def _per_component(value: Any, n: int, name: str, default: float) -> np.ndarray:
    """A length-``n`` float array from ``None`` (-> ``default``), a scalar or a length-``n`` array."""
    if value is None:
        return np.full(n, default)
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} has shape {np.shape(value)}; allowed: a scalar or a 1-D array "
                         f"of length {n} (the states followed by the inputs)")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"{name}={arr.tolist()} is not allowed: every entry must be finite and > 0")
    return arr


def jacobians(f: Callable[[float, np.ndarray, np.ndarray, Any], Any], x0, u0, params=None,
              t: float = 0.0, rel_step=None, abs_step=None, *, lower=None, upper=None,
              inside: Callable[[np.ndarray, np.ndarray], bool] | None = None,
              domain_errors: tuple[type[BaseException], ...] = (), return_directions: bool = False):
    """Jacobians ``A = df/dx`` and ``B = df/du`` of ``f(t, x, u, params)`` by finite differences:
    central, or one-sided where a central step would leave the domain of ``f``.

    Parameters
    ----------
    f : callable
        Right-hand side ``f(t, x, u, params) -> xdot`` (python-control convention); it must
        accept and return 1-D numpy arrays (``xdot`` of the length of ``x``).
    x0 : array_like, shape (n,)
        Linearization state (any units; the Jacobian carries ``unit(xdot_i)/unit(x_j)``).
    u0 : array_like, shape (m,)
        Linearization input.
    params : object, optional
        Passed through to ``f`` unchanged.
    t : float, optional
        Time passed to ``f`` [s].
    rel_step : float or array_like of shape (n + m,), optional
        Relative step ``r_j``.  Default ``eps**(1/3)`` (:data:`DEFAULT_REL_STEP`, about 6.1e-6).
    abs_step : float or array_like of shape (n + m,), optional
        Typical magnitude ``typical_j`` of each state, then each input, in their own units.
        Default 1.0 for every component.  Give the size a component *could* reasonably have
        (e.g. 0.01 rad for ``alpha``, 1e-3 m for a modal coordinate) so that a component that
        happens to be zero at the linearization point still gets a step matched to its scale.
    lower, upper : float or array_like of shape (n + m,), optional
        The box of ``z = [x, u]`` where ``f`` is defined (default unbounded, ``-inf``/``inf`` for
        no bound on a component).  ``z0`` must lie in it.
    inside : callable, optional
        ``inside(x, u) -> bool``: False where ``f`` is not defined although the point is in the
        box (e.g. a Mach number ``V / a(h)`` that couples two components).
    domain_errors : tuple of exception types, optional
        Exceptions of ``f`` that mean "outside its domain" (e.g. the model's
        :class:`~hsv_components.errors.OutOfDomainError`): a step point where ``f`` raises one
        of them is treated as outside the box.  Default: none (every exception propagates).
    return_directions : bool, optional
        Also return the direction used per component of ``z``.

    Returns
    -------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    directions : ndarray of int, shape (n + m,)
        Only with ``return_directions``: 0 central, +1 forward, -1 backward.

    Raises
    ------
    ValueError
        For bad arguments, ``z0`` outside the box, or a component that cannot be stepped in
        either direction inside the domain.

    Notes
    -----
    Column ``j`` is ``(f(z + h_j e_j) - f(z - h_j e_j)) / (2 h_j)`` with ``z = [x0, u0]`` and::

        h_j = r_j * max(|z_j|, typical_j)

    **Why eps**(1/3).**  The central difference has a truncation error of about
    ``h^2 |f'''| / 6`` and a round-off error of about ``eps |f| / h`` (each evaluation of ``f``
    is correct to a few ulps of ``|f|``).  Their sum is smallest at
    ``h = (3 eps |f| / |f'''|)^(1/3)``; if ``f`` varies on the scale ``s`` of its argument
    (``|f'''| ~ |f| / s^3``) that is ``h ~ eps^(1/3) s``, with a total error of order
    ``eps^(2/3)``, about 4e-11 relative.  The scale ``s`` is taken as the larger of the current
    magnitude ``|z_j|`` and the user's typical magnitude, so that ``alpha = 0`` or ``Q = 0`` do
    not produce a zero (or denormal) step.  Each step is made exactly representable
    (``h = (z + h) - z``) so that the divisor is the step actually taken.

    **On the boundary of the domain.**  Where ``z0 + h_j e_j`` or ``z0 - h_j e_j`` is outside the
    box, not ``inside`` or makes ``f`` raise one of ``domain_errors``, column ``j`` is the
    one-sided three-point difference pointing inward,
    ``(-3 f(z) + 4 f(z + s h e_j) - f(z + 2 s h e_j)) / (2 s h)`` for the direction ``s = +-1``
    (written for the spacings actually taken): second order like the central one, with a
    truncation error of about ``h^2 |f'''| / 3``, twice the central one's bound ``h^2 |f'''| / 6``
    (Fornberg, Math. Comp. 51, 1988, the weights of the three-point one-sided stencil).  If the
    far point ``z + 2 s h e_j`` is outside too, the first-order two-point difference is used.  This
    is what a trim on an input limit (phi = 1.1 at the highest trimmable altitude) or on the edge
    of the flight envelope needs, where a central step would make ``f`` raise.

    Cost: ``2 (n + m) + 1`` evaluations of ``f`` (the extra one checks the output length, and is
    the centre of the one-sided differences), plus one per one-sided column.
    """
    x0 = np.array(x0, dtype=float).reshape(-1)
    u0 = np.array(u0, dtype=float).reshape(-1)
    n, m = x0.size, u0.size
    rel = _per_component(rel_step, n + m, "rel_step", DEFAULT_REL_STEP)
    typical = _per_component(abs_step, n + m, "abs_step", 1.0)
    lo = _bounds(lower, n + m, "lower", -np.inf)
    hi = _bounds(upper, n + m, "upper", np.inf)
    z0 = np.concatenate((x0, u0))
    outside = [j for j in range(n + m) if not (lo[j] <= z0[j] <= hi[j])]
    if outside:
        j = outside[0]
        raise ValueError(f"z0[{j}]={float(z0[j])!r} is outside the allowed range [{float(lo[j])!r},"
                         f" {float(hi[j])!r}] of the finite differences (lower/upper)")
    steps = rel * np.maximum(np.abs(z0), typical)

    def ok(z) -> bool:
        if not (np.all(z >= lo) and np.all(z <= hi)):
            return False
        return inside is None or bool(inside(z[:n].copy(), z[n:].copy()))

    def ev(z) -> np.ndarray | None:
        """f at z, or None where z is outside the domain."""
        if not ok(z):
            return None
        try:
            return np.asarray(f(t, z[:n].copy(), z[n:].copy(), params), dtype=float).reshape(-1)
        except domain_errors:
            return None

    f0 = np.asarray(f(t, x0.copy(), u0.copy(), params), dtype=float).reshape(-1)
    if f0.size != n:
        raise ValueError(f"f returned {f0.size} derivatives for a state of length {n}")
    jac = np.empty((n, n + m))
    directions = np.zeros(n + m, dtype=int)
    for j in range(n + m):
        zp = z0.copy()
        zm = z0.copy()
        zp[j] = z0[j] + steps[j]
        zm[j] = z0[j] - steps[j]
        fp, fm = ev(zp), ev(zm)
        ok_p, ok_m = fp is not None, fm is not None
        if ok_p and ok_m:
            width = zp[j] - zm[j]  # exactly representable spacing actually used
            jac[:, j] = (fp - fm) / width
            continue
        if not (ok_p or ok_m):
            raise ValueError(f"component {j} of z = [x, u] (value {float(z0[j])!r}) cannot be stepped"
                             f" by {steps[j]:.3g} in either direction inside the domain of f"
                             f" (bounds [{float(lo[j])!r}, {float(hi[j])!r}])")
        sign = 1 if ok_p else -1
        directions[j] = sign
        z1 = zp if ok_p else zm
        z2 = z0.copy()
        z2[j] = z0[j] + 2.0 * sign * steps[j]
        d1 = z1[j] - z0[j]  # the spacings actually taken
        f1 = fp if ok_p else fm
        f2 = ev(z2)
        if f2 is not None:
            d2 = z2[j] - z0[j]
            # the slope at z0 of the parabola through (0, f0), (d1, f1), (d2, f2)
            jac[:, j] = (-(d1 + d2) / (d1 * d2) * f0 + d2 / (d1 * (d2 - d1)) * f1
                         - d1 / (d2 * (d2 - d1)) * f2)
        else:
            jac[:, j] = (f1 - f0) / d1
    if return_directions:
        return jac[:, :n], jac[:, n:], directions
    return jac[:, :n], jac[:, n:]


def _bounds(value: Any, n: int, name: str, default: float) -> np.ndarray:
    """A length-``n`` bound array from ``None`` (-> ``default``), a scalar or a length-``n`` array."""
    if value is None:
        return np.full(n, default)
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,) or np.any(np.isnan(arr)):
        raise ValueError(f"{name} has shape {np.shape(value)} or a NaN; allowed: a scalar or a 1-D"
                         f" array of length {n} (the states followed by the inputs), +-inf for no bound")
    return arr


def poles(A) -> np.ndarray:
    """Eigenvalues of the square matrix ``A`` sorted by real part, largest (least stable) first.

    Ties in the real part (complex pairs) are ordered by imaginary part, positive first.
    Returns a complex array of length ``n`` [1/s if ``A`` is in 1/s].

    Parameters
    ----------
    A : array_like
        Square matrix, shape (n, n).

    Returns
    -------
    numpy.ndarray
        The eigenvalues, complex, shape (n,).

    Raises
    ------
    ValueError
        If ``A`` is not a square 2-D matrix.
    """
    a = np.asarray(A, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"A has shape {a.shape}; allowed: a square 2-D matrix")
    ev = scipy.linalg.eigvals(a).astype(complex)
    order = np.lexsort((-ev.imag, -ev.real))
    return ev[order]


def _deflate_infinite_zeros(a, b, c, d, rank_tol):
    """Remove the infinite-zero structure of a square system (Emami-Naeini & Van Dooren 1982).

    Returns a system ``(a, b, c, d)`` with the same finite invariant zeros whose ``d`` has
    full row rank, by repeating: compress the rows of ``d`` (SVD); the output rows with a zero
    feedthrough, ``c2``, have ``rho = rank(c2)``; rotate the state so that ``c2 = [0, c22]``
    with ``c22`` of full column rank; then the polynomial (unimodular) row operation that
    uses the constant rows ``[0, c22, 0]`` of the pencil to clear the ``x2`` column removes
    ``rho`` states and gives the smaller system ``A11, B1, [C11; A21], [D1; B2]``.
    """
    n = a.shape[0]
    p = c.shape[0]
    while True:
        if d.size:
            ud, sd, _ = np.linalg.svd(d)
            sigma = int(np.sum(sd > rank_tol))
        else:
            ud, sigma = np.eye(p), 0
        if sigma == p or n == 0:
            return a, b, c, d
        cd = ud.T @ np.hstack((c, d))
        c1, d1 = cd[:sigma, :n], cd[:sigma, n:]
        c2 = cd[sigma:, :n]
        _, s2, v2t = np.linalg.svd(c2)
        rho = int(np.sum(s2 > rank_tol))
        if rho < p - sigma:
            raise ValueError("the system is degenerate (the normal rank of its system matrix is "
                             "smaller than its size), so its invariant zeros are not isolated")
        # State basis V = [null space of c2, row space of c2]: c2 V = [0, c22].
        v = np.hstack((v2t[rho:].T, v2t[:rho].T))
        a = v.T @ a @ v
        b = v.T @ b
        c1 = c1 @ v
        k = n - rho
        a, b, c, d = (a[:k, :k], b[:k], np.vstack((c1[:, :k], a[k:, :k])),
                      np.vstack((d1, b[k:])))
        n = k


def transmission_zeros(A, B, C, D, tol: float = 1e-9) -> np.ndarray:
    """Invariant (transmission) zeros of a square system ``(A, B, C, D)``.

    The zeros are the finite generalized eigenvalues ``s`` of the Rosenbrock system pencil::

        P(s) = [[A, B], [C, D]] - s [[I, 0], [0, 0]]

    i.e. the values where ``P(s)`` loses rank; they are computed with
    :func:`scipy.linalg.eig` (QZ) in homogeneous form ``s = a_k / b_k``.

    Parameters
    ----------
    A, B, C, D : array_like
        Shapes (n, n), (n, m), (p, n), (p, m) with ``p == m`` (square system).
    tol : float, optional
        Relative tolerance of the rank decisions of the deflation and of the
        infinite-eigenvalue test, see Notes.

    Returns
    -------
    ndarray of complex
        The finite zeros sorted by real part, largest first (same order as :func:`poles`).

    Raises
    ------
    ValueError
        For inconsistent shapes, a non-square system, or a degenerate one (``det P(s)``
        identically zero, so that the zeros are not isolated).

    Notes
    -----
    **Infinite eigenvalues.**  The right-hand matrix of the pencil is singular (rank ``n`` of
    ``n + m``), so the pencil has at least ``m`` infinite eigenvalues, and more when a
    channel has a relative degree above one.  QZ returns an infinite eigenvalue with
    ``|b_k|`` at round-off level, but one of index ``k`` (a Jordan chain of length ``k``, i.e.
    relative degree ``k - 1``) is ill-conditioned: it comes out as ``|s| ~ ||P|| eps**(-1/k)``,
    which for ``k >= 3`` is not reliably distinguishable from a large finite zero.  Therefore
    the infinite-zero structure is first removed exactly (in exact arithmetic) with the
    rank-revealing reduction of Emami-Naeini & Van Dooren (Automatica 18, 1982): orthogonal
    state rotations plus unimodular row operations, which leave the finite zeros unchanged,
    until the feedthrough ``D_r`` of the reduced system is invertible.  The pencil of the
    reduced system then has exactly ``m`` infinite eigenvalues, all of index one.  Rank
    decisions count a singular value as zero when it is ``<= tol * s_P`` with
    ``s_P = max(1, ||[[A, B], [C, D]]||_1)``.

    **Criterion for dropping.**  A QZ pair ``(a_k, b_k)`` of the reduced pencil is infinite
    when ``|b_k| * s_P <= tol * |a_k|``, i.e. ``|s_k| >= s_P / tol``: with the default
    ``tol = 1e-9`` a zero is kept when it is smaller than 1e9 times the norm of the system
    matrix, far beyond any physically meaningful zero, while the round-off images of the
    index-one infinite eigenvalues (``|s| ~ s_P / eps``) are removed.

    **Non-square systems.**  For ``p != m`` the pencil is rectangular and has no
    generalized eigenvalues; its zeros are the points where its normal rank drops.  The
    same reduction, applied to the system and then to its dual until the pencil is square,
    handles that case; it is not implemented here (``ValueError``).  Square the system down
    by choosing ``m`` outputs (or ``p`` inputs); a random squaring-down adds zeros.
    """
    a = np.atleast_2d(np.asarray(A, dtype=float))
    b = np.asarray(B, dtype=float)
    c = np.asarray(C, dtype=float)
    d = np.asarray(D, dtype=float)
    n = a.shape[0]
    if a.shape != (n, n):
        raise ValueError(f"A has shape {a.shape}; allowed: square (n, n)")
    if b.ndim == 1:
        b = b.reshape(n, 1)
    if c.ndim == 1:
        c = c.reshape(1, n)
    m = b.shape[1]
    p = c.shape[0]
    if d.size == p * m:
        d = d.reshape(p, m)
    if b.shape != (n, m) or c.shape != (p, n) or d.shape != (p, m):
        raise ValueError(f"inconsistent shapes A{a.shape} B{b.shape} C{c.shape} D{d.shape}")
    if p != m:
        raise ValueError(f"transmission_zeros needs a square system; got {p} outputs and "
                         f"{m} inputs (square it down first, see Notes)")
    if not (tol > 0.0):
        raise ValueError(f"tol={tol!r} is not allowed: must be > 0")
    scale = max(1.0, float(np.linalg.norm(np.block([[a, b], [c, d]]), 1)))
    a, b, c, d = _deflate_infinite_zeros(a, b, c, d, tol * scale)
    n = a.shape[0]
    if n == 0:
        return np.empty(0, dtype=complex)
    big = np.block([[a, b], [c, d]])
    e = np.zeros_like(big)
    e[:n, :n] = np.eye(n)
    alpha_h, beta_h = scipy.linalg.eig(big, e, right=False, homogeneous_eigvals=True)
    finite = np.abs(beta_h) * scale > tol * np.abs(alpha_h)
    zeros = (alpha_h[finite] / beta_h[finite]).astype(complex)
    order = np.lexsort((-zeros.imag, -zeros.real))
    return zeros[order]
