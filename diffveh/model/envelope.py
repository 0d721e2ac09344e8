"""The car's g-g-v envelope: lateral, traction and braking limits at each speed, from the model.

The envelope is the *quasi-steady reduction* of the 10-DOF model (:mod:`diffveh.model.vehicle`): the
same tyres, load transfer, powertrain, brakes and resistances, with every rate set to zero. At
a speed ``v``, a lateral acceleration ``a_y`` (a left turn; the car is symmetric) and a total
longitudinal tyre force ``X`` (forward positive):

* **Axle loads** from the two statics equations the 10-DOF model satisfies in a steady state
  (vertical force and pitch moment; longitudinal tyre forces act at the ground, drag at the
  mass centre): ``Fz_f = (m g b - h_cg X) / L``, ``Fz_r = (m g a + h_cg X) / L``.
* **Lateral forces per axle** from the yaw balance, ``Y_f = m a_y b / L``, ``Y_r = m a_y a / L``.
* **Lateral load transfer per axle** (outer minus inner, halved), the roll-moment balance of
  :func:`diffveh.model.vehicle.evaluate` at zero roll rate: the elastic part split by the axles'
  roll stiffness plus the part carried through the roll centre (the model's jacking force)::

      dFz_a = [K_a / K ((h_cg - h_rf) Y_f + (h_cg - h_rr) Y_r) + h_ra Y_a] / t_a

  (wheel lift: the inner load is bounded below smoothly at 0).
* **Tyre capacity** of each wheel from the combined-slip model of :mod:`diffveh.model.tire`. At the
  resultant peak (normalised slip ``rho = 1``) its similarity method gives exactly the
  ellipse ``(Fx / D_x)^2 + (Fy / D_y)^2 = 1``, so a wheel carrying ``Fx`` can carry
  ``Fy <= D_y sqrt(1 - (Fx / D_x)^2)`` (``D`` at the wheel's own load: S1's load
  sensitivity). The two tyres of an axle share one slip angle, so they do not both reach
  their peak: the axle's capacity is the sum of the wheels' capacities times the
  *common-slip efficiency* ``eta_a = max_alpha |Fy_in(alpha) + Fy_out(alpha)| / (D_in +
  D_out)`` of the pure lateral curves (slightly below 1), evaluated on a grid of slip angles.
* **Longitudinal force sharing**: drive by ``drive_front_share`` and equally between the
  wheels of an axle (open differential: equal torque, so the lightly loaded inner wheel
  limits traction in a corner); braking by ``brake_bias_front``, equally left and right.
* **Resistances**: drag ``0.5 rho C_d A v^2`` and rolling ``c_rr m g``
(:mod:`diffveh.model.resistance`).
* **Powertrain**: full-load wheel force ``T_e(omega_e) i_g i_f eta / R`` in the gear the car
  itself selects by speed (the smooth gear weights of :mod:`diffveh.model.powertrain`, the map, the
  clutch floor and the rev limiter), no wheel slip. Wheel and driveline spin inertia:
  ``m_eff = m + 4 I_w / R^2`` when the engine or the brake torque limits.

From these, at every speed of the grid:

* ``max_lateral``: the largest ``a_y`` with the drive force that holds the speed,
  ``X = F_drag + F_roll``;
* ``max_drive[:, j]``: the largest forward acceleration at ``a_y = f_j max_lateral`` (``f`` on
  :attr:`Envelope.fractions`), ``min((X_grip - R) / m, (F_engine - R) / m_eff)``;
* ``max_brake[:, j]``: the largest deceleration (positive) at the same ``a_y``,
  ``min((X_grip + R) / m, (T_brake,max / R_w + R) / m_eff)``.

Each limit is the root of a margin (tyre capacity minus demand, monotone in the unknown)
found by bisection, then one Newton step whose slope is held fixed: the value is the
bisection's, and the derivative is the implicit function theorem's
(``dx/dp = -(dg/dp) / (dg/dx)`` at the root), so the envelope is differentiable in every
vehicle parameter (forward and reverse mode).

Named simplifications (each tested against the 10-DOF model in ``tests/test_envelope.py``):
steady state only (no relaxation, no pitch or roll transients); no steer angle or body slip
in the force balances (cornering drag and the ``X`` components of the front lateral forces
neglected: a few per cent of the drive force at the limit); the lateral load transfer uses the
per-axle yaw-balance split of ``Y`` whatever the longitudinal force (the yaw moment of unequal
drive or brake forces is neglected); roll and compliance steer only move the slip angle at
which the axle works, not its capacity.

Example (skipped in the doctests: tracing and compiling the envelope take ~16 s on a 2-core
CPU; ``tests/test_envelope.py`` computes it):
    >>> from diffveh.io.presets import default_car
    >>> env = cached_envelope(default_car())  # doctest: +SKIP
    >>> round(float(max_lateral_at(env, 30.0)), 1)  # [m/s^2] at 30 m/s  # doctest: +SKIP
    9.2
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from diffveh.model import powertrain, resistance, suspension, tire, wheel
from diffveh.model.suspension import GRAVITY_MPS2
from diffveh.numerics.safe import smooth_max, smooth_relu

__all__ = [
    "Envelope",
    "EnvelopeConfig",
    "brake_at",
    "cached_envelope",
    "drive_at",
    "envelope",
    "max_lateral_at",
]

#: [N] smoothing width of the wheel-lift bound of the inner wheel's load.
_FZ_EPS_N = 10.0


@dataclasses.dataclass(frozen=True)
class EnvelopeConfig:
    """Static settings of the envelope (hashable).

    Attributes:
        v_min: [m/s] lowest speed of the grid.
        v_max: [m/s] highest speed of the grid (above the car's top speed; beyond it the
            last values hold).
        n_speeds: number of speeds, evenly spaced.
        n_fractions: number of lateral-acceleration fractions ``f`` in [0, 1] at which the
            longitudinal limits are computed (the combined boundary).
        n_alpha: slip angles of the common-slip efficiency's grid.
        n_bisect: bisection steps of each limit (40 halve the bracket to 1e-12 of its width).
        wheel_split: how an axle's drive or brake force is shared by its two wheels for the
            traction and braking limits: ``"equal"`` (this car: an open differential's equal
            torques, equal brake torques left and right, so the lighter-loaded inner wheel
            limits in a corner) or ``"load"`` (in proportion to the wheels' loads, as a
            limited-slip differential and per-wheel ABS would; the per-axle tyre models of
            QSS simulators). The lateral limit always shares its small holding force by load
            (the inner wheel may spin a little without losing the turn).
        cornering_drag: count the drag of the side forces in the force that holds the speed
            (True: the model's physics; False only to compare with QSS tools that omit it).
        gear: ``"car"`` (the gear the car selects by speed, as on the track) or ``"best"``
            (the gear with the most wheel force at each speed, as QSS tools assume).
    """

    v_min: float = 2.0
    v_max: float = 100.0
    n_speeds: int = 50
    n_fractions: int = 11
    n_alpha: int = 24
    n_bisect: int = 40
    wheel_split: str = "equal"
    cornering_drag: bool = True
    gear: str = "car"

    def __post_init__(self):
        if self.gear not in ("car", "best"):
            raise ValueError(f"envelope gear: expected 'car' or 'best', got {self.gear!r}")
        if self.wheel_split not in ("equal", "load"):
            raise ValueError(
                f"envelope wheel_split: expected 'equal' or 'load', got {self.wheel_split!r}"
            )
        if not (0.0 < self.v_min < self.v_max):
            raise ValueError(
                f"envelope speeds: expected 0 < v_min < v_max, got {self.v_min}, {self.v_max}"
            )
        if self.n_speeds < 2 or self.n_fractions < 2 or self.n_alpha < 3 or self.n_bisect < 1:
            raise ValueError(
                "envelope grid: n_speeds, n_fractions >= 2, n_alpha >= 3, n_bisect >= 1"
            )


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Envelope:
    """The g-g-v envelope on a grid of speeds (a pytree of arrays, differentiable).

    Attributes:
        speeds: (N,) [m/s] grid speeds.
        fractions: (F,) [-] lateral-acceleration fractions f of ``max_lateral`` (0 .. 1).
        max_lateral: (N,) [m/s^2] largest steady lateral acceleration holding the speed.
        max_drive: (N, F) [m/s^2] largest forward acceleration at ``a_y = f max_lateral``
            (negative above the top speed, where drag exceeds the drive force).
        max_brake: (N, F) [m/s^2] largest deceleration (positive) at the same ``a_y``.
    """

    speeds: jax.Array
    fractions: jax.Array
    max_lateral: jax.Array
    max_drive: jax.Array
    max_brake: jax.Array


def _bisect_root(margin, lo, hi, n: int):
    """Largest x in [lo, hi] with ``margin(x) >= 0`` for a decreasing margin (module doc).

    Returns ``hi`` when the margin is still positive there (no limit inside the bracket).
    """

    def body(_, bracket):
        a, b = bracket
        mid = 0.5 * (a + b)
        ok = margin(mid) >= 0.0
        return jnp.where(ok, mid, a), jnp.where(ok, b, mid)

    a, b = jax.lax.fori_loop(0, n, body, (lo, hi))
    x0 = jax.lax.stop_gradient(0.5 * (a + b))
    g0, slope = jax.jvp(margin, (x0,), (jnp.ones_like(x0),))  # forward mode: one input
    slope = jax.lax.stop_gradient(slope)
    # a limit inside the bracket moved its upper end (every midpoint was admissible
    # otherwise; a root within 2^-n of the bracket of hi reads as hi): no margin(hi) copy
    bracketed = jax.lax.stop_gradient(b) < hi
    # the Newton step only carries the derivative (g0 ~ 0); where the margin is not
    # decreasing at the root (a kink of a min) the bisection's value stands alone
    falling = slope < 0.0
    newton = x0 - g0 / jnp.where(falling, slope, -1.0)
    return jnp.where(bracketed, jnp.where(falling, newton, x0), hi)


class _Car:
    """The quantities of :class:`~diffveh.model.vehicle.VehicleParams` the envelope uses."""

    def __init__(self, params):
        p = params
        self.m = p.mass
        self.a, self.b, self.h = p.a, p.b, p.h_cg
        self.L = p.a + p.b
        s = p.suspension
        kf, kr = suspension.axle_roll_stiffness(s)
        self.k_share = jnp.stack([kf, kr]) / (kf + kr)
        self.h_rc = jnp.stack([s.h_rc_front, s.h_rc_rear])
        self.track = jnp.stack([s.track_front, s.track_rear])
        self.tyre = wheel.axle_tire(p.wheels)
        self.radius = p.wheels.wheel_radius
        self.m_eff = p.mass + 4.0 * p.wheels.wheel_inertia / self.radius**2
        self.drive_share = jnp.stack(
            [p.powertrain.drive_front_share, 1.0 - p.powertrain.drive_front_share]
        )
        self.brake_share = jnp.stack([p.brakes.brake_bias_front, 1.0 - p.brakes.brake_bias_front])
        self.brake_force_max = p.brakes.brake_torque_max / self.radius
        self.powertrain = p.powertrain
        self.resistance = p.resistance

    def resist(self, v):
        """[N] drag plus rolling resistance on a level road."""
        return resistance.level_road_resistance(self.resistance, self.m, v, GRAVITY_MPS2)

    def engine_force(self, v, gear: str = "car"):
        """[N] full-load drive force at the wheels (no slip) in the gear chosen by speed
        (``"car"``) or in the gear with the most force (``"best"``)."""
        omega = jnp.full((4,), v / self.radius)
        per_gear = powertrain.wheel_torque_per_gear(self.powertrain, omega)
        if gear == "best":
            return jnp.max(per_gear) / self.radius
        weights = powertrain.smooth_gear_weights(self.powertrain, self.radius, v)
        return jnp.sum(weights * per_gear) / self.radius

    def loads(self, ay, x_total):
        """(4,) [N] wheel loads FL, FR, RL, RR in a left turn (module docstring)."""
        g = GRAVITY_MPS2
        axle = jnp.stack(
            [
                (self.m * g * self.b - self.h * x_total) / self.L,
                (self.m * g * self.a + self.h * x_total) / self.L,
            ]
        )
        y_axle = self.m * ay * jnp.stack([self.b, self.a]) / self.L
        elastic = jnp.sum((self.h - self.h_rc) * y_axle)
        transfer = (self.k_share * elastic + self.h_rc * y_axle) / self.track
        # An axle whose inner wheel has lifted transfers no more; the rest of the roll
        # moment goes to the other axle (the body rolls on until that axle carries it).
        excess = (transfer - smooth_relu(0.5 * axle - _FZ_EPS_N, _FZ_EPS_N)) * self.track
        moved = smooth_relu(excess, _FZ_EPS_N * 0.1)
        transfer = transfer + (moved[::-1] - moved) / self.track
        inner = smooth_relu(0.5 * axle - transfer, _FZ_EPS_N)
        outer = axle - inner
        return jnp.stack([inner[0], outer[0], inner[1], outer[1]]), y_axle

    def axle_curves(self, fz, n_alpha: int):
        """Slip angles (n_alpha,) [rad] and the two axles' lateral forces (n_alpha, 2) [N]
        at one common slip angle per axle, from 0 to 1.5 times the largest peak slip."""
        tp = self.tyre
        alpha_peak = tire.peak_slip_angle(tp, fz)
        alphas = 1.5 * jnp.max(jnp.abs(alpha_peak)) * jnp.linspace(0.0, 1.0, n_alpha)
        # left turn, slip angle -alpha at every wheel: a left tyre gives Fy_L(-alpha), a right
        # one, the mirror image, Fy_R(-alpha) = -Fy_L(alpha) (diffveh.model.vehicle._tyre_forces)
        side = suspension.per_wheel(1.0, 1.0, left_right_sign=True).astype(fz.dtype)
        fy = jax.vmap(lambda al: side * tire.pure_lateral(tp, -side * al, fz))(alphas)
        return alphas, jnp.stack([fy[:, 0] + fy[:, 1], fy[:, 2] + fy[:, 3]], axis=1)

    @staticmethod
    def common_slip_efficiency(fy_peak, curves):
        """(2,) [-] ``eta`` per axle: the best common slip angle's share of the sum of the
        wheels' peak side forces ``fy_peak`` (4,)."""
        peaks = jnp.stack([fy_peak[0] + fy_peak[1], fy_peak[2] + fy_peak[3]])
        return jnp.max(curves[1], axis=0) / peaks

    def cornering_drag(self, y_axle, curves):
        """[N] drag of the lateral forces, ``sum_a Y_a tan(alpha_a)``: a tyre's force is normal
        to its wheel plane, which is turned by the slip angle from the wheel's path (the
        power ``Y v tan(alpha)`` the slip dissipates). ``alpha_a`` is the common slip angle at
        which the axle gives ``Y_a`` (on the rising branch; its peak's beyond the limit)."""
        alphas, sums = curves

        def one(force, y):
            rising = jax.lax.cummax(force, axis=0)  # monotone: the interpolation is defined
            return y * jnp.tan(jnp.interp(y, rising, alphas))

        return one(sums[:, 0], y_axle[0]) + one(sums[:, 1], y_axle[1])

    def margin(self, ay, x_total, share, n_alpha: int, by_load: bool = False):
        """[-] smallest spare capacity over m g (< 0: beyond the limit): lateral of the two
        axles, longitudinal of each wheel, with ``x_total`` shared by ``share`` (and
        ``by_load``, :func:`_per_wheel_force`)."""
        fz, y_axle = self.loads(ay, x_total)
        fx_wheel = _per_wheel_force(share, x_total, fz, by_load)
        fx_peak, fy_peak = tire.peak_forces(self.tyre, fz)
        used = jnp.abs(fx_wheel) / fx_peak
        lateral = fy_peak * jnp.sqrt(smooth_max(1.0 - used * used, 0.0, 1e-6))
        eta = self.common_slip_efficiency(fy_peak, self.axle_curves(fz, n_alpha))
        capacity = eta * jnp.stack([lateral[0] + lateral[1], lateral[2] + lateral[3]])
        spare = jnp.minimum(jnp.min(capacity - y_axle), jnp.min(fx_peak - jnp.abs(fx_wheel)))
        return spare / (self.m * GRAVITY_MPS2)

    def hold_force(self, v, ay, n_alpha: int, with_drag: bool = True):
        """[N] longitudinal tyre force that holds the speed in a turn of ``ay``: drag, rolling
        resistance and the cornering drag (at the loads of the resistance alone)."""
        resist = self.resist(v)
        if not with_drag:
            return resist
        fz, y_axle = self.loads(ay, resist)
        return resist + self.cornering_drag(y_axle, self.axle_curves(fz, n_alpha))


def _per_wheel_force(share, x_total, fz, by_load: bool):
    """(4,) wheel forces: ``x_total`` split between the axles by ``share``, and within an axle
    equally (``by_load=False``: an open differential's equal torques, equal brake torques
    left and right) or in proportion to the wheels' loads (``by_load=True``)."""
    if by_load:
        axle = jnp.stack([fz[0] + fz[1], fz[2] + fz[3]])
        per_axle = x_total * share / axle
        return fz * jnp.stack([per_axle[0], per_axle[0], per_axle[1], per_axle[1]])
    return 0.5 * x_total * jnp.stack([share[0], share[0], share[1], share[1]])


def _limits_at(car: _Car, v, fractions, cfg: EnvelopeConfig):
    """(max_lateral, max_drive (F,), max_brake (F,)) at one speed."""
    n = cfg.n_alpha
    by_load = cfg.wheel_split == "load"
    zero = jnp.zeros_like(v)

    def lateral_margin(ay):
        hold = car.hold_force(v, ay, n, cfg.cornering_drag)
        return car.margin(ay, hold, car.drive_share, n, by_load=True)

    ay_max = _bisect_root(lateral_margin, zero, zero + 3.0 * GRAVITY_MPS2, cfg.n_bisect)
    x_hi = zero + 3.0 * car.m * GRAVITY_MPS2

    def long_limits(f):
        ay = f * ay_max
        hold = car.hold_force(v, ay, n, cfg.cornering_drag)

        def force_limit(sign, share):  # sign +1: drive force x, -1: braking force x > 0
            margin = lambda x: car.margin(ay, sign * x, share, n, by_load)  # noqa: E731
            return _bisect_root(margin, zero, x_hi, cfg.n_bisect)

        # one bisection vmapped over the direction: one copy of the margin in the program
        x_drive, x_brake = jax.vmap(force_limit)(
            jnp.stack([zero + 1.0, zero - 1.0]), jnp.stack([car.drive_share, car.brake_share])
        )
        drive = jnp.minimum(
            (x_drive - hold) / car.m, (car.engine_force(v, cfg.gear) - hold) / car.m_eff
        )
        brake = jnp.minimum((x_brake + hold) / car.m, (car.brake_force_max + hold) / car.m_eff)
        return drive, brake

    drive, brake = jax.vmap(long_limits)(fractions)
    return ay_max, drive, brake


def envelope(params, config: EnvelopeConfig = EnvelopeConfig()) -> Envelope:
    """The g-g-v envelope of a car (module docstring); pure, jit-, vmap- and grad-safe.

    Args:
        params: a :class:`~diffveh.model.vehicle.VehicleParams`.
        config: the grid (static).

    Returns:
        :class:`Envelope`.

    Example (skipped in the doctests: ~16 s to compile on a 2-core CPU, see the module's):
        >>> from diffveh.io.presets import default_car
        >>> env = envelope(default_car(), EnvelopeConfig(n_speeds=5))  # doctest: +SKIP
        >>> env.max_drive.shape  # (speeds, lateral fractions)  # doctest: +SKIP
        (5, 11)
    """
    car = _Car(params)
    dtype = jnp.result_type(params.mass)
    speeds = jnp.linspace(config.v_min, config.v_max, config.n_speeds, dtype=dtype)
    fractions = jnp.linspace(0.0, 1.0, config.n_fractions, dtype=dtype)
    lat, drive, brake = jax.vmap(lambda v: _limits_at(car, v, fractions, config))(speeds)
    return Envelope(
        speeds=speeds, fractions=fractions, max_lateral=lat, max_drive=drive, max_brake=brake
    )


_envelope_jit = jax.jit(envelope, static_argnames="config")


def _key(params, config):
    leaves = jax.tree_util.tree_leaves(params)
    return (config, tuple(np.asarray(x, dtype=np.float64).tobytes() for x in leaves))


_CACHE: dict = {}
_CACHE_SIZE = 64


def cached_envelope(params, config: EnvelopeConfig = EnvelopeConfig()) -> Envelope:
    """:func:`envelope` of concrete parameters, computed once per distinct car and grid.

    The cache key is the exact bytes of every parameter leaf, so any change of the car gives a
    new envelope; the oldest entry is dropped beyond 64 cars. Not for traced parameters
    (inside ``jit``/``grad`` call :func:`envelope`).
    """
    key = _key(params, config)
    if key not in _CACHE:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = _envelope_jit(params, config)
    return _CACHE[key]


def max_lateral_at(env: Envelope, v):
    """[m/s^2] largest lateral acceleration at speed ``v`` (linear in the grid; the end
    values hold outside it)."""
    return jnp.interp(v, env.speeds, env.max_lateral)


def _combined(env: Envelope, table, v, ay):
    ay_max = max_lateral_at(env, v)
    f = jnp.clip(ay / ay_max, 0.0, 1.0)
    column = jax.vmap(lambda col: jnp.interp(v, env.speeds, col), in_axes=1)(table)
    return jnp.interp(f, env.fractions, column)


def drive_at(env: Envelope, v, ay):
    """[m/s^2] largest forward acceleration at speed ``v`` and lateral acceleration ``|ay|``
    (bilinear in speed and fraction of the lateral limit; the combined boundary)."""
    return _combined(env, env.max_drive, v, ay)


def brake_at(env: Envelope, v, ay):
    """[m/s^2] largest deceleration (positive) at speed ``v`` and lateral acceleration
    ``|ay|``."""
    return _combined(env, env.max_brake, v, ay)
