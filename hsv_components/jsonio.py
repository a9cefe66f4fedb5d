"""Strict JSON for every file and report the project writes: ``null``, never ``NaN``.

Python's :mod:`json` writes ``NaN``, ``Infinity`` and ``-Infinity`` by default, which are not
JSON (RFC 8259) and which other tools (``jq``, JavaScript, most JSON libraries) refuse.
:func:`dumps` writes a non-finite float as ``null`` and numpy scalars and arrays as plain JSON,
with ``allow_nan=False`` so that nothing non-finite can slip through.
"""
from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def to_strict(obj: Any) -> Any:
    """``obj`` with every non-finite float as None and numpy values as Python ones.

    Parameters
    ----------
    obj : Any
        Nested dicts, lists, tuples, numpy arrays and scalars.

    Returns
    -------
    Any
        The converted object (tuples and arrays become lists).
    """
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: to_strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_strict(obj.tolist())
    if isinstance(obj, np.generic):
        return to_strict(obj.item())
    return obj


def dumps(obj: Any, default=None, **kwargs) -> str:
    """:func:`json.dumps` of :func:`to_strict` ``(obj)`` (``allow_nan=False``); ``default``
    converts other objects (applied before the conversion, so its results are strict too).

    Parameters
    ----------
    obj : Any
        The object.
    default : callable, optional
        As in :func:`json.dumps`.
    **kwargs
        Further arguments of :func:`json.dumps`.

    Returns
    -------
    str
        Strict JSON (NaN and infinities as ``null``).
    """
    if default is not None:
        obj = json.loads(json.dumps(obj, default=default, allow_nan=True))
    return json.dumps(to_strict(obj), allow_nan=False, **kwargs)
