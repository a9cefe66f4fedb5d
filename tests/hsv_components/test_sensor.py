"""Sensor model: exact lag, bias, seeded counter-based noise, independence of the step slicing."""
from __future__ import annotations

import math
import random

import numpy as np
import pytest

from hsv_components.control.sensor import (CHANNEL_NAMES, N_CHANNELS, ChannelErrors, SensorModel,
                                           SensorParameters, channel_index, sample_index,
                                           standard_normal_samples)
from hsv_components.units import DEG

ALPHA = channel_index("alpha_rad")
MACH = channel_index("mach")
TRUE = [8.89, 0.001, 0.035, 0.002, 31701.3, 2690.0, 0.036, 0.01, -0.02, 0.003, 0.75]


def _model(seed=0, interval=0.01, **channels):
    return SensorModel(SensorParameters(channels, seed, interval))


def test_channels_cover_every_measured_input_of_the_controllers():
    imc = {"mach", "flight_path_angle_rad", "alpha_rad", "pitch_rate_rad_s", "altitude_m", "eta1_m",
           "eta2_m", "eta3_m", "fuel_air_ratio"}
    lqr = {"velocity_m_s", "alpha_rad", "pitch_rate_rad_s", "altitude_m", "pitch_angle_rad",
           "fuel_air_ratio"}
    assert (imc | lqr) - set(CHANNEL_NAMES) == set()
    assert CHANNEL_NAMES[:3] == ("mach", "flight_path_angle_rad", "alpha_rad")  # noise keys: stable order


def test_all_zero_is_a_pass_through():
    m = _model()
    y = m.initial_state(TRUE)
    assert m.measure(y, 0.0) == TRUE
    u2 = [v * 1.01 for v in TRUE]
    y = m.advance(y, u2, 0.37)
    assert m.measure(y, 0.37) == u2


def test_bias_is_added():
    m = _model(alpha_rad=ChannelErrors(bias=0.05 * DEG), mach=ChannelErrors(bias=-0.01))
    out = m.measure(m.initial_state(TRUE), 1.0)
    assert out[ALPHA] == TRUE[ALPHA] + 0.05 * DEG and out[MACH] == TRUE[MACH] - 0.01
    assert [o for i, o in enumerate(out) if i not in (ALPHA, MACH)] == [
        v for i, v in enumerate(TRUE) if i not in (ALPHA, MACH)]


def test_lag_is_exact_against_the_closed_form():
    tau = 0.02
    m = _model(alpha_rad=ChannelErrors(lag_time_constant_s=tau))
    y0 = m.initial_state(TRUE)
    u = list(TRUE)
    u[ALPHA] = TRUE[ALPHA] + 1 * DEG  # a step of the true value, held
    t, y = 0.0, y0
    for h in (1e-4, 0.003, 0.01, 0.02, 0.1):
        y = m.advance(y, u, h)
        t += h
        exact = u[ALPHA] + (TRUE[ALPHA] - u[ALPHA]) * math.exp(-t / tau)
        assert y[ALPHA] == pytest.approx(exact, rel=1e-14)
        assert [v for i, v in enumerate(y) if i != ALPHA] == [v for i, v in enumerate(u) if i != ALPHA]
    # one step of the total length gives the same (exactness for a held input)
    assert m.advance(y0, u, t)[ALPHA] == pytest.approx(y[ALPHA], rel=1e-15)


def test_a_settled_lag_stays_bit_exact():
    m = _model(alpha_rad=ChannelErrors(lag_time_constant_s=0.5))
    y = m.initial_state(TRUE)
    for _ in range(100):
        y = m.advance(y, TRUE, 0.013)
    assert y == TRUE


def test_noise_statistics():
    sigma = 0.02 * DEG
    m = _model(seed=11, alpha_rad=ChannelErrors(noise_std=sigma), mach=ChannelErrors(noise_std=1e-3))
    y = m.initial_state(TRUE)
    n = 20000
    samples = np.array([m.measure(y, k * 0.01 + 0.005) for k in range(n)])
    e = samples[:, ALPHA] - TRUE[ALPHA]
    # mean within 4 standard errors, std within 4 standard errors of a normal's sample std
    assert abs(e.mean()) < 4 * sigma / math.sqrt(n)
    assert abs(e.std() / sigma - 1) < 4 / math.sqrt(2 * n)
    em = samples[:, MACH] - TRUE[MACH]
    assert abs(em.std() / 1e-3 - 1) < 4 / math.sqrt(2 * n)
    # white: lag-1 autocorrelation and the cross-correlation of two channels within 4/sqrt(n)
    assert abs(np.corrcoef(e[:-1], e[1:])[0, 1]) < 4 / math.sqrt(n)
    assert abs(np.corrcoef(e, em)[0, 1]) < 4 / math.sqrt(n)
    # normal: 4.55 % beyond 2 sigma
    assert abs(np.mean(np.abs(e) > 2 * sigma) - 0.0455) < 4 * math.sqrt(0.0455 * 0.9545 / n)
    # no noise on the other channels
    assert np.all(samples[:, 3] == TRUE[3])


def test_noise_is_held_over_each_sample_interval():
    m = _model(seed=3, interval=0.05, alpha_rad=ChannelErrors(noise_std=1.0))
    y = m.initial_state(TRUE)
    inside = {m.measure(y, t)[ALPHA] for t in np.linspace(0.10, 0.1499, 37)}
    assert len(inside) == 1
    assert m.measure(y, 0.15)[ALPHA] not in inside
    assert m.measure(y, 0.3)[ALPHA] == m.measure(y, 0.1 + 0.1 + 0.1)[ALPHA]  # 0.30000000000000004


def test_sample_index_boundaries():
    assert sample_index(0.03, 0.01) == 3  # 0.03 / 0.01 = 2.9999999999999996
    assert sample_index(0.03 - 1e-9, 0.01) == 2  # one master tick before the boundary
    assert sample_index(0.0, 0.01) == 0 and sample_index(-0.001, 0.01) == -1
    assert sample_index(2199.99 + 1e-9, 0.01) == 219999
    assert sample_index(0.1 + 0.2, 0.1) == 3


def test_same_seed_same_noise_other_seed_other_noise():
    a = [standard_normal_samples(5, k) for k in range(50)]
    assert a == [standard_normal_samples(5, k) for k in range(50)]
    b = [standard_normal_samples(6, k) for k in range(50)]
    assert all(x != y for ra, rb in zip(a, b) for x, y in zip(ra, rb))
    # the channels of one sample differ, and a channel is a function of (seed, channel, k) only
    assert len(set(a[0])) == N_CHANNELS
    assert standard_normal_samples(5, 7, n_channels=4) == a[7][:4]
    # large and negative seeds and sample indices are keys too (mod 2**64)
    assert standard_normal_samples(-1, 3) == standard_normal_samples(2**64 - 1, 3)
    assert standard_normal_samples(0, -1) != standard_normal_samples(0, 1)


def test_noise_does_not_depend_on_the_step_slicing():
    """1 step vs 100 steps vs random steps, with lag and noise: the same noise at common times,
    the same lag (to rounding), and a retaken step (rollback) changes nothing."""
    params = dict(alpha_rad=ChannelErrors(0.05 * DEG, 0.02 * DEG, 0.02),
                  mach=ChannelErrors(0.0, 1e-3, 0.0), altitude_m=ChannelErrors(0.0, 3.0, 0.1))

    held = [v * 1.001 for v in TRUE]  # the lags move from TRUE towards it

    def run(steps, retake=False):
        m = _model(seed=42, **params)
        y = m.initial_state(TRUE)
        t, noise = 0.0, {}
        for h in steps:
            if retake:  # a rejected attempt of a longer step, then the real one
                m.advance(y, held, 2 * h)
                m.measure(y, t + 2 * h)
            y = m.advance(y, held, h)
            t += h
            noise[round(t, 9)] = (m.noise(t), m.measure(y, t))
        return y, noise

    y1, n1 = run([1.0])
    y100, n100 = run([0.01] * 100)
    rng = random.Random(1)
    r = [rng.uniform(1e-3, 1.0) for _ in range(60)]
    steps = [v / sum(r) for v in r[:-1]]
    steps.append(1.0 - sum(steps))
    assert steps[-1] > 0
    yr, nr = run(steps)
    yrr, nrr = run(steps, retake=True)
    assert nr == nrr and yr == yrr
    # t = 1.0 and the sum of 100 x 0.01 (1.0000000000000007) are the same sample: the same noise
    assert n1[1.0][0] == n100[1.0][0] == nr[1.0][0] and n1[1.0][0][ALPHA] != 0.0
    assert n1[1.0][1][MACH] == n100[1.0][1][MACH] == nr[1.0][1][MACH]  # no lag: bit-identical
    assert np.allclose(y1, y100, rtol=1e-14, atol=0) and np.allclose(y1, yr, rtol=1e-14, atol=0)
    assert y1[ALPHA] != TRUE[ALPHA]  # the lag moved
    fresh = _model(seed=42, **params)
    for t, (noise, meas) in list(n100.items()) + list(nr.items()):  # a function of time only
        assert noise == fresh.noise(t)
        assert meas[MACH] == held[MACH] + noise[MACH]


@pytest.mark.parametrize("kwargs, match", [
    ({"alpha_rad": ChannelErrors(noise_std=-1e-3)}, r"alpha_rad: noise_std=-0.001 must be >= 0"),
    ({"mach": ChannelErrors(lag_time_constant_s=-0.1)}, r"mach: lag_time_constant_s=-0.1 must be >= 0"),
    ({"altitude_m": ChannelErrors(bias=math.nan)}, r"altitude_m: bias=nan must be finite"),
    ({"eta1_m": ChannelErrors(noise_std=math.inf)}, r"eta1_m: noise_std=inf must be finite"),
    ({"alpha_deg": ChannelErrors()}, r"sensor channel 'alpha_deg' unknown"),
])
def test_bad_channel_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SensorParameters(kwargs)


@pytest.mark.parametrize("interval", [0.0, -0.01, math.nan, math.inf])
def test_bad_sample_interval(interval):
    with pytest.raises(ValueError, match=r"noise_sample_interval_s=.* must be finite and > 0"):
        SensorParameters({}, 0, interval)


def test_bad_seed_and_inputs():
    with pytest.raises(ValueError, match=r"noise_seed=1.5 must be an integer"):
        SensorParameters({}, 1.5)
    m = _model()
    bad = list(TRUE)
    bad[ALPHA] = math.nan
    with pytest.raises(ValueError, match=r"true values not finite: \{'alpha_rad': nan\}"):
        m.initial_state(bad)
    with pytest.raises(ValueError, match=r"must have 11 values"):
        m.advance(TRUE, TRUE[:3], 0.01)
    with pytest.raises(ValueError, match=r"step_s=-0.01 must be finite and >= 0"):
        m.advance(TRUE, TRUE, -0.01)
