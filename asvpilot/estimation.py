"""State estimation between the measurements and the controller: a Kalman filter on the 3-DOF
model driven by the applied tau.

Every controller of the project takes the pose and body velocities it is given as the truth.
With real sensors (GNSS, compass, Doppler / GNSS velocity, gyro: noisy, biased, late, at their
own rates, sometimes missing) the control laws turn the noise into thruster reversals
(issue 18: realistic-circle with RTK-grade noise, tau TV 225 N/s against 0.03 noise-free). The
:class:`StateEstimator` gives them an estimate instead:

* **Model.** Per earth axis ``q in (x, y, psi)`` the state ``(q, q_dot, b)``, b an
  unmodelled acceleration (a random walk of density ``sigma_b^2``); the prediction over a
  period dt uses the acceleration of the nominal model (7) with the force applied in the
  previous period, ``nu_dot = M^-1 (tau - C(nu) nu - D(nu) nu)`` rotated to the earth frame
  (``eta_ddot = J(psi) (nu_dot + r S nu)``, S the 90-degree rotation in the plane) plus b, and
  a white acceleration noise of spectral density ``sigma_a^2`` per axis covers what the
  nominal model gets wrong (mismatch, disturbances, the unmodelled dynamics of another hull).
* **Measurements.** Position (x, y), heading psi, body velocity (u, v) rotated with the
  estimated heading into (x_dot, y_dot), yaw rate r; each updates its axis with a scalar
  Kalman step (sequential updates, 3x3 covariance per axis), the heading innovation wrapped to
  (-pi, pi]. A stream updates only on a fresh sample: the filter sees a held value (a slower
  stream, a dropout) as "no new sample" when it is bit-identical to the last one it used, so
  the same code serves a run at the control rate, a 10 Hz GNSS and a lossy link.
* **Gating.** A position innovation beyond ``gate`` standard deviations (of its predicted
  covariance) is rejected (a GNSS jump); after ``gate_reset`` rejections in a row the filter
  accepts again (the jump was real: re-converge rather than coast forever).
* **Output.** ``eta_hat`` and ``nu_hat = J(psi_hat)^T (x_dot, y_dot), r_hat``.

Bandwidth: the steady-state gain of a (q, q_dot) filter with position noise ``sigma_p`` at the
period dt and acceleration density ``sigma_a^2`` has the natural frequency
``omega_n ~ sqrt(sigma_a / sigma_p)`` (position-only case); :func:`bandwidth` computes it from
the filter itself (the -3 dB frequency of the position estimate's response to the measurement).
A filter passes a measurement's bias through unchanged (nothing else observes it), and its
latency is the group delay ``~ 1.4 / omega_n`` of that response on top of the sensors'
(what it cannot see, the filter does not delay: it predicts with the model and the force).
Two options (docs/sensors.md):

* **Latency compensation** (optional, ``compensate_latency``). A stream whose sample describes
  the boat ``d_s`` steps ago is held back until the filter's time, ``delay = max d_s`` steps
  behind now, reaches it; prediction and update run there, with the forces and periods of
  those steps (kept in short histories), and the output is that estimate predicted forward
  to now with the forces applied since (the mean, step by step with the same prediction).
  Without delays the filter is the one above, bit for bit.
* **Wave filtering** (optional, ``waves``): :class:`WaveFilter` adds a second-order
  wave-frequency motion per axis to what the position and velocity measurements see; the
  output is the low-frequency estimate.

Written once over the array namespace ``xp`` (:mod:`asvpilot.control.xp`): floats for the
service and the offline runner, (N,) arrays for the sweeps. The wrapper
:class:`EstimatingController` runs the estimator before any controller.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any, Literal

from asvpilot.config import param
from asvpilot.control.base import Controller, Limits, StepReport
from asvpilot.control.factory import ControllerConfig, NNConfig, build_controller
from asvpilot.control.xp import SCALAR, Namespace
from asvpilot.model import ModelConfig, VesselParams, build_params
from asvpilot.trajectory import Reference

Vec3 = tuple[float, float, float]

__all__ = [
    "EstimatingController",
    "EstimatorConfig",
    "JumpConfig",
    "SensorsConfig",
    "StateEstimator",
    "StreamConfig",
    "WaveFilter",
    "WaveModelConfig",
    "bandwidth",
    "behind_estimator",
    "build_estimator",
    "estimating",
    "estimating_controller",
    "is_imperfect",
    "measurement_delays",
    "noise_levels",
    "sensor_latency",
]


# --------------------------------------------------------------------------- the sensors
# What the measurements are like: a scenario's ``sensors:`` (the simulator draws them,
# asvpilot_sim.sensors) and the service's ``control.sensors`` (what the vehicle's
# LOCAL_POSITION_NED / ATTITUDE are like: the estimator's noise levels and its auto rule).


@dataclass(frozen=True, kw_only=True)
class StreamConfig:
    """One sensor stream (see :mod:`asvpilot_sim.sensors`)."""

    sigma: float = param(0.0, ge=0.0, doc="white noise standard deviation per component")
    bias: float = param(
        0.0, ge=0.0, doc="standard deviation of the constant per-run bias per component"
    )
    rate_hz: float | None = param(
        None, gt=0.0, doc="output rate (null: every control step)", unit="Hz"
    )
    latency: float = param(0.0, ge=0.0, doc="delay, rounded to whole control periods", unit="s")
    dropout: float = param(0.0, ge=0.0, lt=1.0, doc="probability that a sample is lost")


@dataclass(frozen=True, kw_only=True)
class JumpConfig:
    """GNSS position jumps."""

    rate_per_s: float = param(0.0, ge=0.0, doc="mean number of jumps per second", unit="1/s")
    size: float = param(1.0, ge=0.0, doc="jump size", unit="m")
    duration: float = param(5.0, gt=0.0, doc="how long the position stays off", unit="s")


@dataclass(frozen=True, kw_only=True)
class SensorsConfig:
    """What the controllers see instead of the true state (``asvpilot_sim.sensors``).

    Units: position m, heading rad, velocity m/s, yaw rate rad/s.
    """

    seed: int = param(0, doc="seed of every random number of the sensors")
    position: StreamConfig = param(default_factory=StreamConfig, doc="north, east [m]")
    heading: StreamConfig = param(default_factory=StreamConfig, doc="yaw [rad]")
    velocity: StreamConfig = param(default_factory=StreamConfig, doc="north, east velocity [m/s]")
    yaw_rate: StreamConfig = param(default_factory=StreamConfig, doc="yaw rate [rad/s]")
    jumps: JumpConfig = param(default_factory=JumpConfig, doc="GNSS position jumps")
    lag: float = param(0.0, ge=0.0, doc="first-order lag of every stream (EKF-like)", unit="s")


def _streams(cfg: SensorsConfig) -> tuple[StreamConfig, ...]:
    return cfg.position, cfg.heading, cfg.velocity, cfg.yaw_rate


def is_imperfect(cfg: SensorsConfig | None, control_rate_hz: float) -> bool:
    """True when the sensors are noisy, biased, late, lossy, jumpy, lagged or slower than the
    control rate (the ``estimator: auto`` rule)."""
    if cfg is None:
        return False
    slow = any(s.rate_hz is not None and s.rate_hz < control_rate_hz for s in _streams(cfg))
    bad = any(s.sigma > 0 or s.bias > 0 or s.latency > 0 or s.dropout > 0 for s in _streams(cfg))
    return slow or bad or cfg.jumps.rate_per_s > 0 or cfg.lag > 0


def noise_levels(cfg: SensorsConfig | None) -> dict[str, float]:
    """The estimator's measurement noise from the sensors: sigma (floored, so that a
    noise-free but slow stream still gets a finite weight); none without sensors."""
    if cfg is None:
        return {}
    return {
        "sigma_position": max(cfg.position.sigma, 1e-3),
        "sigma_heading": max(cfg.heading.sigma, 1e-4),
        "sigma_velocity": max(cfg.velocity.sigma, 1e-3),
        "sigma_yaw_rate": max(cfg.yaw_rate.sigma, 1e-4),
    }


@dataclass(frozen=True, kw_only=True)
class WaveModelConfig:
    """The estimator's wave-frequency model (:class:`WaveFilter`)."""

    omega: float = param(
        gt=0.0, doc="peak (encounter) frequency of the wave motion (2 pi / Tp)", unit="rad/s"
    )
    damping: float = param(0.1, gt=0.0, lt=1.0, doc="relative damping lambda of the wave model")
    sigma: Vec3 = param(
        (0.01, 0.01, 0.005),
        gt=0.0,
        doc="standard deviation of the wave-frequency motion per earth axis",
        unit="m, m, rad",
    )


@dataclass(frozen=True, kw_only=True)
class EstimatorConfig:
    """The state estimator in front of the controllers (``asvpilot.estimation``)."""

    type: Literal["auto", "none", "kalman"] = param(
        "auto",
        doc="kalman: the 3-DOF Kalman filter; none: controllers see the measurements; auto: "
        "kalman when the scenario's sensors are noisy or slower than the control rate, else none",
    )
    model: ModelConfig = param(
        default_factory=ModelConfig, doc="the nominal model the prediction uses"
    )
    sigma_a: Vec3 = param(
        (0.002, 0.002, 0.001),
        doc="acceleration noise density of the prediction per earth axis (model error)",
        unit="m/s^2, m/s^2, rad/s^2 (per sqrt(Hz))",
    )
    sigma_b: Vec3 = param(
        (0.002, 0.002, 0.002),
        doc="random-walk density of the unmodelled-acceleration state per earth axis",
        unit="m/s^3, m/s^3, rad/s^3 (per sqrt(Hz))",
    )
    b0: float = param(0.01, gt=0.0, doc="initial variance of the unmodelled-acceleration state")
    sigma_position: float | None = param(
        None, gt=0.0, doc="position noise (null: from the sensors, else 0.02)", unit="m"
    )
    sigma_heading: float | None = param(
        None, gt=0.0, doc="heading noise (null: from the sensors, else 0.01)", unit="rad"
    )
    sigma_velocity: float | None = param(
        None, gt=0.0, doc="body velocity noise (null: from the sensors, else 0.02)", unit="m/s"
    )
    sigma_yaw_rate: float | None = param(
        None, gt=0.0, doc="yaw-rate noise (null: from the sensors, else 0.005)", unit="rad/s"
    )
    nn_eps: float = param(
        0.15,
        gt=0.0,
        doc="the smallest boundary layer of an NN controller's tanh robust term behind the "
        "estimator (its in-layer slope K_d / eps turns estimate noise into force steps)",
        unit="m/s, rad/s",
    )
    gate: float = param(5.0, gt=0.0, doc="position innovation gate, in standard deviations")
    gate_reset: int = param(
        20, ge=1, doc="rejected position samples in a row after which the filter accepts again"
    )
    waves: WaveModelConfig | None = param(
        None,
        doc="wave filtering: a wave-frequency motion per earth axis in the filter, the "
        "controllers see the low-frequency estimate (null: none)",
    )
    compensate_latency: bool = param(
        False,
        doc="latency compensation: update with each sample at the time it describes (now - "
        "its latency) and predict forward to now with the force applied since",
    )
    latency_s: tuple[float, float, float, float] | None = param(
        None,
        ge=0.0,
        doc="age of a position, heading, velocity, yaw-rate sample when it arrives, rounded "
        "to whole control periods (null: the sensors' latency; used with compensate_latency)",
        unit="s",
    )


class StateEstimator:
    """The Kalman filter of the module docstring (a kernel over ``xp``).

    Parameters
    ----------
    model : VesselParams
        Nominal model of the prediction.
    sigma_a : 3 floats
        Acceleration noise density per earth axis (x, y, psi).
    r_pos, r_psi, r_vel, r_rate : float
        Measurement variances of position, heading, velocity, yaw rate.
    gate, gate_reset :
        Position gating (module docstring).
    delays : 4 ints
        Age of a position, heading, velocity, yaw-rate sample when it arrives, in steps
        (latency compensation, module docstring); all 0: none.
    """

    __slots__ = (
        "P",
        "b0",
        "delay",
        "delays",
        "gate2",
        "gate_reset",
        "hist_dt",
        "hist_tau",
        "hist_z",
        "last",
        "model",
        "n_rejected",
        "q",
        "qb",
        "r_pos",
        "r_psi",
        "r_rate",
        "r_vel",
        "started",
        "x_now",
        "xhat",
        "xp",
    )

    def __init__(
        self,
        *,
        model: VesselParams,
        sigma_a: Vec3,
        sigma_b: Vec3 = (0.01, 0.01, 0.01),
        b0: float = 0.01,
        r_pos: float,
        r_psi: float,
        r_vel: float,
        r_rate: float,
        gate: float = 5.0,
        gate_reset: int = 20,
        delays: tuple[int, int, int, int] = (0, 0, 0, 0),
        xp: Namespace = SCALAR,
    ) -> None:
        if min(r_pos, r_psi, r_vel, r_rate) <= 0.0 or min(sigma_a) <= 0.0:
            raise ValueError("the estimator's noise levels must be > 0")
        if min(delays) < 0:
            raise ValueError("the estimator's delays must be >= 0 steps")
        self.model = model
        self.q = tuple(s * s for s in sigma_a)
        self.qb = tuple(s * s for s in sigma_b)
        self.b0 = b0
        self.r_pos, self.r_psi, self.r_vel, self.r_rate = r_pos, r_psi, r_vel, r_rate
        self.gate2 = gate * gate
        self.gate_reset = gate_reset
        # per measurement component (x, y, psi, u, v, r): its delay in steps
        p, h, v, r = (int(d) for d in delays)
        self.delays = (p, p, h, v, v, r)
        self.delay = max(self.delays)
        self.xp: Namespace = xp
        self.reset()

    def reset(self) -> None:
        self.started = False
        self.n_rejected: Any = 0.0
        # per axis [q, q_dot, b]; its covariance's upper triangle (00, 01, 02, 11, 12, 22)
        self.xhat: list[Any] = [0.0] * 9
        self.x_now: list[Any] = self.xhat
        self.P: list[Any] = [[0.0] * 6 for _ in range(3)]
        # the last measurement used per stream: x, y, psi, u, v, r
        self.last: list[Any] = [math.nan] * 6
        # latency compensation: the arrivals of the last delay + 1 steps (6 values, 6 fresh
        # flags each, oldest first), the forces applied and the periods of those steps
        d = self.delay
        self.hist_z: list[Any] = [[0.0] * 6 + [False] * 6 for _ in range(d + 1)]
        self.hist_tau: list[Any] = [[0.0, 0.0, 0.0] for _ in range(d + 1)]
        self.hist_dt: list[Any] = [0.0] * (d + 1)

    def _start(self, eta: Any, nu: Any, dt: float) -> None:
        xp = self.xp
        c, s = xp.cos(eta[2]), xp.sin(eta[2])
        vx, vy = c * nu[0] - s * nu[1], s * nu[0] + c * nu[1]
        self.xhat = [eta[0], vx, 0.0, eta[1], vy, 0.0, eta[2], nu[2], 0.0]
        self.x_now = self.xhat
        rp, rv, b0 = self.r_pos, self.r_vel, self.b0
        self.P = [
            [rp, 0.0, 0.0, rv, 0.0, b0],
            [rp, 0.0, 0.0, rv, 0.0, b0],
            [self.r_psi, 0.0, 0.0, self.r_rate, 0.0, b0],
        ]
        self.last = [eta[0], eta[1], eta[2], nu[0], nu[1], nu[2]]
        # the first sample starts the filter (at the filter's time: now - delay); the
        # delayed streams have nothing older, so they wait for their next sample
        self.hist_dt = [dt] * (self.delay + 1)
        self.started = True

    def _acceleration(self, x: list[Any], tau: Any) -> tuple[Any, Any, Any]:
        """The earth-frame acceleration (x_ddot, y_ddot, psi_ddot) of the nominal model at
        the state ``x`` under the force ``tau``."""
        xp = self.xp
        psi = x[6]
        c, s = xp.cos(psi), xp.sin(psi)
        u = c * x[1] + s * x[4]
        v = -s * x[1] + c * x[4]
        r = x[7]
        du, dv, dr = self.model.acceleration((u, v, r), (tau[0], tau[1], tau[2]))
        # eta_ddot = J(psi) (nu_dot + r S nu), S nu = (-v, u)
        ax = c * (du - r * v) - s * (dv + r * u)
        ay = s * (du - r * v) + c * (dv + r * u)
        return ax, ay, dr

    def _predict(self, x: list[Any], tau: Any, dt: Any) -> list[Any]:
        """The mean of the state ``x`` predicted over ``dt`` with the force ``tau``."""
        acc = self._acceleration(x, tau)
        h2 = 0.5 * dt * dt
        xn: list[Any] = []
        for i in range(3):
            q, qd, bi = x[3 * i], x[3 * i + 1], x[3 * i + 2]
            ai = acc[i] + bi
            xn += [q + dt * qd + h2 * ai, qd + dt * ai, bi]
        xn[6] = self.xp.wrap_pi(xn[6])
        return xn

    def step(self, eta: Any, nu: Any, tau: Any, dt: float, fresh: Any = None) -> tuple[Any, Any]:
        """Predict over ``dt`` with the force ``tau`` applied since the last step, then update
        with the fresh streams of (eta, nu); return (eta_hat, nu_hat) (kernel).

        ``fresh``: which of (x, y, psi, u, v, r) are new samples, when the caller knows (the
        service: a new message stamp); None: a value different from the last one used.

        With delays (latency compensation) the prediction and the update are at the
        filter's time, ``delay`` steps ago, each stream's sample taken at the step it
        describes; the output is that estimate predicted to now with the forces applied
        since (the mean only: the controller takes no covariance)."""
        if not self.started:
            self._start(eta, nu, dt)
            return self.output()
        xp = self.xp
        where = xp.where
        # fresh streams: a value different from the last one used
        last = self.last
        z = (eta[0], eta[1], eta[2], nu[0], nu[1], nu[2])
        if fresh is None:
            fresh = [z[k] != last[k] for k in range(6)]
        self.last = [where(fresh[k], z[k], last[k]) for k in range(6)]
        d = self.delay
        if d:
            # the arrivals, forces and periods of steps k - d .. k; a stream delayed by d_s
            # steps describes the filter's time (k - d) in the arrival of step k - d + d_s
            self.hist_z = [*self.hist_z[1:], [*z, *fresh]]
            self.hist_tau = [*self.hist_tau[1:], [tau[0], tau[1], tau[2]]]
            self.hist_dt = [*self.hist_dt[1:], dt]
            hz = self.hist_z
            z = tuple(hz[ds][k] for k, ds in enumerate(self.delays))
            fresh = [hz[ds][6 + k] for k, ds in enumerate(self.delays)]
            tau, dt = self.hist_tau[0], self.hist_dt[0]
        xn = self._predict(self.xhat, tau, dt)
        Pn = self._propagate(self.P, dt)
        # position (with gating), heading
        inn_x = z[0] - self._expected(xn, 0, 0)
        inn_y = z[1] - self._expected(xn, 1, 0)
        d2 = inn_x * inn_x / (self._pos_var(Pn, 0) + self.r_pos) + inn_y * inn_y / (
            self._pos_var(Pn, 1) + self.r_pos
        )
        pos_fresh = xp.any3(fresh[0], fresh[1], False)
        reject = where(
            pos_fresh, where(d2 > 2.0 * self.gate2, self.n_rejected < self.gate_reset, False), False
        )
        # accepted after gate_reset rejections: the jump was real, forget the old position
        boost = where(
            pos_fresh,
            where(d2 > 2.0 * self.gate2, self.n_rejected >= self.gate_reset, False),
            False,
        )
        self.n_rejected = where(
            reject, self.n_rejected + 1.0, where(pos_fresh, 0.0, self.n_rejected)
        )
        use_pos = where(reject, False, pos_fresh)
        Pn[0][0] = where(boost, Pn[0][0] + inn_x * inn_x, Pn[0][0])
        Pn[1][0] = where(boost, Pn[1][0] + inn_y * inn_y, Pn[1][0])
        self._update(xn, Pn, 0, 0, inn_x, self.r_pos, use_pos)
        self._update(xn, Pn, 1, 0, inn_y, self.r_pos, use_pos)
        inn_psi = xp.wrap_pi(z[2] - self._expected(xn, 2, 0))
        self._update(xn, Pn, 2, 0, inn_psi, self.r_psi, fresh[2])
        xn[6] = xp.wrap_pi(xn[6])
        # body velocity rotated with the (updated) heading estimate, yaw rate
        c, s = xp.cos(xn[6]), xp.sin(xn[6])
        vx = c * z[3] - s * z[4]
        vy = s * z[3] + c * z[4]
        vel_fresh = xp.any3(fresh[3], fresh[4], False)
        self._update(xn, Pn, 0, 1, vx - self._expected(xn, 0, 1), self.r_vel, vel_fresh)
        self._update(xn, Pn, 1, 1, vy - self._expected(xn, 1, 1), self.r_vel, vel_fresh)
        self._update(xn, Pn, 2, 1, z[5] - self._expected(xn, 2, 1), self.r_rate, fresh[5])
        self.xhat = xn
        self.P = Pn
        # to now: the forces applied after the filter's time, over their periods
        # (the filter's own prediction, step by step: one model evaluation per step of delay;
        # one prediction over the whole latency with the forces' weighted means was up to
        # 0.056 rad/s off in yaw rate at 200 ms with full random torques, docs/sensors.md)
        x_now = xn
        for j in range(1, d + 1):
            x_now = self._predict(x_now, self.hist_tau[j], self.hist_dt[j])
        self.x_now = x_now
        return self.output()

    # the measurement model (hooks: :class:`WaveFilter` adds the wave-frequency motion)

    def _propagate(self, P: list[Any], dt: float) -> list[Any]:
        """The covariances predicted over ``dt``."""
        return [_predict_cov(P[i], dt, self.q[i], self.qb[i]) for i in range(3)]

    def _expected(self, x: list[Any], i: int, j: int) -> Any:
        """What the measurement of axis ``i``'s state ``j`` (0: q, 1: q_dot) should read."""
        return x[3 * i + j]

    def _pos_var(self, P: list[Any], i: int) -> Any:
        """The predicted variance of axis ``i``'s coordinate measurement (without its noise)."""
        return P[i][0]

    def _update(
        self, x: list[Any], P: list[Any], i: int, j: int, inn: Any, rvar: float, use: Any
    ) -> None:
        """Scalar Kalman update of axis ``i`` with a measurement of its state ``j`` (0: q,
        1: q_dot), where ``use`` holds (in place)."""
        where = self.xp.where
        Pi = P[i]
        col = (Pi[0], Pi[1], Pi[2]) if j == 0 else (Pi[1], Pi[3], Pi[4])  # P[:, j]
        s = col[j] + rvar
        k = (col[0] / s, col[1] / s, col[2] / s)
        for n in range(3):
            x[3 * i + n] = where(use, x[3 * i + n] + k[n] * inn, x[3 * i + n])
        # P - k col^T, symmetric: entries (0,0) (0,1) (0,2) (1,1) (1,2) (2,2)
        new = (
            Pi[0] - k[0] * col[0],
            Pi[1] - k[0] * col[1],
            Pi[2] - k[0] * col[2],
            Pi[3] - k[1] * col[1],
            Pi[4] - k[1] * col[2],
            Pi[5] - k[2] * col[2],
        )
        P[i] = [where(use, new[m], Pi[m]) for m in range(6)]

    def output(self) -> tuple[Any, Any]:
        """(eta_hat, nu_hat) of the current estimate (predicted to now)."""
        xp = self.xp
        x = self.x_now
        c, s = xp.cos(x[6]), xp.sin(x[6])
        return (x[0], x[3], x[6]), (c * x[1] + s * x[4], -s * x[1] + c * x[4], x[7])


class WaveFilter(StateEstimator):
    """:class:`StateEstimator` with a wave-frequency motion per earth axis (wave filtering,
    Fossen 2011, Handbook of Marine Craft Hydrodynamics and Motion Control, ch. 11.3): the
    measurements are the low-frequency motion plus a linear second-order wave response,

        xi1_dot = xi2,  xi2_dot = -omega^2 xi1 - 2 lambda omega xi2 + w,
        position = q + xi2,  velocity = q_dot + xi2_dot (without w),

    (eta_w = xi2: the transfer function ``s / (s^2 + 2 lambda omega s + omega^2)`` from the
    white noise w), w of density ``4 lambda omega sigma^2`` so that the stationary standard
    deviation of the wave motion is ``sigma``. The filter separates the two; the controller
    sees the low-frequency estimate only (``q``, ``q_dot``), so it does not answer the waves.
    The wave states are discretised with Tustin's rule (arithmetic only: one kernel for
    floats and arrays, stable at any period), the low-frequency part as in the base class.

    Per axis the covariance is 5 x 5: the low-frequency block as the base class stores it
    (upper triangle, 6), the cross block (3 x 2, row-major, 6), the wave block (upper
    triangle, 3).

    Parameters
    ----------
    omega : float
        Peak (encounter) frequency of the waves [rad/s].
    damping : float
        Relative damping lambda of the wave model (0.05-0.2 in Fossen's examples).
    sigma_w : 3 floats
        Standard deviation of the wave-frequency motion per earth axis [m, m, rad].
    """

    __slots__ = ("damping", "omega", "qw", "sigma_w", "xw")

    def __init__(self, *, omega: float, damping: float, sigma_w: Vec3, **kw: Any) -> None:
        if omega <= 0.0 or not 0.0 < damping < 1.0 or min(sigma_w) <= 0.0:
            raise ValueError("the wave model needs omega > 0, 0 < damping < 1, sigma > 0")
        self.omega = omega
        self.damping = damping
        self.sigma_w = sigma_w
        self.qw = tuple(4.0 * damping * omega * sw * sw for sw in sigma_w)
        super().__init__(**kw)

    def reset(self) -> None:
        super().reset()
        self.xw: list[Any] = [0.0] * 6  # per axis (xi1, xi2)

    def _start(self, eta: Any, nu: Any, dt: float) -> None:
        super()._start(eta, nu, dt)
        w = self.omega
        # the wave states at their stationary variance, uncorrelated with the rest
        self.P = [
            [*p, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, (sw / w) ** 2, 0.0, sw * sw]
            for p, sw in zip(self.P, self.sigma_w, strict=True)
        ]
        self.xw = [0.0] * 6

    def _phi(self, dt: Any) -> tuple[Any, Any, Any, Any]:
        """Tustin's transition matrix of the wave model over ``dt`` (row-major)."""
        w, lam = self.omega, self.damping
        h = 0.5 * dt
        a = 2.0 * lam * w * h
        b = w * w * h * h
        det = 1.0 + a + b
        return (1.0 + a - b) / det, 2.0 * h / det, -2.0 * w * w * h / det, (1.0 - a - b) / det

    def _propagate(self, P: list[Any], dt: float) -> list[Any]:
        f00, f01, f10, f11 = self._phi(dt)
        xw = self.xw
        self.xw = [
            v
            for i in range(3)
            for v in (
                f00 * xw[2 * i] + f01 * xw[2 * i + 1],
                f10 * xw[2 * i] + f11 * xw[2 * i + 1],
            )
        ]
        h = 0.5 * dt * dt
        out = []
        for i in range(3):
            p = P[i]
            low = _predict_cov(p[:6], dt, self.q[i], self.qb[i])
            # cross block B (3 x 2): F_low B Phi^T
            b = p[6:12]
            fb = [
                (b[0] + dt * b[2] + h * b[4], b[1] + dt * b[3] + h * b[5]),
                (b[2] + dt * b[4], b[3] + dt * b[5]),
                (b[4], b[5]),
            ]
            cross = [v for r in fb for v in (f00 * r[0] + f01 * r[1], f10 * r[0] + f11 * r[1])]
            # wave block C: Phi C Phi^T + Q_w
            c00, c01, c11 = p[12], p[13], p[14]
            g00, g01 = f00 * c00 + f01 * c01, f00 * c01 + f01 * c11
            g10, g11 = f10 * c00 + f11 * c01, f10 * c01 + f11 * c11
            wave = [
                g00 * f00 + g01 * f01,
                g00 * f10 + g01 * f11,
                g10 * f10 + g11 * f11 + self.qw[i] * dt,
            ]
            out.append([*low, *cross, *wave])
        return out

    def _h_wave(self, j: int) -> tuple[Any, Any]:
        """The wave states' row of the measurement of state j (0: position, 1: velocity)."""
        w = self.omega
        return (0.0, 1.0) if j == 0 else (-w * w, -2.0 * self.damping * w)

    def _expected(self, x: list[Any], i: int, j: int) -> Any:
        hw = self._h_wave(j)
        return x[3 * i + j] + hw[0] * self.xw[2 * i] + hw[1] * self.xw[2 * i + 1]

    def _pos_var(self, P: list[Any], i: int) -> Any:
        p = P[i]
        return p[0] + 2.0 * p[7] + p[14]

    def _update(
        self, x: list[Any], P: list[Any], i: int, j: int, inn: Any, rvar: float, use: Any
    ) -> None:
        """Scalar Kalman update of axis ``i`` (5 states) with the measurement of state j."""
        where = self.xp.where
        p = P[i]
        # the full symmetric 5 x 5 of the axis
        a = ((p[0], p[1], p[2]), (p[1], p[3], p[4]), (p[2], p[4], p[5]))
        full = [
            [*a[0], p[6], p[7]],
            [*a[1], p[8], p[9]],
            [*a[2], p[10], p[11]],
            [p[6], p[8], p[10], p[12], p[13]],
            [p[7], p[9], p[11], p[13], p[14]],
        ]
        hw = self._h_wave(j)
        # P H^T (H: 1 at the low-frequency state j, hw at the wave states)
        v = [row[j] + hw[0] * row[3] + hw[1] * row[4] for row in full]
        s = v[j] + hw[0] * v[3] + hw[1] * v[4] + rvar
        k = [vi / s for vi in v]
        for n in range(3):
            x[3 * i + n] = where(use, x[3 * i + n] + k[n] * inn, x[3 * i + n])
        for m in range(2):
            n = 2 * i + m
            self.xw[n] = where(use, self.xw[n] + k[3 + m] * inn, self.xw[n])
        pairs = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2),
                 (0, 3), (0, 4), (1, 3), (1, 4), (2, 3), (2, 4),
                 (3, 3), (3, 4), (4, 4))  # fmt: skip
        P[i] = [where(use, full[r][c] - k[r] * v[c], full[r][c]) for r, c in pairs]


def _predict_cov(p: list[Any], dt: float, qa: float, qb: float) -> list[Any]:
    """``F P F^T + Q`` of one axis, ``F = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]]``, Q the
    white acceleration (density qa) on (q, q_dot) and the random walk (qb) on b; P and the
    result as their upper triangles (00, 01, 02, 11, 12, 22)."""
    p00, p01, p02, p11, p12, p22 = p
    h = 0.5 * dt * dt
    # rows of F P
    a0 = (p00 + dt * p01 + h * p02, p01 + dt * p11 + h * p12, p02 + dt * p12 + h * p22)
    a1 = (p01 + dt * p02, p11 + dt * p12, p12 + dt * p22)
    a2 = (p02, p12, p22)
    return [
        a0[0] + dt * a0[1] + h * a0[2] + qa * dt * dt * dt / 3.0,
        a0[1] + dt * a0[2] + qa * h,
        a0[2],
        a1[1] + dt * a1[2] + qa * dt,
        a1[2],
        a2[2] + qb * dt,
    ]


class EstimatingController:
    """A controller behind a :class:`StateEstimator`: the estimator sees every measurement
    and the force applied since the previous step, the controller sees the estimate."""

    __slots__ = ("estimate", "estimator", "inner", "name", "tau")

    def __init__(self, inner: Controller, estimator: StateEstimator) -> None:
        self.inner = inner
        self.estimator = estimator
        self.name = inner.name
        self.tau: list[Any] = [0.0, 0.0, 0.0]
        self.estimate: tuple[Any, ...] = (math.nan,) * 6
        """(x, y, psi, u, v, r) the controller was given at the last step (the logs')."""

    def reset(self) -> None:
        self.inner.reset()
        self.estimator.reset()
        self.tau = [0.0, 0.0, 0.0]

    def set_learning(self, enabled: bool) -> None:
        self.inner.set_learning(enabled)

    def restart(self) -> None:
        """Forget the estimate (not the controller's state): the next measurement starts the
        filter again (after a gap in the measurements, a new segment)."""
        self.estimator.reset()
        self.tau = [0.0, 0.0, 0.0]

    def applied(self, tau: Any) -> None:
        """The force that actually went out after the last step (the service's encoder, its
        quantisation and allocation): the next prediction uses it instead of the controller's."""
        self.tau = [tau[0], tau[1], tau[2]]

    def step(self, eta: Any, nu: Any, ref: Reference, dt: float, fresh: Any = None) -> StepReport:
        """One step (``fresh``: :meth:`StateEstimator.step`'s)."""
        eta_hat, nu_hat = self.estimator.step(eta, nu, self.tau, dt, fresh)
        self.estimate = (*eta_hat, *nu_hat)
        rep = self.inner.step(eta_hat, nu_hat, ref, dt)
        self.tau = list(rep.tau)
        return rep


def behind_estimator(ctl: ControllerConfig, cfg: EstimatorConfig) -> ControllerConfig:
    """The configuration a controller runs with behind the estimator: an NN controller's
    boundary layer widened to at least ``cfg.nn_eps`` (every other key as given)."""
    if isinstance(ctl, NNConfig) and ctl.robust == "tanh" and ctl.eps < cfg.nn_eps:
        return dataclasses.replace(ctl, eps=cfg.nn_eps)
    return ctl


def estimating(cfg: EstimatorConfig, sensors: SensorsConfig | None, rate_hz: float) -> bool:
    """Whether the controller runs behind the estimator: ``kalman`` always, ``none`` never,
    ``auto`` when the sensors are imperfect at ``rate_hz`` (:func:`is_imperfect`)."""
    return cfg.type == "kalman" or (cfg.type == "auto" and is_imperfect(sensors, rate_hz))


def estimating_controller(
    ctl: ControllerConfig,
    limits: Limits,
    cfg: EstimatorConfig,
    sensors: SensorsConfig | None,
    rate_hz: float | None = None,
) -> EstimatingController:
    """The controller ``ctl`` behind the estimator ``cfg`` at ``rate_hz`` (its configuration
    as :func:`behind_estimator` resolves it, the noise levels and latency from ``sensors``)."""
    inner = build_controller(behind_estimator(ctl, cfg), limits)
    est = build_estimator(
        cfg,
        dt=None if rate_hz is None else 1.0 / rate_hz,
        latency=sensor_latency(sensors),
        **noise_levels(sensors),
    )
    return EstimatingController(inner, est)


def sensor_latency(cfg: SensorsConfig | None) -> tuple[float, float, float, float]:
    """The latency of the position, heading, velocity and yaw-rate streams (0 without
    sensors): the measurement ages the estimator compensates when ``latency_s`` is null."""
    if cfg is None:
        return (0.0, 0.0, 0.0, 0.0)
    p, h, v, r = (s.latency for s in _streams(cfg))
    return (p, h, v, r)


def measurement_delays(
    cfg: EstimatorConfig, dt: float | None, latency: tuple[float, float, float, float]
) -> tuple[int, int, int, int]:
    """The estimator's delay per stream in control periods of ``dt``: 0 without
    ``compensate_latency``, else ``latency_s`` (null: ``latency``, the sensors') rounded as
    the sensor model rounds its latency."""
    if not cfg.compensate_latency:
        return (0, 0, 0, 0)
    ages = cfg.latency_s if cfg.latency_s is not None else latency
    if any(a > 0.0 for a in ages) and (dt is None or dt <= 0.0):
        raise ValueError("estimator.compensate_latency needs the control period")
    p, h, v, r = (0 if a <= 0.0 or dt is None else round(a / dt) for a in ages)
    return (p, h, v, r)


def build_estimator(
    cfg: EstimatorConfig,
    *,
    dt: float | None = None,
    latency: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
    sigma_position: float = 0.02,
    sigma_heading: float = 0.01,
    sigma_velocity: float = 0.02,
    sigma_yaw_rate: float = 0.005,
) -> StateEstimator:
    """The estimator ``cfg`` describes at the control period ``dt``; the keyword noise
    levels fill the ones it leaves null and ``latency`` (:func:`sensor_latency`) a null
    ``latency_s`` (the scenario passes its sensors' values)."""

    def pick(v: float | None, d: float) -> float:
        return d if v is None else v

    kind: Any = StateEstimator
    if cfg.waves is not None:
        kind = functools.partial(
            WaveFilter, omega=cfg.waves.omega, damping=cfg.waves.damping, sigma_w=cfg.waves.sigma
        )
    est: StateEstimator = kind(
        model=build_params(cfg.model),
        sigma_a=cfg.sigma_a,
        sigma_b=cfg.sigma_b,
        b0=cfg.b0,
        r_pos=pick(cfg.sigma_position, sigma_position) ** 2,
        r_psi=pick(cfg.sigma_heading, sigma_heading) ** 2,
        r_vel=pick(cfg.sigma_velocity, sigma_velocity) ** 2,
        r_rate=pick(cfg.sigma_yaw_rate, sigma_yaw_rate) ** 2,
        gate=cfg.gate,
        gate_reset=cfg.gate_reset,
        delays=measurement_delays(cfg, dt, latency),
    )
    return est


def bandwidth(est: StateEstimator, dt: float, axis: int = 0, n: int = 4000) -> float:
    """-3 dB frequency [rad/s] of the steady-state position estimate's response to the
    position measurement on ``axis`` (0: x, 2: psi), every stream fresh at every step.

    Runs the filter's covariance recursion to steady state and evaluates the closed loop
    ``x+ = (I - K H) F x + K z`` in the frequency domain (no plant input).
    """
    import numpy as np

    q = est.q[axis if axis < 2 else 2]
    rp = est.r_psi if axis == 2 else est.r_pos
    rv = est.r_rate if axis == 2 else est.r_vel
    F = np.array([[1.0, dt], [0.0, 1.0]])
    Q = q * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
    H = np.eye(2)
    R = np.diag([rp, rv])
    P = np.eye(2)
    for _ in range(n):
        Pp = F @ P @ F.T + Q
        K = Pp @ H.T @ np.linalg.inv(H @ Pp @ H.T + R)
        P = (np.eye(2) - K @ H) @ Pp
    A = (np.eye(2) - K @ H) @ F
    B = K[:, 0]
    lo, hi = 1e-4, math.pi / dt
    for _ in range(80):  # bisection on |G(e^{jw dt})| = 1/sqrt(2)
        w = math.sqrt(lo * hi)
        zz = np.exp(1j * w * dt)
        g = abs((np.linalg.solve(zz * np.eye(2) - A, B) * zz)[0])
        lo, hi = (w, hi) if g > 1.0 / math.sqrt(2.0) else (lo, w)
    return math.sqrt(lo * hi)
