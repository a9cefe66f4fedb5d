"""Optional compilation of the model hot paths with numba: one source, two bindings.

The truth-model derivative is scalar Python (``math`` on floats).  Plain CPython runs it in
about 35 us; the issue's budget is 20 us.  numba (a pinned dependency, a wheel on PyPI, no
compiler needed) compiles the *same* functions to machine code.  Nothing is written twice:

* every hot function is written in the subset numba compiles (floats, tuples, ``math``);
* where the Python version raises a rich error (:mod:`hsv_components.errors`), the compiled
  version is built with that name bound to a *kernel variant* that returns NaN instead
  (``KERNEL_VARIANTS`` of :mod:`~hsv_components.gasdynamics` and
  :mod:`~hsv_components.atmosphere`), and the model's own explicit domain checks call an
  error hook that, compiled, raises a plain ``ValueError``;
* the caller (:class:`~hsv_components.truth_model.TruthModel`) catches that and re-runs the
  evaluation in plain Python, where the error is raised with the quantity, its value and
  the allowed range.  The error path is slow; the normal path is compiled.

:func:`compile_kernel` rebinds the globals of a set of functions so that they call each
other's compiled versions, then compiles them with ``numba.njit(cache=True)`` (the cache is
kept under ``$NUMBA_CACHE_DIR``, by default ``~/.cache/hsv-cosim/numba``, so that FMUs
unzipped to fresh temporary folders do not recompile).  Without numba, or with
``HSV_COSIM_JIT=0`` in the environment, :data:`JIT_ENABLED` is False and the models run the
plain Python functions (same results, slower).
"""
from __future__ import annotations

import hashlib
import os
import types
from typing import Callable, Iterable

numba = None
if os.environ.get("HSV_COSIM_JIT", "1").strip().lower() not in ("0", "false", "no", "off"):
    os.environ.setdefault("NUMBA_CACHE_DIR",
                          os.path.join(os.path.expanduser("~"), ".cache", "hsv-cosim", "numba"))
    try:
        import numba  # noqa: F811
    except ImportError:  # the models still run, in plain Python
        numba = None

#: True when the hot paths are compiled with numba.
JIT_ENABLED: bool = numba is not None


#: a function may carry extra ``numba.njit`` options for :func:`compile_kernel` in this
#: attribute (e.g. ``{"inline": "always"}``: inlined into its compiled callers at numba's IR level)
KERNEL_OPTIONS_ATTRIBUTE = "kernel_njit_options"


class KernelDomainError(ValueError):
    """Raised by the compiled error hook; the models catch it and re-run in plain Python."""


def rebind(func: Callable, **bindings: Callable) -> Callable:
    """A plain-Python copy of ``func`` whose global names in ``bindings`` mean something else."""
    ns = dict(func.__globals__)
    ns.update(bindings)
    f = types.FunctionType(func.__code__, ns, func.__name__, func.__defaults__, func.__closure__)
    f.__qualname__ = func.__qualname__
    f.__doc__ = func.__doc__
    return f


def compile_kernel(functions: Iterable[Callable], bindings: dict[str, Callable],
                   tag: str = "kernel") -> dict[str, Callable]:
    """Compile ``functions`` (and ``bindings``) so that they call each other compiled.

    Parameters
    ----------
    functions : iterable of functions
        The functions to compile, each under its own ``__name__``; a function's
        :data:`KERNEL_OPTIONS_ATTRIBUTE` attribute, if it has one, adds ``numba.njit`` options.
    bindings : dict
        Global name -> function to use *instead* of what the name means in the defining
        module (a kernel variant or an error hook); compiled too.
    tag : str
        Appended to the compiled functions' qualified names, so that two kernels that bind
        the same function differently (the RK4 of the truth model and of the CDM) keep
        separate cache entries.  A digest of the source files of every function of the
        kernel is appended too: numba checks a cache entry only against the file of *its*
        function, and a compiled caller inlines its callees, so without the digest an edit of
        the truth model would leave the cached ``rk4_advance`` running the old model.

    Returns
    -------
    dict
        ``__name__`` (and binding name) -> compiled dispatcher; empty without numba.
    """
    if numba is None:
        return {}
    table: dict[str, Callable] = {}
    pending: list[tuple[str, Callable]] = [(f.__name__, f) for f in functions]
    pending += list(bindings.items())
    tag = f"{tag}_{_sources_digest(func for _, func in pending)}"
    namespaces: dict[int, dict] = {}
    for name, func in pending:
        mod_globals = func.__globals__
        ns = namespaces.get(id(mod_globals))
        if ns is None:
            ns = dict(mod_globals)
            namespaces[id(mod_globals)] = ns
        rebound = types.FunctionType(func.__code__, ns, func.__name__, func.__defaults__,
                                     func.__closure__)
        rebound.__qualname__ = f"{func.__qualname__}__{tag}"
        compiled = numba.njit(cache=True, **getattr(func, KERNEL_OPTIONS_ATTRIBUTE, {}))(rebound)
        table[name] = compiled
        table.setdefault(func.__name__, compiled)  # its own name, for its callers
    for ns in namespaces.values():  # every namespace sees every compiled function
        ns.update(table)
    return table


def _sources_digest(functions: Iterable[Callable]) -> str:
    """Short SHA-256 of the source files that define ``functions`` (the kernel's cache key)."""
    functions = list(functions)
    digest = hashlib.sha256()
    for path in sorted({f.__code__.co_filename for f in functions}):
        digest.update(path.encode())
        try:
            with open(path, "rb") as fh:
                digest.update(fh.read())
        except OSError:  # no source file (frozen or zipped): the byte code stands in for it
            for f in functions:
                if f.__code__.co_filename == path:
                    digest.update(f.__code__.co_code)
    return digest.hexdigest()[:12]


def error_hook_kernel(code: int, value: float, lower: float, upper: float) -> None:  # pragma: no cover
    """Compiled stand-in of a raising error hook (only ever compiled): a constant message."""
    raise KernelDomainError("hsv_components kernel: domain error (re-run in Python for the details)")
