"""Scenario files written from a scenario's data: TOML tables, arrays of tables and scalars
(a campaign's case files, the benchmarks' variants, the Python API's overrides)."""
from __future__ import annotations

import json
import math
import re
from typing import Any

from .scenario import Scenario


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string (\" \\ \n \uXXXX escapes) is a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} to TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _toml_table(lines: list[str], path: list[str], d: dict, header: str | None) -> None:
    scalars = [k for k, v in d.items() if not isinstance(v, dict) and not _is_table_array(v)]
    if header is not None and (scalars or len(scalars) == len(d) or header.startswith("[[")):
        lines.append(header)  # (a table of tables only needs no header of its own)
    for k, v in d.items():
        if not isinstance(v, dict) and not _is_table_array(v):
            lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
    for k, v in d.items():
        if isinstance(v, dict):
            p = path + [_toml_key(k)]
            lines.append("")
            _toml_table(lines, p, v, f"[{'.'.join(p)}]")
    for k, v in d.items():
        if _is_table_array(v):
            p = path + [_toml_key(k)]
            for item in v:
                lines.append("")
                _toml_table(lines, p, item, f"[[{'.'.join(p)}]]")


def document_to_toml(d: dict, comment: str) -> str:
    """A TOML document for a scenario's nested dict.

    Parameters
    ----------
    d : dict
        Tables, arrays of tables, scalars and arrays.
    comment : str
        The document's first line, ``# comment``.

    Returns
    -------
    str
        The document (ends with a newline).
    """
    lines: list[str] = [f"# {comment}"]
    _toml_table(lines, [], d, None)
    return "\n".join(lines) + "\n"


def scenario_to_toml(sc: Scenario) -> str:
    """A scenario file for ``sc``.

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    str
        Every setting written out; the file loads back to a scenario equal to ``sc``.
    """
    return document_to_toml(sc.model_dump(by_alias=True, exclude_none=True),
                            "a case of a robustness campaign, written by hsv-cosim campaign (orchestration/campaign.py)")
