"""Sensor models for simulation: motion capture and IMU (NumPy only, seeded, reproducible).

Both sensors are streaming: call them every simulation step with the time and the true
signal; they sample at their own rate (sample instants ``k / rate_hz``) and return the
measurements delivered at that call (a list, usually empty or one element). Randomness comes
only from the ``numpy.random.Generator`` given at construction, so a seed reproduces a run.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from gnc.errors import ArgumentError, check_finite, check_positive, check_shape
from gnc.rt.angles import wrap_angle

__all__ = ["Imu", "ImuSample", "Mocap", "MocapPlan", "MocapSample", "specific_force"]


def _check_rng(rng: object) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise ArgumentError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng


class _Clock:
    """Sample instants ``k / rate`` reached by the simulation time ``t``."""

    def __init__(self, rate_hz: float) -> None:
        self.period = 1.0 / check_positive("rate_hz", rate_hz)
        self.k = 0

    def next_time(self) -> float:
        """Time [s] of the next sample instant not yet taken."""
        return self.k * self.period

    def due(self, t: float) -> int:
        """Number of sample instants in ``[k period, t]`` not yet taken (0 or more).

        Instant ``k`` is reached when ``k period <= t + 1e-9 period`` (in floating point);
        that test is monotone in ``k``, so the first instant not reached is found from the
        quotient and settled by the same test (no step-by-step walk over a long horizon).
        """
        k0, p = self.k, self.period
        limit = t + 1e-9 * p
        k = max(k0, int(limit / p)) if limit >= 0.0 else k0
        while k > k0 and (k - 1) * p > limit:
            k -= 1
        while k * p <= limit:
            k += 1
        self.k = k
        return k - k0


@dataclass(frozen=True)
class MocapSample:
    """A motion-capture pose: ``t_sample`` (when it was true), ``t`` (delivered) [s], ``z``."""

    t_sample: float
    t: float
    z: np.ndarray


@dataclass(frozen=True)
class MocapPlan:
    """Every motion-capture sample up to a horizon, drawn at once (the noise does not depend
    on the state, only the true pose it is added to does).

    Attributes
    ----------
    t_sample : (n,)  sample instants [s]
    t : (n,)         delivery times ``t_sample + latency`` [s]
    noise : (n, k)   additive noise per sample [m, rad]
    dropped : (n,)   True for a sample lost in a dropout burst (never delivered)
    """

    t_sample: np.ndarray
    t: np.ndarray
    noise: np.ndarray
    dropped: np.ndarray


class Mocap:
    """Motion-capture pose with Gaussian noise, burst dropouts and a fixed latency.

    Two ways to consume the same sample stream: call the object every simulation step (the
    streaming sensor), or draw a whole run's samples at once with `plan` and add the noise to
    the true poses at the sample instants (the harness's fast path). For one seed both give
    the same samples: the random numbers are drawn in fixed blocks of `BLOCK` samples either
    way.

    Parameters
    ----------
    sigma : array_like
        Noise standard deviations per pose entry, (3,) ``[x, y, psi]`` or (6,) ``eta`` [m, rad].
    rng : numpy.random.Generator
    rate_hz : float
        Sample rate [Hz] (the lab's Qualisys: 50 or 100 Hz).
    latency_s : float
        Delivery delay [s] (>= 0).
    dropout_rate : float
        Probability that a dropout burst starts at a sample (0 <= p < 1).
    dropout_mean_s : float
        Mean dropout duration [s] (geometric number of samples).
    angle_index : tuple of int, optional
        Entries wrapped to ``[-pi, pi)`` after the noise (default: psi, and phi in 6 DOF).

    Examples
    --------
    >>> m = Mocap([0.002, 0.002, 0.0035], rng=np.random.default_rng(0), rate_hz=50.0)
    >>> len(m(0.0, np.zeros(3)))
    1
    """

    #: Samples per block of random draws.
    BLOCK = 256

    def __init__(
        self,
        sigma: object,
        *,
        rng: np.random.Generator,
        rate_hz: float = 50.0,
        latency_s: float = 0.0,
        dropout_rate: float = 0.0,
        dropout_mean_s: float = 0.2,
        angle_index: tuple[int, ...] | None = None,
    ) -> None:
        s = check_finite("sigma", np.asarray(sigma, dtype=float).reshape(-1))
        if s.size not in (3, 6) or np.any(s < 0):
            raise ArgumentError(f"sigma must hold 3 or 6 non-negative entries, got {s}")
        self.sigma = s
        self.n = s.size
        self._rng = _check_rng(rng)
        self._clock = _Clock(rate_hz)
        self.latency_s = check_positive("latency_s", latency_s, strict=False)
        p = float(dropout_rate)
        if not 0.0 <= p < 1.0:
            raise ArgumentError(f"dropout_rate must be in [0, 1), got {dropout_rate!r}")
        self.dropout_rate = p
        self._n_drop_mean = max(
            1.0, check_positive("dropout_mean_s", dropout_mean_s) / self._clock.period
        )
        self._drop_left = 0
        self.angle_index = ((2,) if self.n == 3 else (3, 5)) if angle_index is None else angle_index
        self._queue: deque[MocapSample] = deque()
        self._noise = np.zeros((0, self.n))
        self._dropped = np.zeros(0, dtype=bool)
        self._next = 0  # next unused entry of the current block
        self.n_dropped = 0

    def _block(self) -> None:
        """Draw the next block: dropout-burst starts and lengths, then the noise."""
        rng, n = self._rng, self.BLOCK
        dropped = np.zeros(n, dtype=bool)
        if self.dropout_rate > 0:
            start = rng.random(n) < self.dropout_rate
            length = rng.geometric(1.0 / self._n_drop_mean, n).tolist()
            # bursts are sequential: a burst started at sample j (length >= 1) drops samples
            # [j, j + length[j]); a start inside a burst (or inside the one carried over
            # from the last block) is ignored
            left = self._drop_left
            end = min(left, n)
            dropped[:end] = True
            left -= end
            for j in np.flatnonzero(start).tolist():
                if j >= end:
                    end = j + length[j]
                    dropped[j:end] = True
                    left = max(end - n, 0)
            self._drop_left = left
        self._noise = rng.standard_normal((n, self.n)) * self.sigma
        self._dropped = dropped
        self._next = 0

    def _take(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Noise and dropout flags of the next ``count`` samples of the stream."""
        noise, dropped = [], []
        while count > 0:
            if self._next >= self.BLOCK or self._noise.shape[0] == 0:
                self._block()
            m = min(count, self.BLOCK - self._next)
            noise.append(self._noise[self._next : self._next + m])
            dropped.append(self._dropped[self._next : self._next + m])
            self._next += m
            count -= m
        if not noise:
            return np.zeros((0, self.n)), np.zeros(0, dtype=bool)
        return np.concatenate(noise), np.concatenate(dropped)

    def plan(self, t_end: float) -> MocapPlan:
        """Draw every sample up to time ``t_end`` [s] at once (advancing the stream).

        The pose measurement of sample ``j`` is the true pose at ``t_sample[j]`` (on a
        simulation step grid: the first step at or after it) plus ``noise[j]``, angles
        wrapped; it arrives at ``t[j]`` unless ``dropped[j]``. `n_dropped` counts the dropped.
        """
        k0 = self._clock.k
        count = self._clock.due(float(t_end))
        ts = (k0 + np.arange(count)) * self._clock.period
        noise, dropped = self._take(count)
        self.n_dropped += int(dropped.sum())
        return MocapPlan(t_sample=ts, t=ts + self.latency_s, noise=noise, dropped=dropped)

    def __call__(self, t: float, eta: object) -> list[MocapSample]:
        """Step to time ``t`` [s] with the true pose ``eta``; return delivered samples."""
        if self._clock.next_time() > t + 1e-9 * self._clock.period and (
            not self._queue or self._queue[0].t > t + 1e-12
        ):
            return []  # nothing sampled or delivered at this call: the cheap common case
        eta = check_shape("eta", eta, (self.n,))
        k0 = self._clock.k
        count = self._clock.due(t)
        noise, dropped = self._take(count)
        idx = list(self.angle_index)
        for i in range(count):
            if dropped[i]:
                self.n_dropped += 1
                continue
            ts = (k0 + i) * self._clock.period
            z = eta + noise[i]
            z[idx] = wrap_angle(z[idx])
            self._queue.append(MocapSample(t_sample=ts, t=ts + self.latency_s, z=z))
        out = []
        while self._queue and self._queue[0].t <= t + 1e-12:
            out.append(self._queue.popleft())
        return out


def specific_force(eta: object, nu: object, nu_dot: object, *, g: float = 9.81) -> np.ndarray:
    """Specific force at the body origin, ``f = nu_dot_lin + omega x v - R(Theta)^T [0, 0, g]``.

    Parameters
    ----------
    eta, nu, nu_dot : array_like
        6 DOF pose, velocity and acceleration (12 entries apart), or 3 DOF ``[x, y, psi]``,
        ``[u, v, r]``, ``[u_dot, v_dot, r_dot]`` (level: no gravity component).

    Returns
    -------
    numpy.ndarray
        (3,) [m/s^2] for 6 DOF, (2,) ``[f_x, f_y]`` for 3 DOF.
    """
    eta = np.asarray(eta, dtype=float)
    nu = np.asarray(nu, dtype=float)
    nd = np.asarray(nu_dot, dtype=float)
    if eta.shape == (3,):
        u, v, r = nu
        return np.array([nd[0] - r * v, nd[1] + r * u])
    eta = check_shape("eta", eta, (6,))
    nu = check_shape("nu", nu, (6,))
    nd = check_shape("nu_dot", nd, (6,))
    phi, th = eta[3], eta[4]
    g_b = g * np.array([-np.sin(th), np.cos(th) * np.sin(phi), np.cos(th) * np.cos(phi)])
    return nd[0:3] + np.cross(nu[3:6], nu[0:3]) - g_b


@dataclass(frozen=True)
class ImuSample:
    """An IMU sample at time ``t`` [s]: angular rate ``omega`` [rad/s], specific force ``f``."""

    t: float
    omega: np.ndarray
    f: np.ndarray


class Imu:
    """IMU (gyro and accelerometer) with white noise and random-walk bias.

    Noise is given as a density and discretised at the sample rate:
    ``sigma_k = density * sqrt(rate_hz)``; bias ``b_{k+1} = b_k + walk * sqrt(1/rate_hz) w_k``.

    Parameters
    ----------
    rng : numpy.random.Generator
    rate_hz : float
        Sample rate [Hz].
    gyro_density : float
        Angle random walk [rad/s/sqrt(Hz)].
    accel_density : float
        Velocity random walk [m/s^2/sqrt(Hz)].
    gyro_bias0, accel_bias0 : array_like
        Initial biases (3,) [rad/s], [m/s^2].
    gyro_walk, accel_walk : float
        Bias random-walk intensities [rad/s/sqrt(s)], [m/s^2/sqrt(s)].
    """

    def __init__(
        self,
        *,
        rng: np.random.Generator,
        rate_hz: float = 100.0,
        gyro_density: float = 2e-4,
        accel_density: float = 2e-3,
        gyro_bias0: object = (0.0, 0.0, 0.0),
        accel_bias0: object = (0.0, 0.0, 0.0),
        gyro_walk: float = 0.0,
        accel_walk: float = 0.0,
    ) -> None:
        self._rng = _check_rng(rng)
        self._clock = _Clock(rate_hz)
        sq = np.sqrt(rate_hz)
        self.sigma_gyro = check_positive("gyro_density", gyro_density, strict=False) * sq
        self.sigma_accel = check_positive("accel_density", accel_density, strict=False) * sq
        self.bias_gyro = check_finite(
            "gyro_bias0", check_shape("gyro_bias0", gyro_bias0, (3,))
        ).copy()
        self.bias_accel = check_finite(
            "accel_bias0", check_shape("accel_bias0", accel_bias0, (3,))
        ).copy()
        sqp = np.sqrt(self._clock.period)
        self._walk_g = check_positive("gyro_walk", gyro_walk, strict=False) * sqp
        self._walk_a = check_positive("accel_walk", accel_walk, strict=False) * sqp

    def __call__(self, t: float, omega: object, f: object) -> list[ImuSample]:
        """Step to time ``t`` [s] with the true body rate (3,) and specific force (3,)."""
        omega = check_shape("omega", omega, (3,))
        f = check_shape("f", f, (3,))
        out = []
        for _ in range(self._clock.due(t)):
            rng = self._rng
            w = omega + self.bias_gyro + self.sigma_gyro * rng.standard_normal(3)
            a = f + self.bias_accel + self.sigma_accel * rng.standard_normal(3)
            out.append(ImuSample(t=(self._clock.k - 1) * self._clock.period, omega=w, f=a))
            self.bias_gyro = self.bias_gyro + self._walk_g * rng.standard_normal(3)
            self.bias_accel = self.bias_accel + self._walk_a * rng.standard_normal(3)
        return out
