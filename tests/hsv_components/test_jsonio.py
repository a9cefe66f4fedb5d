"""Strict JSON (hsv_components.jsonio): null for a non-finite number, never NaN."""
import json
import math

import numpy as np

from hsv_components.jsonio import dumps, to_strict


def test_non_finite_numbers_become_null_and_numpy_becomes_plain_json():
    text = dumps({"a": math.nan, "b": [1.0, math.inf, -math.inf], "c": np.float64(np.nan),
                  "d": np.array([1.5, np.nan]), "e": np.int64(3), "f": "NaN stays a string"})
    assert "NaN," not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.0, None, None], "c": None, "d": [1.5, None],
                                "e": 3, "f": "NaN stays a string"}


def test_default_converts_first_and_its_result_is_strict_too():
    class Odd:
        pass
    assert json.loads(dumps({"x": Odd(), "y": float("nan")}, default=lambda o: math.nan)) == \
        {"x": None, "y": None}
    assert to_strict((1.0, 2)) == [1.0, 2]
