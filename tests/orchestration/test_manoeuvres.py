"""The manoeuvre battery of issue 10 through the co-simulation master and the real FMUs.

Every shipped ``scenarios/manoeuvre_*.toml`` is flown with the controller FMU's defaults (the
limit-aware IMC).  Each one must complete without a Discard, keep alpha inside the Table 2.2
envelope, and settle to |gamma - gamma_r| <= 0.02 deg and |M - M_r| <= 0.01 wherever the command
is reachable; where it is not, the run's limits report must name the limit that bound it.  None
of these commands was used to tune the law (its gains are the thesis's, K2 = 1; the observer
bandwidths and the shaping limits were set from the linear analysis and the thesis scenario).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from orchestration.manoeuvres import response_metrics
from orchestration.results import load_results
from orchestration.run import run_scenario
from orchestration.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
BATTERY = sorted((ROOT / "scenarios").glob("manoeuvre_*.toml"))
pytestmark = [pytest.mark.integration, pytest.mark.slow]
DEG = math.pi / 180.0

#: scenarios whose flight-path command is not reachable, and the limit that must say so
UNREACHABLE_GAMMA = {"manoeuvre_gamma_up_0p3_held": "CEILING_ACTIVE"}


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fmus")


def test_the_battery_is_shipped():
    names = {p.stem for p in BATTERY}
    assert len(names) == 10, names


@pytest.mark.parametrize("path", BATTERY, ids=[p.stem for p in BATTERY])
def test_manoeuvre(path, tmp_path, fmu_dir):
    res = run_scenario(path, tmp_path / "out", fmu_dir=fmu_dir, progress=False)
    assert res.completed, res.stop_reason
    data, meta = load_results(tmp_path / "out")
    sc, _ = load_scenario(path)
    m = response_metrics(data, sc.events)
    alpha = data["plant.alpha_rad"]
    assert -5.0 * DEG < np.min(alpha) and np.max(alpha) < 10.0 * DEG
    assert np.max(alpha) < 8.5 * DEG  # inside the limit-aware law's alpha_r limits plus overshoot
    limits = meta["limits"]["controller"]
    if path.stem in UNREACHABLE_GAMMA:
        flag = UNREACHABLE_GAMMA[path.stem]
        assert flag in limits["at_end"], limits
        assert any(msg.startswith(flag) for msg in limits["not_reached"])
        # levelled off below the ceiling, Mach held
        assert abs(data["plant.flight_path_angle_rad"][-1]) < 0.02 * DEG
        assert abs(data["plant.mach"][-1] - sc.components["plant"].si_parameters()["init_mach"]) < 0.01
        ceiling = data["controller.ceiling_altitude_m"] if "controller.ceiling_altitude_m" in data else None
        h = data["plant.altitude_m"]
        assert np.max(h) - h[0] > 1500.0  # it did climb
        if ceiling is not None:
            assert np.max(h) <= np.max(ceiling) + 1.0
    else:
        assert m.gamma_reached, m
        assert abs(m.gamma_final_error_deg) <= 0.02
        assert limits["not_reached"] == []
    assert m.mach_reached, m
    assert abs(m.mach_final_error) <= 0.01
