"""Sensors of the measured states: bias, band-limited white noise and a first-order lag.

The controllers (IMC, thesis Section 4.3; LQR, Chapter 3) take the plant's states as if they
were measured perfectly.  This block makes the measurement explicit, one channel per measured
quantity (:data:`CHANNELS`), each with three parameters (:class:`ChannelErrors`): a bias b, a
noise standard deviation sigma and a lag time constant tau.  For channel c

    measured_c(t) = y_c(t) + b_c + sigma_c * z_c(k(t)),        tau_c y_c' = u_c - y_c,

with u_c the true value and y_c the lagged value (y_c = u_c when tau_c = 0).

Lag.  Over a step of length h with the true value held (zero-order hold, as every FMU input of
the project), the lag is integrated exactly:
y(t + h) = u + (y(t) - u) exp(-h / tau), written y + (u - y) (-expm1(-h / tau)) so that a
short step loses no digits and a settled lag (y = u) stays bit-exact.  Two steps h1, h2 equal
one step h1 + h2 (to rounding) for a held input.  ``tau = 0`` is no lag: y = u.

Noise.  Band-limited white noise, realized as a sample-and-hold sequence: on
[k T, (k + 1) T) (T = ``noise_sample_interval_s``, k an integer, time measured from t = 0 s)
the noise of channel c is sigma_c z_c(k), with z_c(k) a standard normal number that is a
*deterministic function of (seed, c, k) only* -- counter-based, so the value at time t does not
depend on how a master slices time, on rejected and retaken steps or on FMU state restores.
z_c(k) is made from Philox-4x64-10 (``numpy.random.Philox``, Salmon et al., "Parallel random
numbers: as easy as 1, 2, 3", SC 2011): key (seed mod 2^64, 0), counter started at
(0, k mod 2^64, 0, 0); the 64-bit words 2c and 2c + 1 of that stream, w0 and w1, give
u1 = (floor(w0 / 2^11) + 1) 2^-53 in (0, 1] and u2 = floor(w1 / 2^11) 2^-53 in [0, 1), and
z = sqrt(-2 ln u1) cos(2 pi u2) (Box--Muller: exactly one standard normal per pair of words, no
rejection, so a channel's sample never depends on another channel's).  A time within 64
rounding units of a sample boundary k T counts as on it (the master's clock is integer ticks,
its times carry rounding).  Cost, measured here: about 9 us for all 11 channels of one sample
index with one re-keyed ``Philox`` (27 us with a new ``Philox`` per index; a
``SeedSequence([seed, c, k])`` costs 11 us per channel); the last 16 indices are memoized (a
pure-function cache, not state).

Power spectral density.  A sample-and-hold sequence of variance sigma^2 and hold time T has
the two-sided PSD S(f) = sigma^2 T sinc^2(f T), flat at S0 = sigma^2 T [unit^2/Hz] well below
the band edge 1/(2T) (one-sided G0 = 2 sigma^2 T).  To model white noise of two-sided PSD S0,
choose sigma = sqrt(S0 / T) (Simulink's "Band-Limited White Noise" uses the same relation,
variance = noise power / sample time).  T should be well below the fastest loop time constant.
A co-simulation master stepping with a fixed step of T or T/n has every step boundary on a
sample boundary, where its zero-order hold and this sample-and-hold coincide (``docs/fmus.md``,
HsvSensor: measured cost of noise for the variable-step master).

Errors.  Caller mistakes are ``ValueError`` naming the channel, the parameter, the value and
what is allowed: a non-finite bias, a negative or non-finite standard deviation or time
constant, a sample interval that is not finite and > 0, a non-integer seed, a non-finite true
value, a negative or non-finite step.  Nothing is clipped.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

#: the measured quantities, in channel order (the channel index c of the noise is the position
#: here: append new channels at the end so that existing noise sequences stay the same).  Each
#: entry is (base name, unit suffix); the true value's name is base + suffix (the plant's and
#: the actuator's output names), e.g. ("alpha", "_rad") -> ``alpha_rad``.
CHANNELS: tuple[tuple[str, str], ...] = (
    ("mach", ""),
    ("flight_path_angle", "_rad"),
    ("alpha", "_rad"),
    ("pitch_rate", "_rad_s"),
    ("altitude", "_m"),
    ("velocity", "_m_s"),
    ("pitch_angle", "_rad"),
    ("eta1", "_m"),
    ("eta2", "_m"),
    ("eta3", "_m"),
    ("fuel_air_ratio", ""),
)
#: the true values' names, in channel order
CHANNEL_NAMES: tuple[str, ...] = tuple(base + unit for base, unit in CHANNELS)
N_CHANNELS = len(CHANNELS)
#: default noise sample interval T [s]
DEFAULT_NOISE_SAMPLE_INTERVAL_S = 0.01
#: a time this many rounding units (of t / T) from a sample boundary counts as on it
_BOUNDARY_ULPS = 64.0
_TWO_PI = 2.0 * math.pi
_U53 = 2.0 ** -53
_MASK64 = (1 << 64) - 1
_MEMO_SIZE = 16


def channel_index(name: str) -> int:
    """The channel index of a true value's name (``"alpha_rad"`` -> 2).

    Parameters
    ----------
    name : str
        A name of :data:`CHANNEL_NAMES`.

    Returns
    -------
    int
        Its index.

    Raises
    ------
    ValueError
        For a name that is not in :data:`CHANNEL_NAMES`.
    """
    try:
        return CHANNEL_NAMES.index(name)
    except ValueError:
        raise ValueError(f"sensor channel {name!r} unknown; allowed {list(CHANNEL_NAMES)}") from None


@dataclass(frozen=True, slots=True)
class ChannelErrors:
    """The errors of one sensor channel, in the channel's unit (SI).

    Parameters
    ----------
    bias : float
        Additive constant b [channel unit]; finite.
    noise_std : float
        Standard deviation sigma of the sample-and-hold white noise [channel unit]; finite, >= 0.
    lag_time_constant_s : float
        First-order lag time constant tau [s]; finite, >= 0; 0 = no lag.
    """

    bias: float = 0.0
    noise_std: float = 0.0
    lag_time_constant_s: float = 0.0

    def check(self, channel: str) -> None:
        """Raise ``ValueError`` naming ``channel`` for a bad value (see the class doc).

        Parameters
        ----------
        channel : str
            The channel's name (in the message).

        Raises
        ------
        ValueError
            For a value that is not a finite real number, or a negative noise or lag.
        """
        for what, value in (("bias", self.bias), ("noise_std", self.noise_std),
                            ("lag_time_constant_s", self.lag_time_constant_s)):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"sensor channel {channel}: {what}={value!r} must be a real number")
            if not math.isfinite(value):
                raise ValueError(f"sensor channel {channel}: {what}={value!r} must be finite")
        if self.noise_std < 0.0:
            raise ValueError(f"sensor channel {channel}: noise_std={self.noise_std!r} must be >= 0"
                             " (0: no noise)")
        if self.lag_time_constant_s < 0.0:
            raise ValueError(f"sensor channel {channel}: lag_time_constant_s="
                             f"{self.lag_time_constant_s!r} must be >= 0 (0: no lag)")


@dataclass(frozen=True)
class SensorParameters:
    """Parameters of all channels.

    Parameters
    ----------
    channels : mapping of str to ChannelErrors
        Errors by true-value name (:data:`CHANNEL_NAMES`, e.g. ``"alpha_rad"``); a channel not
        given has no error (a pass-through).
    noise_seed : int
        Seed of the noise (any integer; the Philox key word is ``noise_seed mod 2**64``).
    noise_sample_interval_s : float
        Hold time T of the noise samples [s]; finite, > 0.

    Raises
    ------
    ValueError
        For an unknown channel name or a bad value (the message names it).
    """

    channels: Mapping[str, ChannelErrors] = field(default_factory=dict)
    noise_seed: int = 0
    noise_sample_interval_s: float = DEFAULT_NOISE_SAMPLE_INTERVAL_S

    def __post_init__(self) -> None:
        for name, errors in self.channels.items():
            channel_index(name)
            if not isinstance(errors, ChannelErrors):
                raise ValueError(f"sensor channel {name}: expected a ChannelErrors, got {errors!r}")
            errors.check(name)
        seed = self.noise_seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ValueError(f"sensor: noise_seed={seed!r} must be an integer")
        t = self.noise_sample_interval_s
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not (math.isfinite(t) and t > 0.0):
            raise ValueError(f"sensor: noise_sample_interval_s={t!r} must be finite and > 0")

    def errors(self, name: str) -> ChannelErrors:
        """The errors of channel ``name`` (zeros when not given).

        Parameters
        ----------
        name : str
            A channel name of :data:`CHANNEL_NAMES`.

        Returns
        -------
        ChannelErrors
            The errors.

        Raises
        ------
        ValueError
            For an unknown channel.
        """
        channel_index(name)
        return self.channels.get(name, ChannelErrors())


def standard_normal_samples(seed: int, k: int, n_channels: int = N_CHANNELS,
                            bit_generator: np.random.Philox | None = None) -> list[float]:
    """z_c(k) for c = 0 .. n_channels - 1: standard normals, a function of (seed, c, k) only.

    Philox-4x64-10 with key (seed mod 2^64, 0) and counter (0, k mod 2^64, 0, 0); channel c uses
    the words 2c, 2c + 1 of the stream through Box--Muller (module docstring), evaluated with
    Python's ``math`` (not numpy's vectorized log/cos, whose last bit may depend on the CPU's
    SIMD path).  The stream of one k uses ceil(n_channels / 2) Philox blocks (only the counter's
    first word advances), so the streams of different k never overlap.  ``bit_generator``: a
    ``numpy.random.Philox`` to re-key and reuse (its whole state is set here; building a new
    one costs about 20 us, re-keying 4 us).

    Parameters
    ----------
    seed : int
        Seed (taken mod 2^64).
    k : int
        Sample index (taken mod 2^64).
    n_channels : int, optional
        Number of channels.
    bit_generator : numpy.random.Philox, optional
        A generator to re-key and reuse.

    Returns
    -------
    list of float
        z_c(k), length ``n_channels``.
    """
    bg = np.random.Philox(0) if bit_generator is None else bit_generator
    bg.state = {"bit_generator": "Philox",
                "state": {"counter": np.array([0, int(k) & _MASK64, 0, 0], dtype=np.uint64),
                          "key": np.array([int(seed) & _MASK64, 0], dtype=np.uint64)},
                "buffer": np.zeros(4, dtype=np.uint64), "buffer_pos": 4, "has_uint32": 0,
                "uinteger": 0}
    w = bg.random_raw(2 * n_channels).tolist()
    log, cos, sqrt = math.log, math.cos, math.sqrt
    return [sqrt(-2.0 * log(((w[2 * c] >> 11) + 1) * _U53)) * cos(_TWO_PI * ((w[2 * c + 1] >> 11) * _U53))
            for c in range(n_channels)]


def sample_index(t_s: float, interval_s: float) -> int:
    """The noise sample k that holds at time ``t_s``: k T <= t < (k + 1) T.

    A time within 64 rounding units of a boundary counts as on it (so 0.03 s is sample 3 of
    T = 0.01 s although 0.03 / 0.01 = 2.9999999999999996).

    Parameters
    ----------
    t_s : float
        Time [s].
    interval_s : float
        Sample interval T [s], > 0.

    Returns
    -------
    int
        The sample index k.
    """
    x = t_s / interval_s
    n = round(x)
    if abs(x - n) <= _BOUNDARY_ULPS * 2.220446049250313e-16 * max(1.0, abs(x)):
        return int(n)
    return math.floor(x)


class SensorModel:
    """The sensor of :data:`CHANNELS` (equations in the module docstring).

    The state is the list y of lagged values (channel order, floats).  A caller (e.g. the FMU
    adapter) holds it and passes it in: :meth:`initial_state` at the start, :meth:`advance`
    over each step, :meth:`measure` for the outputs at a time.  Plain Python floats (11
    channels: about 0.5 us per advance, 1.5 us per measure, against 8 us with numpy arrays).
    """

    def __init__(self, params: SensorParameters | None = None):
        self.params = params or SensorParameters()
        p = self.params
        errs = [p.errors(n) for n in CHANNEL_NAMES]
        self.bias = tuple(float(e.bias) for e in errs)
        self.noise_std = tuple(float(e.noise_std) for e in errs)
        self.lag_time_constant_s = tuple(float(e.lag_time_constant_s) for e in errs)
        self._lagged = tuple((i, tau) for i, tau in enumerate(self.lag_time_constant_s) if tau > 0.0)
        self._noisy = any(s > 0.0 for s in self.noise_std)
        self._seed = int(p.noise_seed)
        self._interval_s = float(p.noise_sample_interval_s)
        self._memo: dict[int, tuple[float, ...]] = {}
        self._bit_generator = np.random.Philox(0)  # re-keyed for every sample index

    @staticmethod
    def _checked(values: Sequence[float], what: str) -> list[float]:
        u = [float(v) for v in values]
        if len(u) != N_CHANNELS:
            raise ValueError(f"sensor: {what} must have {N_CHANNELS} values ({list(CHANNEL_NAMES)}),"
                             f" got {len(u)}")
        isfinite = math.isfinite
        for v in u:
            if not isfinite(v):
                bad = {CHANNEL_NAMES[i]: x for i, x in enumerate(u) if not isfinite(x)}
                raise ValueError(f"sensor: {what} not finite: {bad}; allowed: finite numbers")
        return u

    def initial_state(self, true_values: Sequence[float]) -> list[float]:
        """y(t0) = the true values (a lag starts settled: a trimmed loop starts without transient).

        Parameters
        ----------
        true_values : sequence of float
            The true values of the channels, in the order of :data:`CHANNEL_NAMES` (their units).

        Returns
        -------
        list of float
            y(t0).

        Raises
        ------
        ValueError
            For the wrong number of values or a value that is not finite.
        """
        return self._checked(true_values, "true values")

    def advance(self, state: Sequence[float], true_values: Sequence[float], step_s: float) -> list[float]:
        """y(t + h) from y(t) with the true values held over the step (exact, any h >= 0).

        Parameters
        ----------
        state : sequence of float
            y(t), one value per channel.
        true_values : sequence of float
            The true values of the channels, in the order of :data:`CHANNEL_NAMES` (their units).
        step_s : float
            Step [s], finite and >= 0.

        Returns
        -------
        list of float
            y(t + h).

        Raises
        ------
        ValueError
            For a bad step, the wrong number of values or a value that is not finite.
        """
        if not (math.isfinite(step_s) and step_s >= 0.0):
            raise ValueError(f"sensor: step_s={step_s!r} must be finite and >= 0")
        out = self._checked(true_values, "true values")  # tau = 0: y = u exactly
        if self._lagged:
            y = self._checked(state, "lag state")
            expm1 = math.expm1
            for i, tau in self._lagged:
                yi = y[i]
                out[i] = yi + (out[i] - yi) * -expm1(-step_s / tau)
        return out

    def standard_normals(self, k: int) -> tuple[float, ...]:
        """z(k), all channels (memoized).

        Parameters
        ----------
        k : int
            Sample index.

        Returns
        -------
        tuple of float
            One standard normal per channel.
        """
        z = self._memo.get(k)
        if z is None:
            z = tuple(standard_normal_samples(self._seed, k, bit_generator=self._bit_generator))
            if len(self._memo) >= _MEMO_SIZE:
                self._memo.clear()
            self._memo[k] = z
        return z

    def noise(self, t_s: float) -> list[float]:
        """sigma_c z_c(k(t)) for every channel at time ``t_s`` [channel units].

        Parameters
        ----------
        t_s : float
            Time [s], finite.

        Returns
        -------
        list of float
            The noise of each channel (zeros without noise).

        Raises
        ------
        ValueError
            If ``t_s`` is not finite.
        """
        if not math.isfinite(t_s):
            raise ValueError(f"sensor: t_s={t_s!r} must be finite")
        if not self._noisy:
            return [0.0] * N_CHANNELS
        z = self.standard_normals(sample_index(t_s, self._interval_s))
        return [sd * x for sd, x in zip(self.noise_std, z)]

    def measure(self, state: Sequence[float], t_s: float) -> list[float]:
        """measured(t) = y(t) + b + noise(t).

        Parameters
        ----------
        state : sequence of float
            y(t), one value per channel.
        t_s : float
            Time [s], finite.

        Returns
        -------
        list of float
            The measurements, per channel (channel units).

        Raises
        ------
        ValueError
            If ``t_s`` is not finite.
        """
        return [y + b + n for y, b, n in zip(state, self.bias, self.noise(t_s))]
