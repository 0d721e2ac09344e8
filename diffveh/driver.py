"""The driver: preview, curvature-based lateral control, tanh speed control (SPEC sec. 6).

Preview (thesis sec. 4.3, eq. 4.3): the look-ahead distance is ``l = 5 + 0.5 u`` metres, read
at the fractions ``[0, .1, .2, .3, .4, .6, .8, 1]`` of it (static shapes). The previewed track
curvature is averaged into the target curvature ``kappa_t``; the target speed is the smooth
minimum of the reference speed over the preview points, so the driver starts braking for a
corner before the reference profile does (the thesis previews the speed profile the same way;
taking the minimum keeps the car from exceeding the profile at the start of a braking zone).

Lateral law (thesis eqs. 3.1-3.10 after Heilmeier et al.; SPEC sec. 6), with lateral offset d
(left positive), heading error dpsi = psi - psi_track, forward speed u and yaw rate r:

* corrective curvature from the desired error decay ``d'' + 2 xi omega d' + omega^2 d = 0``
  with ``d' = u sin(dpsi)``: ``kappa_c = -(2 xi omega u sin(dpsi) + omega^2 d) / u^2``
  (a car left of the line, d > 0, gets a negative, i.e. rightward, correction);
* ``kappa_ref = kappa_t + kappa_c``;
* feedforward from the driver's internal steady-state yaw-plane model,
  ``delta_ff = L kappa_ref + K_us,int u^2 kappa_ref`` with
  ``K_us,int = (m_int / L)(b / C_f - a / C_r)`` [rad per m/s^2] (thesis 3.3, 3.5);
* feedback ``delta_fb = K_p (kappa_ref - r / u)`` (thesis 3.9);
* ``delta = delta_max tanh((delta_ff + delta_fb) / delta_max)``: a smooth steering limit.

Driver skill is the accuracy of the internal model: :func:`internal_model` multiplies the true
vehicle's parameters (by default only the mass, as in the thesis's driver who believes a 1234 kg
car weighs 1000 kg) by a skill multiplier; 1.0 is perfect knowledge.

Longitudinal law (thesis eq. 3.11): ``t = tanh(k_u e_u^3)``, ``e_u = v_target - u``, with
``k_u = 0.2 s^3/m^3``; t > 0 is throttle through the engine map in the current gear, t < 0 brake
through the maximum brake torque and bias (:func:`diffveh.vehicle.pedal_torques`).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from diffveh import bicycle
from diffveh.safe import smooth_max
from diffveh.track import Track, interpolate, periodic_interp

#: Preview fractions of the look-ahead distance (thesis Fig. 4.6).
PREVIEW_FRACTIONS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class InternalModel:
    """The driver's belief about the car: a linear yaw-plane model.

    Attributes:
        mass: () [kg] believed mass.
        a: () [m] believed CG to front axle distance.
        b: () [m] believed CG to rear axle distance.
        c_front: () [N/rad] believed effective front axle cornering stiffness (with
            compliance steer, :func:`diffveh.bicycle.axle_cornering_stiffness`).
        c_rear: () [N/rad] believed effective rear axle cornering stiffness.
        roll_steer: () [rad/N] believed roll-steer understeer per newton of lateral force,
            ``(eps_f + eps_r)(h_cg - h_r) / K_phi``; times the believed mass it is
            :func:`diffveh.bicycle.roll_steer_gradient`, so a believed mass scales it too.
    """

    mass: float
    a: float
    b: float
    c_front: float
    c_rear: float
    roll_steer: float

    def understeer_gradient(self):
        """() [rad per m/s^2] ``K_us,int = (m / L)(b / C_f - a / C_r) + roll steer``, the
        linear model's (:func:`diffveh.bicycle.understeer_gradient`)."""
        tyres = self.mass / (self.a + self.b) * (self.b / self.c_front - self.a / self.c_rear)
        return tyres + self.mass * self.roll_steer


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class DriverParams:
    """Driver gains and internal model (all leaves differentiable floats).

    Attributes:
        xi: () [-] damping ratio of the desired offset decay.
        omega: () [rad/s] natural frequency of the desired offset decay.
        kp: () [rad m] curvature feedback gain K_p.
        speed_gain: () [s^3/m^3] k_u in ``tanh(k_u e_u^3)``.
        preview_base: () [m] constant part of the look-ahead distance.
        preview_time: () [s] speed-proportional part of the look-ahead distance.
        max_steer: () [rad] road-wheel steering limit (smooth).
        internal: the driver's :class:`InternalModel`.
    """

    xi: float
    omega: float
    kp: float
    speed_gain: float
    preview_base: float
    preview_time: float
    max_steer: float
    internal: InternalModel


#: Documented ranges of the driver gains (input validation and optimiser bounds).
BOUNDS = {
    "xi": (0.2, 3.0),
    "omega": (0.1, 5.0),
    "kp": (0.0, 20.0),
    "speed_gain": (0.01, 5.0),
    "preview_base": (0.0, 50.0),
    "preview_time": (0.0, 3.0),
}

#: Default gains, chosen by the sweep in ``scripts/tune_driver.py`` (see docs/driver.md).
DEFAULT_GAINS = {"xi": 0.8, "omega": 4.0, "kp": 4.0}


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Preview:
    """What the driver reads ahead.

    Attributes:
        kappa_target: () [1/m] target curvature (mean over the preview points).
        v_target: () [m/s] target speed (smooth minimum over the preview points).
        distance: () [m] look-ahead distance.
    """

    kappa_target: jax.Array
    v_target: jax.Array
    distance: jax.Array


def internal_model(vehicle, skill=1.0, multipliers: dict | None = None) -> InternalModel:
    """The driver's internal model of ``vehicle``.

    Args:
        vehicle: the true :class:`diffveh.vehicle.VehicleParams`.
        skill: multiplier on the believed mass (1.0 = perfect knowledge; the thesis uses
            1.25 and 1.5).
        multipliers: optional per-parameter multipliers, e.g. ``{"c_front": 0.9}``; a
            ``"mass"`` entry replaces ``skill``.

    Returns:
        The :class:`InternalModel`.

    Example:
        >>> from diffveh.presets import default_car
        >>> im = internal_model(default_car(), skill=1.25)
    """
    cf, cr = bicycle.axle_cornering_stiffness(vehicle)
    mult = {"mass": skill, **(multipliers or {})}
    unknown = set(mult) - {"mass", "a", "b", "c_front", "c_rear", "roll_steer"}
    if unknown:
        raise ValueError(
            f"internal model multipliers: unknown key(s) {sorted(unknown)}; expected "
            "mass, a, b, c_front, c_rear, roll_steer"
        )
    true = {
        "mass": vehicle.mass,
        "a": vehicle.a,
        "b": vehicle.b,
        "c_front": cf,
        "c_rear": cr,
        "roll_steer": bicycle.roll_steer_gradient(vehicle) / vehicle.mass,
    }
    return InternalModel(**{k: v * mult.get(k, 1.0) for k, v in true.items()})


def make_driver(vehicle, skill=1.0, multipliers: dict | None = None, **gains) -> DriverParams:
    """A driver for ``vehicle`` with the default gains, overridden by ``gains``.

    Example:
        >>> from diffveh.presets import default_car
        >>> drv = make_driver(default_car(), skill=1.5, kp=3.0)
    """
    defaults = {
        **DEFAULT_GAINS,
        "speed_gain": 0.2,
        "preview_base": 5.0,
        "preview_time": 0.5,
        "max_steer": vehicle.steering.max_steer,
    }
    unknown = set(gains) - set(defaults)
    if unknown:
        raise ValueError(f"driver: unknown gain(s) {sorted(unknown)}; expected {sorted(defaults)}")
    values = {**defaults, **gains}
    return DriverParams(internal=internal_model(vehicle, skill, multipliers), **values)


def validate(driver: DriverParams, where: str = "driver") -> DriverParams:
    """Check concrete gains against :data:`BOUNDS`; ``ValueError`` naming the gain."""
    for name, (lo, hi) in BOUNDS.items():
        val = float(getattr(driver, name))
        if not (lo <= val <= hi):
            raise ValueError(f"{where}: {name} = {val} is outside its range [{lo}, {hi}]")
    if not float(driver.internal.mass) > 0:
        raise ValueError(f"{where}: internal model mass must be positive")
    return driver


def _safe_speed(u):
    """Forward speed bounded smoothly below by ~1 m/s for the divisions by u."""
    return smooth_max(u, 1.0, 0.5)


def preview_distance(driver: DriverParams, u):
    """() [m] look-ahead distance ``preview_base + preview_time * u`` (thesis eq. 4.3)."""
    return driver.preview_base + driver.preview_time * smooth_max(u, 0.0, 0.1)


def lateral_control(driver: DriverParams, d, dpsi, u, r, kappa_target):
    """Road-wheel steer angle [rad] from the curvature-based law (module docstring).

    Args:
        driver: gains and internal model.
        d: [m] lateral offset from the reference line, left positive.
        dpsi: [rad] heading error psi - psi_track.
        u: [m/s] forward speed.
        r: [rad/s] yaw rate.
        kappa_target: [1/m] previewed target curvature.

    Returns:
        steer [rad], smoothly limited to ``max_steer``.
    """
    us = _safe_speed(u)
    kappa_c = -(2.0 * driver.xi * driver.omega * us * jnp.sin(dpsi) + driver.omega**2 * d) / us**2
    kappa_ref = kappa_target + kappa_c
    im = driver.internal
    # the geometry term uses the wheelbase the driver believes in (im.a + im.b)
    delta_ff = (im.a + im.b) * kappa_ref + im.understeer_gradient() * us**2 * kappa_ref
    delta_fb = driver.kp * (kappa_ref - r / us)
    delta = delta_ff + delta_fb
    return driver.max_steer * jnp.tanh(delta / driver.max_steer)


def longitudinal_control(driver: DriverParams, v_target, u):
    """Pedal t in [-1, 1]: ``tanh(k_u (v_target - u)^3)`` (thesis eq. 3.11)."""
    e = v_target - u
    return jnp.tanh(driver.speed_gain * e * e * e)


def preview(driver: DriverParams, track: Track, v_ref, s, u, sharpness=0.2) -> Preview:
    """Read the track ahead at the preview points (static shape, :data:`PREVIEW_FRACTIONS`).

    Args:
        driver: gives the look-ahead distance.
        track: the processed track.
        v_ref: (M,) [m/s] reference speed at ``track.s``.
        s: () [m] current arc length.
        u: () [m/s] forward speed.
        sharpness: [m/s] width of the smooth minimum of the previewed speeds
            (``-w log(mean(exp(-v / w)))``: between the minimum and the mean, at most
            ``w log 8`` = 0.4 m/s above the minimum).

    Returns:
        :class:`Preview`.
    """
    dist = preview_distance(driver, u)
    s_pts = s + jnp.asarray(PREVIEW_FRACTIONS) * dist
    kappa = interpolate(track, s_pts).curvature
    v = periodic_interp(v_ref, track.length, s_pts)
    v_min = -sharpness * jax.nn.logsumexp(-v / sharpness, b=1.0 / v.shape[0])
    return Preview(kappa_target=jnp.mean(kappa), v_target=v_min, distance=dist)
