"""The compiled kernels' domain error: what a kernel raises where the Python model would raise
its named error (:mod:`hsv_components.errors`), and the hook that raises it.

Kept apart from :mod:`hsv_components.jit` (which re-exports both): the truth-model kernel
compiles :func:`error_hook_kernel`, so that kernel's cache key (the digest of its source files)
covers this file, and an edit of the cache machinery in ``jit`` leaves the compiled kernels
valid.
"""
from __future__ import annotations


class KernelDomainError(ValueError):
    """Raised by the compiled error hook; the models catch it and re-run in plain Python."""


def error_hook_kernel(code: int, value: float, lower: float, upper: float) -> None:  # pragma: no cover
    """Compiled stand-in of a raising error hook (only ever compiled): a constant message.

    Parameters
    ----------
    code : int
        Error code (not reported).
    value, lower, upper : float
        The offending value and its range (not reported).

    Raises
    ------
    KernelDomainError
        Always.
    """
    raise KernelDomainError("hsv_components kernel: domain error (re-run in Python for the details)")
