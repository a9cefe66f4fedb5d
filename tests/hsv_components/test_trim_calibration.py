"""Trim, calibration targets, linear dynamics (thesis Section 4.1) and the CLI on the calibrated truth model."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from hsv_components.operating_points.calibration import (TARGETS, THRUST_ARM_TARGET_M,
                                                         THRUST_ARM_TOLERANCE_M,
                                                         effective_thrust_arm_m)
from hsv_components.errors import TrimError
from hsv_components.operating_points.linearize import linearize
from hsv_components.physics.params import CALIBRATION_RANGES, default_parameters, load_calibration
from hsv_components.operating_points.trim import TRIM_TOLERANCE, trim
from hsv_components.physics.truth_model import TruthModel
from hsv_components.units import DEG, FT


@pytest.fixture(scope="module")
def model():
    return TruthModel(default_parameters())


@pytest.fixture(scope="module")
def trim42(model):
    return trim(model, mach=8.89, altitude_m=104_007.0 * FT)


def test_calibration_is_stored_and_inside_its_plausible_ranges():
    cal = load_calibration()
    assert cal is not None
    p = default_parameters()
    assert p.label == "calibrated"
    for name, (lo, hi, why) in CALIBRATION_RANGES.items():
        assert lo <= getattr(p, name) <= hi, f"{name} outside [{lo}, {hi}] ({why})"
        assert getattr(p, name) == cal["parameters"][name]


def test_trim_residuals_vanish(model, trim42):
    r = trim42.residual
    assert np.max(np.abs(r[[0, 1, 2, 4]])) < 1e-8
    assert np.max(np.abs(r[5:])) < 1e-8
    assert r[3] == 0.0  # level flight: h_dot = V sin(0)


def test_table_4_2_calibration_targets_are_met(trim42):
    """Tables 3.1/4.2: |d alpha| <= 0.4 deg, |d delta_e| <= 1 deg, |d phi| <= 0.05 (issue 2)."""
    tgt = TARGETS[0]
    assert abs(trim42.alpha_rad - tgt.alpha_rad) <= 0.4 * DEG
    assert abs(trim42.elevator_rad - tgt.elevator_rad) <= 1.0 * DEG
    assert abs(trim42.fuel_air_ratio - tgt.fuel_air_ratio) <= 0.05


def test_table_4_1_comparison_matches_the_stored_record(model):
    """Table 4.1 is a reported comparison (the thesis calls its trims inexact): the stored
    calibration record must say what the model really gives."""
    tr = trim(model, mach=10.75, altitude_m=98_859.0 * FT)
    row = load_calibration()["targets"][1]
    assert row["alpha_deg"]["model"] == pytest.approx(tr.alpha_rad / DEG, abs=1e-6)
    assert row["alpha_deg"]["error"] == pytest.approx(tr.alpha_rad / DEG - 0.3153, abs=1e-6)


def test_throttle_pitches_the_nose_up_with_the_parker_arm(model, trim42):
    arm = effective_thrust_arm_m(model, trim42)
    assert arm > 0.0
    assert abs(arm - THRUST_ARM_TARGET_M) <= THRUST_ARM_TOLERANCE_M


def test_gamma_trim_climbs_at_v_sin_gamma(model):
    tr = trim(model, mach=9.0, altitude_m=100_000.0 * FT, gamma_rad=1.0 * DEG)
    assert tr.residual[3] == pytest.approx(tr.velocity_m_s * math.sin(1.0 * DEG), rel=1e-12)
    assert np.max(np.abs(tr.residual[[0, 1, 2]])) < 1e-8


def test_section_4_1_dynamics(model, trim42):
    """Thesis Section 4.1 at the Table 3.1 condition: an unstable real short-period pole, a
    right-half-plane zero from delta_e to gamma, a phugoid pair near the origin, and three
    lightly damped flexible pairs near the chosen omega_i."""
    lin = linearize(model, trim42)
    cls = lin.classify()
    sp = cls["short_period_rad_s"]
    assert sp[0] > 0.5 and sp[-1] < -0.5  # one unstable and one stable real root
    assert len(cls["rhp_zero_elevator_gamma_rad_s"]) == 1
    assert cls["rhp_zero_elevator_gamma_rad_s"][0] > 1.0
    assert len(cls["phugoid_rad_s"]) == 1 and abs(cls["phugoid_rad_s"][0]) < 0.1
    flex = cls["flexible_rad_s"]
    assert len(flex) == 3
    for z, w in zip(flex, model.params.mode_frequencies_rad_s):
        assert abs(abs(z) - w) < 0.05 * w
        assert 0.0 < -z.real / abs(z) < 0.1  # lightly damped and stable
    assert np.all(np.isfinite(lin.A)) and np.all(np.isfinite(lin.B))


def test_untrimmable_condition_names_the_limit(model):
    """Mach 10 at the top of the envelope needs more throttle than Table 2.1 allows; Mach 8 at
    120,000 ft would choke the combustor."""
    with pytest.raises(TrimError, match=r"untrimmable: mach=10.*fuel_air_ratio=1\.1 \(limit \[0\.1, 1\.1\]\)"):
        trim(model, mach=10.0, altitude_m=135_000.0 * FT)
    with pytest.raises(TrimError, match=r"untrimmable: mach=8.*total_temperature_ratio_to_choking"):
        trim(model, mach=8.0, altitude_m=120_000.0 * FT)


def test_trim_rejects_a_condition_outside_the_envelope(model):
    from hsv_components.errors import EnvelopeError
    with pytest.raises(EnvelopeError, match="mach=7"):
        trim(model, mach=7.0, altitude_m=100_000.0 * FT)


def test_cli_trim_json_and_error_exit():
    out = subprocess.run([sys.executable, "-m", "orchestration.cli", "trim", "--mach", "8.89",
                          "--altitude-ft", "104007", "--json"], capture_output=True, text=True, check=True)
    d = json.loads(out.stdout)
    assert d["alpha_deg"] == pytest.approx(trim(TruthModel(), mach=8.89,
                                                 altitude_m=104_007 * FT).alpha_rad / DEG, abs=1e-9)
    bad = subprocess.run([sys.executable, "-m", "orchestration.cli", "trim", "--mach", "7",
                          "--altitude-ft", "104007"], capture_output=True, text=True)
    assert bad.returncode == 2
    assert "mach=7 is outside the allowed range [8, 12]" in bad.stderr
