"""The simulated multicopter's motion: the truth, the vehicle's own estimate of it, and its position controller.

A point mass in local NED, stepped in vehicle time (:class:`Multicopter`). Everything the autopilot does
(its controller, its modes, its telemetry) works on its **estimate**; only the physics works on the
**truth**. The estimate is the truth plus two slowly varying biases (:class:`Estimator`):

* a **velocity bias** ``b_v``: the velocity estimate disagrees with the derivative of the position
  estimate. A position loop of gain ``Kp`` holding a fixed setpoint then settles where its velocity
  loop's error cancels the bias, about ``b_v / Kp`` away, and follows the bias as it drifts. That is what
  was seen on PX4 SIH at hover (estimate 0.3-0.55 m from the setpoint for seconds at a time, velocity
  estimate 0.1-0.3 m/s off the position estimate's derivative); it is the only part of the drift a
  ground station sees in LOCAL_POSITION_NED.
* a **position bias** ``b_p``: where the vehicle thinks it is minus where it is. The controller pulls the
  *estimate* onto the setpoint, so the truth wanders by ``b_p`` (PX4 SIH: 0.7-0.9 m horizontally, the
  height estimate up to ~1 m off); invisible to a ground station, kept for tests that check the truth.

Each bias is a first-order Gauss-Markov process per axis (exponential autocorrelation, time constant
``tau``, standard deviation ``sigma``), smoothed by a first-order low-pass (``drift_smooth_s``: an
estimator's error drifts, it does not jitter), sampled on a fixed 10 ms grid of vehicle time from a
``numpy.random.Generator``: the same seed draws the same innovations at the same vehicle time, whatever
the wall clock does. The velocity bias's innovations grow with horizontal speed (``1 + drift_speed_gain_s_m *
|v|``: the line flights wandered about twice as far as the hover) and, vertically, near the ground (``1 +
drift_ground_gain * exp(-(h / drift_ground_height_m)^2)``: PX4's height estimate wanders +-1 m at 1 m); the
bias follows them within its time constant. At liftoff the height estimate jumps (60-100 % of
``liftoff_jump_m``, random sign), stays off for a second, then decays with the time constant
``liftoff_jump_tau_s`` (once per arming). The drift only acts in the air: it fades in within a few
seconds after liftoff and out within half a second after touchdown (an estimator on the ground knows it
stands still).

The controller (PX4's and ArduPilot's cascade, simplified: P on position, P on velocity, no integrators):
``v_sp = v_ff + Kp (p_sp - p_est)``, clipped to the speed limits; ``a_sp = a_ff + Kv (v_sp - v_est)``,
clipped to the acceleration limit (the tilt limit) and slewed at most at the jerk limit (the attitude
rate); the achieved acceleration follows ``a_sp`` with a first-order lag (attitude and thrust response).
Offboard setpoints reach the controller ``setpoint_delay_s`` late (:class:`DelayLine`). With the ideal
profile (no drift, no lag, no delay, infinite jerk) this is exactly the simulation of earlier versions.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from .config import SimConfig

Vec = tuple[float, float, float]
ZERO: Vec = (0.0, 0.0, 0.0)

#: Grid (vehicle seconds) on which the drift processes are sampled.
DRIFT_GRID_S = 0.01
#: Time constant (s) of the drift's onset after liftoff, and of its fading after touchdown.
DRIFT_ONSET_S = 3.0
_LAND_FADE_S = 0.5
_GROUND_EPS_M = 0.02
_JUMP_RISE_S = 0.05
_JUMP_HOLD_S = 1.0


@dataclass(slots=True)
class Target:
    """What the controller tracks this step: a position (or None), a feed-forward velocity and acceleration."""

    position: Vec | None
    velocity: Vec = ZERO
    acceleration: Vec = ZERO


def add(a: Vec, b: Vec, k: float = 1.0) -> Vec:
    return (a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2])


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def norm(a: Vec) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def clip(a: Vec, limit: float) -> Vec:
    n = norm(a)
    if n <= limit or n == 0.0:
        return a
    k = limit / n
    return (a[0] * k, a[1] * k, a[2] * k)


class GaussMarkov:
    """``n`` independent first-order Gauss-Markov processes on a fixed grid of vehicle time, smoothed, unit
    variance unless their innovations are scaled.

    ``x[k+1] = phi x[k] + sqrt(1 - phi^2) s w[k]`` with ``phi = exp(-grid / tau)``, ``w`` standard normal and
    ``s`` the scale passed to :meth:`at` (1: a stationary process of unit variance and autocorrelation
    ``exp(-|dt| / tau)``; a scale held for a while makes the variance ``s^2``, reached over ``tau``).
    ``x[0]`` is drawn from the stationary law. With ``smooth_s`` the output is ``x`` through a first-order
    low-pass of that time constant, rescaled to unit variance: an estimator's error drifts smoothly, it
    does not jitter every 10 ms. :meth:`at` holds the value of the last grid point at or before ``t``
    (times only move forward).
    """

    def __init__(self, tau_s: float, n: int, rng: np.random.Generator, grid_s: float = DRIFT_GRID_S,
                 smooth_s: float = 0.0) -> None:
        self.grid_s = grid_s
        self.phi = math.exp(-grid_s / tau_s)
        self.q = math.sqrt(1.0 - self.phi * self.phi)
        self.rng = rng
        self.n = n
        self.x = [float(v) for v in rng.standard_normal(n)]
        # the low-pass of a Gauss-Markov process of time constant tau has variance tau / (tau + smooth_s)
        self.alpha = 1.0 - math.exp(-grid_s / smooth_s) if smooth_s > 0 else 1.0
        self.gain = math.sqrt((tau_s + smooth_s) / tau_s)
        self.y = list(self.x)
        self.out = [v * self.gain for v in self.y] if smooth_s > 0 else self.x
        self.k = 0
        self._block: list[list[float]] = []

    def at(self, t_s: float, scale: Sequence[float] | None = None) -> list[float]:
        target = int(math.floor(t_s / self.grid_s + 1e-9))
        if self.k >= target:
            return self.out
        phi, x, y, n, alpha = self.phi, self.x, self.y, self.n, self.alpha
        q = [self.q] * n if scale is None else [self.q * v for v in scale]
        rng_rows = self._block
        for _ in range(target - self.k):
            if not rng_rows:
                rng_rows = self._block = self.rng.standard_normal((1024, n)).tolist()[::-1]
            w = rng_rows.pop()
            for i in range(n):
                x[i] = phi * x[i] + q[i] * w[i]
                y[i] += alpha * (x[i] - y[i])
        self.k = target
        if alpha < 1.0:
            self.out = [v * self.gain for v in y]
        return self.out


class Estimator:
    """The vehicle's estimate minus the truth: velocity and position biases (see the module docstring)."""

    def __init__(self, config: SimConfig, rng: np.random.Generator) -> None:
        self.config = config
        c = config
        self.velocity_sigma: Vec = (c.drift_velocity_sigma_m_s, c.drift_velocity_sigma_m_s,
                                    c.drift_velocity_sigma_z_m_s)
        self.position_sigma: Vec = (c.drift_position_sigma_m, c.drift_position_sigma_m, c.drift_position_sigma_z_m)
        # separate streams, so that turning one part off leaves the others' realisation unchanged
        seeds = rng.integers(0, 2**63 - 1, size=3)
        self._velocity = GaussMarkov(c.drift_velocity_tau_s, 3, np.random.default_rng(int(seeds[0])),
                                     smooth_s=c.drift_smooth_s) if any(self.velocity_sigma) else None
        self._position = GaussMarkov(c.drift_position_tau_s, 3, np.random.default_rng(int(seeds[1])),
                                     smooth_s=c.drift_smooth_s) if any(self.position_sigma) else None
        self._jump_rng = np.random.default_rng(int(seeds[2]))
        self.active = bool(self._velocity or self._position or c.liftoff_jump_m > 0)
        self.position_bias: Vec = ZERO
        self.velocity_bias: Vec = ZERO
        self.liftoff_s: float | None = None
        self.touchdown_s: float | None = None
        self.jump_m = 0.0
        self._jump_due = True  # the next liftoff makes the height estimate jump (once per arming)
        self._fade_from = {"v": 0.0, "p": 0.0}  # drift weights at touchdown
        self._rise_from = {"v": 0.0, "p": 0.0}  # and at liftoff

    def arm(self) -> None:
        self._jump_due = True

    def liftoff(self, t_s: float) -> None:
        self._rise_from = {k: self._weight(t_s, k) for k in ("v", "p")}
        self.liftoff_s = t_s
        self.touchdown_s = None
        self.jump_m = 0.0
        if self.config.liftoff_jump_m > 0 and self._jump_due:
            size = float(self._jump_rng.uniform(0.6, 1.0)) * self.config.liftoff_jump_m
            self.jump_m = size if self._jump_rng.random() < 0.5 else -size
        self._jump_due = False

    def touchdown(self, t_s: float) -> None:
        self._fade_from = {k: self._weight(t_s, k) for k in ("v", "p")}
        self.touchdown_s = t_s

    def _weight(self, t_s: float, which: str) -> float:
        """How much of the drift acts: 0 on the ground, fading in after liftoff (time constant
        DRIFT_ONSET_S), out within half a second after touchdown."""
        if self.liftoff_s is None:
            return 0.0
        if self.touchdown_s is not None:
            return self._fade_from[which] * math.exp(-(t_s - self.touchdown_s) / _LAND_FADE_S)
        start = self._rise_from[which]
        return 1.0 - (1.0 - start) * math.exp(-(t_s - self.liftoff_s) / DRIFT_ONSET_S)

    def update(self, t_s: float, horizontal_speed_m_s: float, height_m: float) -> None:
        """The biases at vehicle time ``t_s``, for a vehicle moving at ``horizontal_speed_m_s``, ``height_m``
        above the ground."""
        if not self.active:
            return
        c = self.config
        if self._velocity is not None:
            # the innovations grow with horizontal speed and, vertically, near the ground: the bias follows
            # within its time constant (scaling the bias itself would feed the motion it causes straight back)
            motion = 1.0 + c.drift_speed_gain_s_m * horizontal_speed_m_s
            ground = 1.0 + c.drift_ground_gain * math.exp(-(max(height_m, 0.0) / c.drift_ground_height_m) ** 2)
            x = self._velocity.at(t_s, (motion, motion, motion * ground))
            w = self._weight(t_s, "v")
            s = self.velocity_sigma
            self.velocity_bias = (w * s[0] * x[0], w * s[1] * x[1], w * s[2] * x[2])
        bx, by, bz = 0.0, 0.0, 0.0
        if self._position is not None:
            x = self._position.at(t_s)
            w = self._weight(t_s, "p")
            s = self.position_sigma
            bx, by, bz = w * s[0] * x[0], w * s[1] * x[1], w * s[2] * x[2]
        if self.jump_m and self.liftoff_s is not None and self.touchdown_s is None:
            age = t_s - self.liftoff_s
            # jumps within a tenth of a second, stays for a second, then decays with liftoff_jump_tau_s
            decay = math.exp(-max(age - _JUMP_HOLD_S, 0.0) / c.liftoff_jump_tau_s)
            bz += self.jump_m * (1.0 - math.exp(-age / _JUMP_RISE_S)) * decay
        self.position_bias = (bx, by, bz)


@dataclass(slots=True)
class Multicopter:
    """Truth, estimate and controller of one simulated multicopter (local NED, vehicle seconds)."""

    config: SimConfig
    position: Vec  # truth
    ground_down_m: float
    rng: np.random.Generator
    velocity: Vec = ZERO  # truth
    accel: Vec = ZERO  # achieved acceleration (the lagged one)
    accel_cmd: Vec = ZERO  # commanded acceleration after the jerk limit
    yaw_deg: float = 0.0
    landed: bool = True
    landed_since_s: float = 0.0
    estimator: Estimator = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.estimator is None:
            self.estimator = Estimator(self.config, self.rng)

    # ------------------------------------------------------------------------------------ the estimate
    @property
    def est_position(self) -> Vec:
        """Where the vehicle thinks it is (what it reports and controls)."""
        return add(self.position, self.estimator.position_bias)

    @property
    def est_velocity(self) -> Vec:
        if self.landed:
            return self.velocity
        return add(self.velocity, self.estimator.velocity_bias)

    def arm(self) -> None:
        self.estimator.arm()

    def put_down(self, now: float) -> None:
        """Disarmed: on the ground below where it is, at rest."""
        self.position = (self.position[0], self.position[1], self.ground_down_m)
        self.velocity, self.accel, self.accel_cmd = ZERO, ZERO, ZERO
        if not self.landed:
            self.estimator.touchdown(now)
            self.landed_since_s = now
        self.landed = True

    # ------------------------------------------------------------------------------------ one step
    def wants_up(self, target: Target) -> bool:
        """Whether ``target`` asks a landed vehicle to lift off (above where it thinks it stands)."""
        if target.position is not None and target.position[2] < self.est_position[2] - 0.05:
            return True
        return target.velocity[2] < -0.05

    def step(self, now: float, h: float, target: Target | None, armed: bool) -> bool:
        """Advance by ``h`` vehicle seconds to ``now`` tracking ``target`` (estimate frame; None: idle);
        False if the vehicle stayed idle (disarmed, no target, or landed and not asked to lift off)."""
        cfg = self.config
        est = self.estimator
        (x, y, z), (vx, vy, vz) = self.position, self.velocity
        if est.active:
            est.update(now - h, math.hypot(vx, vy), self.ground_down_m - z)
        if not armed or target is None or (self.landed and not self.wants_up(target)):
            self.velocity, self.accel, self.accel_cmd = ZERO, ZERO, ZERO
            return False
        bp, bv = est.position_bias, est.velocity_bias
        kp, kv = cfg.position_gain, cfg.velocity_gain
        tv, ta = target.velocity, target.acceleration
        if target.position is not None:
            tp = target.position
            c0 = tv[0] + kp * (tp[0] - (x + bp[0]))
            c1 = tv[1] + kp * (tp[1] - (y + bp[1]))
            c2 = tv[2] + cfg.kp_z * (tp[2] - (z + bp[2]))
        else:
            c0, c1, c2 = tv
        n = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        if n > cfg.max_speed_m_s:
            k = cfg.max_speed_m_s / n
            c0, c1, c2 = c0 * k, c1 * k, c2 * k
        c2 = min(max(c2, -cfg.max_climb_m_s), cfg.max_descent_m_s)
        a0 = ta[0] + kv * (c0 - (vx + bv[0]))
        a1 = ta[1] + kv * (c1 - (vy + bv[1]))
        a2 = ta[2] + cfg.kv_z * (c2 - (vz + bv[2]))
        n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if n > cfg.max_accel_m_s2:
            k = cfg.max_accel_m_s2 / n
            a0, a1, a2 = a0 * k, a1 * k, a2 * k
        accel: Vec = (a0, a1, a2)
        if cfg.max_jerk_m_s3 != math.inf:
            accel = add(self.accel_cmd, clip(sub(accel, self.accel_cmd), cfg.max_jerk_m_s3 * h))
            self.accel_cmd = accel
        if cfg.accel_time_constant_s > 0:
            self.accel = add(self.accel, sub(accel, self.accel), h / (cfg.accel_time_constant_s + h))
            accel = self.accel
        velocity = clip((vx + h * accel[0], vy + h * accel[1], vz + h * accel[2]), cfg.max_speed_m_s)
        position = (x + h * velocity[0], y + h * velocity[1], z + h * velocity[2])
        if position[2] >= self.ground_down_m:  # on (or below) the ground
            position = (position[0], position[1], self.ground_down_m)
            velocity = ZERO if velocity[2] >= 0 else velocity
        self.position, self.velocity = position, velocity
        on_ground = position[2] >= self.ground_down_m - _GROUND_EPS_M and norm(velocity) < 0.2
        if on_ground and not self.landed:
            self.landed_since_s = now
            est.touchdown(now)
            self.accel, self.accel_cmd = ZERO, ZERO
        elif self.landed and not on_ground:
            est.liftoff(now)
        self.landed = on_ground
        return True


T = TypeVar("T")


class DelayLine(Generic[T]):
    """Items stamped with their arrival time, released ``delay_s`` later (the latest released one is current)."""

    def __init__(self, delay_s: float) -> None:
        self.delay_s = delay_s
        self._pending: deque[tuple[float, T]] = deque()
        self.current: T | None = None

    def push(self, t_s: float, item: T) -> None:
        if self.delay_s <= 0:
            self.current = item
        else:
            self._pending.append((t_s, item))

    def at(self, t_s: float) -> T | None:
        """The item in effect at ``t_s``."""
        pending = self._pending
        while pending and pending[0][0] + self.delay_s <= t_s + 1e-9:
            self.current = pending.popleft()[1]
        return self.current

    def clear(self) -> None:
        self._pending.clear()
        self.current = None


# ---------------------------------------------------------------------------------------- guidance

def goto(here: Vec, goal: Vec, segment_start: Vec, speed: float, max_accel: float, gain: float) -> Target:
    """Fly the straight line ``segment_start`` -> ``goal`` at ``speed`` from ``here``, braking at half of
    ``max_accel`` to stop at the goal, pulled back onto the segment (cross-track) with the position ``gain``."""
    to_goal = sub(goal, here)
    dist = norm(to_goal)
    if dist < 1e-6:
        return Target(goal)
    brake = math.sqrt(2.0 * 0.5 * max_accel * dist)
    along = clip(to_goal, min(speed, brake))
    seg = sub(goal, segment_start)
    seg_len = norm(seg)
    if seg_len > 1e-6:
        u = (seg[0] / seg_len, seg[1] / seg_len, seg[2] / seg_len)
        rel = sub(here, segment_start)
        s = max(0.0, min(seg_len, rel[0] * u[0] + rel[1] * u[1] + rel[2] * u[2]))
        closest = add(segment_start, u, s)
        along = add(along, sub(closest, here), gain)
    return Target(None, along)


def turn_yaw(yaw_deg: float, want_deg: float, rate_deg_s: float, h: float) -> float:
    """The yaw (degrees in [-180, 180)) after turning toward ``want_deg`` for ``h`` seconds at most at ``rate_deg_s``."""
    err = (want_deg - yaw_deg + 180.0) % 360.0 - 180.0
    step = rate_deg_s * h
    return (yaw_deg + max(-step, min(step, err)) + 180.0) % 360.0 - 180.0
