"""The CDM fitted to the truth model: stored fit, reproducibility, Table 2.4 validation."""
from __future__ import annotations

import numpy as np
import pytest

from hsv_components.design_model.cdm import CdmCoefficients, cdm_derivatives
from hsv_components.design_model.cdm_fit import (fit_truth_model_cdm, fitted_cdm_model,
                                                 load_cdm_record, validate)
from hsv_components.physics.params import default_parameters
from hsv_components.operating_points.trim import trim
from hsv_components.physics.truth_model import TruthModel
from hsv_components.units import DEG, FT


def test_stored_fit_is_reproducible_from_the_truth_model():
    """Refitting with the stored seed and sample size gives the stored coefficients (the
    stored file is the output of `hsv-cosim cdm-fit --write`, not a hand-edited table)."""
    rec = load_cdm_record()
    cdm, new = fit_truth_model_cdm(n=rec["samples"]["requested"], seed=rec["samples"]["seed"])
    stored = CdmCoefficients.from_dict(rec["coefficients"]).to_dict()
    fresh = new["coefficients"]
    for key, val in stored.items():
        if key in ("source", "schema"):
            continue
        np.testing.assert_allclose(np.asarray(fresh[key], float), np.asarray(val, float),
                                   rtol=1e-9, atol=1e-12, err_msg=key)


def test_fit_quality_is_reported_per_quantity():
    rep = load_cdm_record()["fit_report"]
    assert set(rep) >= {"lift", "drag", "thrust", "pitch_moment", "modal_force_1"}
    for name, r in rep.items():
        assert 0.7 < r["r2"] <= 1.0, name
        assert r["max_abs"] >= r["rms"] > 0.0


def test_cdm_tracks_the_truth_model_at_the_thesis_trim():
    model = TruthModel(default_parameters())
    tr = trim(model, mach=8.89, altitude_m=104_007 * FT)
    xd = cdm_derivatives(0.0, tr.state, tr.input, fitted_cdm_model())
    assert abs(xd[0]) / FT < 5.0       # ft/s^2
    assert abs(xd[1]) / DEG < 0.1      # deg/s
    assert abs(xd[2]) / DEG < 10.0     # deg/s^2 at this one point


@pytest.mark.slow
def test_table_2_4_validation_targets():
    """Thesis Table 2.4 on 99 truth-model trims (11 per Mach at 9 Mach numbers): the CDM's average
    state derivatives |V_dot| < 5 ft/s^2, |alpha_dot| < 0.1 deg/s, |Q_dot| < 3 deg/s^2 (issue 2)."""
    res = validate()
    assert res["n_trims"] == 99
    machs = [t["mach"] for t in res["trims"]]
    assert all(machs.count(m) == 11 for m in set(machs)) and len(set(machs)) == 9
    t = res["table_2_4"]
    assert abs(t["V_dot_ft_s2"]["cdm_mean"]) < 5.0
    assert abs(t["alpha_dot_deg_s"]["cdm_mean"]) < 0.1
    assert abs(t["Q_dot_deg_s2"]["cdm_mean"]) < 3.0
    for row in t.values():
        assert abs(row["tm_mean"]) < 1e-6  # the truth-model trims are tight
