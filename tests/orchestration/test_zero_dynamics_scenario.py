"""The shipped scenario ``zero_dynamics`` (thesis Section 4.2, Table 4.1, Fig. 4.2): its start is the
library's, and through the plant and zero-dynamics controller FMUs alpha diverges at the rate of
:func:`hsv_components.control.zero_dynamics.simulate_zero_dynamics` while M and gamma are held."""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from hsv_components.state import STATE_NAMES, StateIndex as S
from hsv_components.units import DEG
from hsv_components.control.zero_dynamics import (default_models, divergence_rate,
                                                  simulate_zero_dynamics, zero_dynamics_equilibrium)

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "zero_dynamics.toml"


@pytest.fixture(scope="module")
def library():
    """The library's run from the same start (equilibrium + 0.01 deg, no actuators)."""
    plant, cdm, tr, _ = default_models(None, None, None)
    eq = zero_dynamics_equilibrium(plant, cdm, tr)
    run = simulate_zero_dynamics(model=plant, cdm=cdm, trim_result=tr, start="equilibrium")
    return eq, run


def _until_1_deg(t, alpha, mach, gamma):
    """(time to |alpha - alpha_0| = 1 deg, max |M - M_0|, max |gamma - gamma_0|) before it."""
    d = np.abs(alpha - alpha[0])
    k = int(np.nonzero(d >= 1.0 * DEG)[0][0])
    t1 = t[k - 1] + (1.0 * DEG - d[k - 1]) / (d[k] - d[k - 1]) * (t[k] - t[k - 1])
    return float(t1), float(np.max(np.abs(mach[:k] - mach[0]))), float(np.max(np.abs(gamma[:k] - gamma[0])))


def test_the_initial_state_is_the_library_start(library):
    """The explicit plant state of the scenario is simulate_zero_dynamics(start="equilibrium")'s
    (a recalibration of the truth model or a refit of the CDM makes this fail: update the file)."""
    _, run = library
    params = tomllib.loads(SCENARIO.read_text())["components"]["plant"]["parameters"]
    assert params["init_mode"] == 1
    given = np.array([params["init_altitude_m" if n == "altitude_m" else f"init_{n}"] for n in STATE_NAMES])
    np.testing.assert_allclose(given, run.state[0], rtol=1e-12, atol=1e-15)


@pytest.mark.integration
def test_alpha_diverges_at_the_library_rate_with_mach_and_gamma_held(tmp_path, library):
    from orchestration.results import load_results
    from orchestration.run import run_scenario

    eq, lib = library
    res = run_scenario(SCENARIO, tmp_path / "out", fmu_dir=tmp_path / "fmus", progress=False)
    # the expected end: the plant refuses the first step whose phi command is beyond Table 2.1,
    # where the library's run ends on its input-limit event
    assert not res.completed
    assert "Discard" in res.stop_reason and "fuel_air_ratio" in res.stop_reason, res.stop_reason
    assert lib.stop_reason == "input_limit"
    data, meta = load_results(tmp_path / "out")
    t, alpha = data["time_s"], data["plant.alpha_rad"]
    mach, gamma = data["plant.mach"], data["plant.flight_path_angle_rad"]
    assert meta["end_time_s"] == pytest.approx(lib.stop_time_s, abs=0.01)
    assert np.all(np.isfinite(data["controller.elevator_cmd_rad"]))
    assert np.all(data["controller.law_status"] == 0)

    fit = divergence_rate(t, alpha, eq.alpha_rad)
    lib_fit = divergence_rate(lib.t_s, lib.state[:, S.ALPHA], eq.alpha_rad)
    assert fit.settled and lib_fit.settled
    assert fit.rate_rad_s == pytest.approx(lib_fit.rate_rad_s, rel=0.15)  # measured: 0.1 %

    t1, dmach, dgamma = _until_1_deg(t, alpha, mach, gamma)
    lib_t1, lib_dmach, lib_dgamma = _until_1_deg(lib.t_s, lib.state[:, S.ALPHA], lib.mach, lib.gamma_rad)
    assert t1 == pytest.approx(lib_t1, abs=0.01)
    # M and gamma are held up to the CDM's fit error, as in the library's run
    assert dmach < 2e-3 and dmach == pytest.approx(lib_dmach, rel=0.1)
    assert dgamma < 0.03 * DEG and dgamma == pytest.approx(lib_dgamma, rel=0.1)
