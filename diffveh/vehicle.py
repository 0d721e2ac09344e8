"""The 10-DOF vehicle model (SPEC section 3; thesis chapter 2) as pure JAX functions.

Six body degrees of freedom (x, y, z; roll phi, pitch theta, yaw psi) and four wheel spins.
ISO 8855 axes (x forward, y left, z up), positive steer turns left, wheel order FL, FR, RL, RR.

Equations (:func:`derivatives`):

* **Translation** (thesis 2.8-2.10), written in the *yaw-aligned horizontal frame* (x along the
  heading in the road plane, z vertical), so that the road-plane tyre forces and gravity are
  consistent and no spurious ``g sin(phi)`` appears. The frame turns at ``psi_dot``, which is
  the body yaw rate ``r`` at zero roll and pitch (``psi_dot = (q sin phi + r cos phi) /
  cos theta``, 2.55)::

      m (du/dt - psi_dot v) = sum X - F_drag - F_roll
      m (dv/dt + psi_dot u) = sum Y
      m dw/dt               = sum Fz - m g

* **Rotation** (thesis 2.11-2.13, diagonal inertia, body rates p, q, r) with the moments of
  the roll-centre model (2.17-2.19 re-derived in ISO signs)::

      L = sum_i y_i (Fz_i - F_jack_i) + sum_i (h_cg - h_rc,i) Y_i
      M = -sum_i x_i Fz_i - h_cg sum_i X_i
      N = sum_i (x_i Y_i - y_i X_i)

  Lateral tyre forces act on the body at the roll centres (moment arm h_cg - h_rc); the
  vertical load at a corner is the spring/damper/bar force (acting at y_i) plus the jacking
  force (acting through the roll centre, hence no roll moment). Longitudinal tyre forces act
  at the ground (pitch arm h_cg).
* **Euler kinematics** roll-pitch-yaw (2.54/2.55) for d(phi, theta, psi)/dt; world position
  ``dx = u cos psi - v sin psi``, ``dy = u sin psi + v cos psi``; ``dz = w``.
* **Suspension and normal loads**: :mod:`diffveh.suspension` (2.22-2.27 and the jacking fixed
  point, 10 rolled passes by default).
* **Tyres** (:mod:`diffveh.tire`, combined slip): contact-point velocity ``(u - psi_dot y_i,
  v + psi_dot x_i)`` rotated into each wheel's frame by the road-wheel steer (2.52; the same
  steer on both front wheels), forces rotated back to the body (2.53).
* **Wheel spin** (2.29): ``I_w domega/dt = tau_drive - tau_brake smooth_sign(omega) - Fx R``.
* **Resistances**: ``F_drag = 0.5 rho CdA u |u|`` (smooth abs), ``F_roll = c_rr sum(Fz)
  smooth_sign(u)``; both may be zero.

Named simplifications (each small for a passenger car in normal driving):

* **Overturning moment of the displaced mass centre neglected** (as thesis 2.17 does): when the
  body rolls by phi the mass centre moves sideways by (h_cg - h_r) phi, adding
  ``m g (h_cg - h_r) phi`` to the roll moment. Including it would raise the roll gradient by
  the factor ``1 / (1 - m g (h_cg - h_r) / K_phi)``; the ratio ``m g (h_cg - h_r) / K_phi``
  is 0.05 for the default car (5 %; see :func:`overturning_ratio`).
* No anti-dive / anti-squat geometry: all longitudinal load transfer is elastic (through the
  springs, via pitch).
* No unsprung masses; the whole mass is sprung, the wheels only spin (I_w).
* Moments are formed in the yaw-aligned frame and applied about the body axes (error of order
  phi, theta); no tyre aligning moment; parallel steer (no Ackermann), no camber, no compliance
  or roll steer; drag and rolling resistance act at the mass centre (no pitch moment).
* The deflection rate uses Euler-angle rates instead of body rates (see
  :mod:`diffveh.suspension`).
* Standstill: the tyre formula's horizontal shifts (ply steer / conicity, S_h) are faded out
  below about ``VehicleConfig.shift_fade_mps`` of contact-point speed, so that a tyre at rest
  carries no force at zero slip and a parked car is in exact equilibrium. Above a few m/s
  the shifts act in full (at 10 m/s, 99.75 %). Vertical shifts (S_v; zero for set S1 at zero
  camber) are not faded.

Example:
    >>> import jax
    >>> from diffveh.presets import default_car
    >>> from diffveh.vehicle import Controls, derivatives, static_state
    >>> p = default_car()
    >>> s = static_state(p, 20.0)
    >>> ds = jax.jit(derivatives)(s, Controls.straight(), p)
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from diffveh import suspension, tire
from diffveh.safe import smooth_abs, smooth_sign
from diffveh.suspension import GRAVITY_MPS2

__all__ = [
    "GRAVITY_MPS2",
    "Controls",
    "VehicleConfig",
    "VehicleOutputs",
    "VehicleParams",
    "VehicleState",
    "achievable_roll_share_range",
    "controls_from_pedals",
    "derivatives",
    "evaluate",
    "outputs",
    "overturning_ratio",
    "roll_front_share",
    "roll_gradient",
    "roll_stiffness",
    "static_state",
    "wheelbase",
    "with_roll_front_share",
]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class VehicleParams:
    """Vehicle parameters (a pytree of float leaves, SI units; differentiable and vmappable).

    Attributes:
        mass: () [kg] total vehicle mass (all of it treated as sprung).
        i_xx: () [kg m^2] roll moment of inertia about the mass centre.
        i_yy: () [kg m^2] pitch moment of inertia.
        i_zz: () [kg m^2] yaw moment of inertia.
        a: () [m] mass centre to front axle (longitudinal).
        b: () [m] mass centre to rear axle.
        track_front: () [m] front track width t_f.
        track_rear: () [m] rear track width t_r.
        h_cg: () [m] mass-centre height above the ground.
        h_rc_front: () [m] front roll-centre height h_rf.
        h_rc_rear: () [m] rear roll-centre height h_rr.
        k_spring_front: () [N/m] front corner spring rate (at the wheel).
        k_spring_rear: () [N/m] rear corner spring rate.
        c_damper_front: () [N s/m] front corner damper coefficient.
        c_damper_rear: () [N s/m] rear corner damper coefficient.
        k_arb_front: () [N m/rad] front anti-roll bar as axle roll stiffness (>= 0).
        k_arb_rear: () [N m/rad] rear anti-roll bar as axle roll stiffness (>= 0).
        wheel_radius: () [m] tyre rolling radius R_w.
        wheel_inertia: () [kg m^2] spin inertia of one wheel (with its share of the driveline).
        tire: TireParams pytree, Pacejka '89 coefficients used at all four wheels.
        engine_speeds: (n_map,) [rad/s] engine speeds of the full-load map, increasing.
        engine_torques: (n_map,) [N m] full-load engine torque at those speeds.
        engine_min_speed: () [rad/s] engine speed held while the clutch slips (launch).
        shift_speed: () [rad/s] engine speed at which the speed-based gear choice shifts up.
        gear_ratios: (n_gears,) [-] gearbox ratios, engine / gearbox-output speed, decreasing.
        final_drive: () [-] final-drive ratio, gearbox-output / wheel speed.
        driveline_efficiency: () [-] torque efficiency engine -> wheels, in (0, 1].
        drive_front_share: () [-] share of the drive torque to the front axle (0 = RWD).
        brake_torque_max: () [N m] total brake torque of all four wheels at full pedal.
        brake_bias_front: () [-] share of the brake torque on the front axle.
        drag_area: () [m^2] aerodynamic drag area C_d A (may be 0).
        air_density: () [kg/m^3] air density.
        rolling_resistance: () [-] rolling-resistance coefficient c_rr (may be 0).
        max_steer: () [rad] road-wheel steering range (for drivers' smooth limiting).
    """

    mass: float
    i_xx: float
    i_yy: float
    i_zz: float
    a: float
    b: float
    track_front: float
    track_rear: float
    h_cg: float
    h_rc_front: float
    h_rc_rear: float
    k_spring_front: float
    k_spring_rear: float
    c_damper_front: float
    c_damper_rear: float
    k_arb_front: float
    k_arb_rear: float
    wheel_radius: float
    wheel_inertia: float
    tire: tire.TireParams
    engine_speeds: jax.Array
    engine_torques: jax.Array
    engine_min_speed: float
    shift_speed: float
    gear_ratios: jax.Array
    final_drive: float
    driveline_efficiency: float
    drive_front_share: float
    brake_torque_max: float
    brake_bias_front: float
    drag_area: float
    air_density: float
    rolling_resistance: float
    max_steer: float


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class VehicleState:
    """Integrated state of the 10-DOF model (16 scalars + 4 wheel speeds).

    Attributes:
        x: () [m] world position of the mass centre, east-like axis.
        y: () [m] world position, north-like axis (left of x).
        psi: () [rad] yaw angle (heading), counter-clockwise from the world x axis.
        z: () [m] heave: rise of the mass centre above its static height.
        phi: () [rad] roll angle, positive right side down (ISO).
        theta: () [rad] pitch angle, positive nose down (ISO).
        u: () [m/s] forward velocity in the yaw-aligned horizontal frame.
        v: () [m/s] lateral velocity (left positive) in the yaw-aligned horizontal frame.
        w: () [m/s] vertical velocity of the mass centre (= dz/dt).
        p: () [rad/s] body roll rate.
        q: () [rad/s] body pitch rate.
        r: () [rad/s] body yaw rate.
        omega: (4,) [rad/s] wheel spin rates FL, FR, RL, RR (positive rolling forward).
    """

    x: float
    y: float
    psi: float
    z: float
    phi: float
    theta: float
    u: float
    v: float
    w: float
    p: float
    q: float
    r: float
    omega: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Controls:
    """Inputs of the vehicle model.

    Attributes:
        steer: () [rad] road-wheel steer angle of both front wheels (positive turns left).
        drive_torque: (4,) [N m] drive torque at each wheel FL, FR, RL, RR.
        brake_torque: (4,) [N m] brake torque magnitude at each wheel (>= 0; it opposes the
            wheel's rotation).
    """

    steer: float
    drive_torque: jax.Array
    brake_torque: jax.Array

    @staticmethod
    def straight(steer=0.0, drive_torque=None, brake_torque=None) -> Controls:
        """Controls with the given steer and zero (or the given) torques.

        Example:
            >>> c = Controls.straight(0.01)
        """
        zeros = jnp.zeros(4)
        return Controls(
            steer=jnp.asarray(steer, dtype=float),
            drive_torque=zeros if drive_torque is None else jnp.asarray(drive_torque),
            brake_torque=zeros if brake_torque is None else jnp.asarray(brake_torque),
        )


@dataclasses.dataclass(frozen=True)
class VehicleConfig:
    """Static (hashable) settings of the model; pass as a static argument under ``jit``.

    Attributes:
        n_jacking_iter: number of normal-load / jacking fixed-point passes (SPEC: 10).
        fz_eps_n: [N] smoothing width of the wheel-lift clamp ``smooth_relu(Fz)``.
        omega_eps_rad_s: [rad/s] width of the smooth sign that turns brake torque against the
            wheel's rotation.
        speed_eps_mps: [m/s] width of the smooth |u| / sign(u) in drag and rolling resistance.
        slip_v_eps_mps: [m/s] low-speed slip regularisation passed to :func:`tire.slips`.
        shift_fade_mps: [m/s] contact speed below which the tyre's horizontal shifts are
            faded out (standstill equilibrium; module docstring).
    """

    n_jacking_iter: int = 10
    fz_eps_n: float = 10.0
    omega_eps_rad_s: float = 1.0
    speed_eps_mps: float = 0.5
    slip_v_eps_mps: float = 1.0
    shift_fade_mps: float = 0.5


DEFAULT_CONFIG = VehicleConfig()


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class VehicleOutputs:
    """Diagnostic quantities of one model evaluation (wheel arrays FL, FR, RL, RR).

    Attributes:
        fz: (4,) [N] tyre normal loads.
        f_jack: (4,) [N] jacking forces on the body (up positive).
        fx_tire: (4,) [N] longitudinal tyre forces in the wheel frames.
        fy_tire: (4,) [N] lateral tyre forces in the wheel frames.
        fx_body: (4,) [N] tyre forces along the vehicle x axis.
        fy_body: (4,) [N] tyre forces along the vehicle y axis.
        slip_angle: (4,) [rad] ISO slip angles.
        slip_ratio: (4,) [-] slip ratios.
        utilisation: (4,) [-] tyre utilisation (used / available grip).
        ax: () [m/s^2] longitudinal acceleration of the mass centre (yaw-aligned frame).
        ay: () [m/s^2] lateral acceleration of the mass centre (yaw-aligned frame, left +).
        psi_dot: () [rad/s] heading rate (yaw rate of the yaw-aligned frame).
        drag: () [N] aerodynamic drag force.
        rolling: () [N] rolling-resistance force.
    """

    fz: jax.Array
    f_jack: jax.Array
    fx_tire: jax.Array
    fy_tire: jax.Array
    fx_body: jax.Array
    fy_body: jax.Array
    slip_angle: jax.Array
    slip_ratio: jax.Array
    utilisation: jax.Array
    ax: jax.Array
    ay: jax.Array
    psi_dot: jax.Array
    drag: jax.Array
    rolling: jax.Array


# --------------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------------

_DEG = 180.0 / math.pi


def _tyre_forces(tp: tire.TireParams, alpha, kappa, fz, shift_keep, cos_d, sin_d):
    """Combined-slip tyre forces in wheel and body frames at loads ``fz`` (thesis 2.53).

    ``shift_keep`` in [0, 1] scales the formula's horizontal shifts (standstill fade): the
    slips passed to the tyre are offset by ``-(1 - shift_keep) S_h`` so that the formula sees
    ``slip + shift_keep * S_h``. S_h is the tyre's own expression at zero camber
    (``a9 Fz + a10`` [deg], ``b9 Fz + b10`` [%], Fz in kN).
    """
    fz_kn = 1e-3 * fz
    sh_y = (tp.a9 * fz_kn + tp.a10) / _DEG  # [rad]
    sh_x = (tp.b9 * fz_kn + tp.b10) * 1e-2  # [-]
    fade = 1.0 - shift_keep
    fx, fy, util = tire.combined(tp, alpha - fade * sh_y, kappa - fade * sh_x, fz)
    fx_body = cos_d * fx - sin_d * fy  # 2.53: f_v = R_delta^T f_t
    fy_body = sin_d * fx + cos_d * fy
    return fx, fy, util, fx_body, fy_body


def evaluate(
    state: VehicleState,
    controls: Controls,
    params: VehicleParams,
    config: VehicleConfig = DEFAULT_CONFIG,
) -> tuple[VehicleState, VehicleOutputs]:
    """State derivative and diagnostic outputs of the 10-DOF model (module docstring).

    Args:
        state: current state.
        controls: steer and per-wheel torques.
        params: vehicle parameters.
        config: static settings (hashable; static under ``jit``).

    Returns:
        ``(d_state, outputs)``: the time derivative as a :class:`VehicleState` and the
        :class:`VehicleOutputs`.

    Example:
        >>> from diffveh.presets import default_car
        >>> p = default_car()
        >>> ds, out = evaluate(static_state(p, 0.0), Controls.straight(), p)
        >>> round(float(out.fz.sum() / (p.mass * GRAVITY_MPS2)), 9)
        1.0
    """
    m = params.mass
    geom = suspension.corner_geometry(params)

    # Shared trigonometry, once per evaluation (SPEC section 10).
    s_phi, c_phi = jnp.sin(state.phi), jnp.cos(state.phi)
    s_th, c_th = jnp.sin(state.theta), jnp.cos(state.theta)
    s_psi, c_psi = jnp.sin(state.psi), jnp.cos(state.psi)
    s_st, c_st = jnp.sin(controls.steer), jnp.cos(controls.steer)
    sin_d = suspension.per_wheel(s_st, jnp.zeros_like(s_st))  # steer: front delta, rear 0
    cos_d = suspension.per_wheel(c_st, jnp.ones_like(c_st))

    # Euler kinematics, thesis 2.55 (roll-pitch-yaw).
    yaw_part = state.q * s_phi + state.r * c_phi
    phi_dot = state.p + yaw_part * s_th / c_th
    theta_dot = state.q * c_phi - state.r * s_phi
    psi_dot = yaw_part / c_th

    # Suspension forces, 2.23-2.27.
    f_susp = suspension.suspension_forces(
        geom, state.z, state.phi, state.theta, state.w, phi_dot, theta_dot, config.fz_eps_n
    )

    # Contact-point velocities (road plane) -> wheel frames (2.52) -> slips.
    vx_b = state.u - psi_dot * geom.y
    vy_b = state.v + psi_dot * geom.x
    vx_w = cos_d * vx_b + sin_d * vy_b
    vy_w = -sin_d * vx_b + cos_d * vy_b
    alpha, kappa = tire.slips(
        vx_w, vy_w, state.omega, params.wheel_radius, v_eps=config.slip_v_eps_mps
    )
    speed_sq = vx_w * vx_w + vy_w * vy_w
    shift_keep = speed_sq / (speed_sq + config.shift_fade_mps**2)

    def lateral_force(fz):
        return _tyre_forces(params.tire, alpha, kappa, fz, shift_keep, cos_d, sin_d)[4]

    # Normal loads with jacking: fixed point (rolled fori_loop), then the tyres once more.
    fz, f_jack = suspension.solve_normal_loads(
        geom, f_susp, lateral_force, config.n_jacking_iter, config.fz_eps_n
    )
    fx, fy, util, fx_b, fy_b = _tyre_forces(params.tire, alpha, kappa, fz, shift_keep, cos_d, sin_d)

    # Resistances (may be zero).
    drag = 0.5 * params.air_density * params.drag_area * state.u
    drag = drag * smooth_abs(state.u, config.speed_eps_mps)
    sum_fz = jnp.sum(fz)
    rolling = params.rolling_resistance * sum_fz * smooth_sign(state.u, config.speed_eps_mps)

    # Translation, 2.8-2.10 in the yaw-aligned frame.
    sum_x = jnp.sum(fx_b)
    sum_y = jnp.sum(fy_b)
    ax = (sum_x - drag - rolling) / m
    ay = sum_y / m
    du = psi_dot * state.v + ax
    dv = -psi_dot * state.u + ay
    dw = sum_fz / m - GRAVITY_MPS2

    # Moments of the roll-centre model (2.17-2.19, ISO signs) and rotation, 2.11-2.13.
    roll_moment = jnp.sum(geom.y * (fz - f_jack)) + jnp.sum((params.h_cg - geom.h_rc) * fy_b)
    pitch_moment = -jnp.sum(geom.x * fz) - params.h_cg * sum_x
    yaw_moment = jnp.sum(geom.x * fy_b - geom.y * fx_b)
    dp = (roll_moment + (params.i_yy - params.i_zz) * state.q * state.r) / params.i_xx
    dq = (pitch_moment + (params.i_zz - params.i_xx) * state.p * state.r) / params.i_yy
    dr = (yaw_moment + (params.i_xx - params.i_yy) * state.p * state.q) / params.i_zz

    # Wheel spin, 2.29 (brake torque against the rotation through a smooth sign).
    brake = controls.brake_torque * smooth_sign(state.omega, config.omega_eps_rad_s)
    domega = (controls.drive_torque - brake - fx * params.wheel_radius) / params.wheel_inertia

    d_state = VehicleState(
        x=state.u * c_psi - state.v * s_psi,
        y=state.u * s_psi + state.v * c_psi,
        psi=psi_dot,
        z=state.w,
        phi=phi_dot,
        theta=theta_dot,
        u=du,
        v=dv,
        w=dw,
        p=dp,
        q=dq,
        r=dr,
        omega=domega,
    )
    out = VehicleOutputs(
        fz=fz,
        f_jack=f_jack,
        fx_tire=fx,
        fy_tire=fy,
        fx_body=fx_b,
        fy_body=fy_b,
        slip_angle=alpha,
        slip_ratio=kappa,
        utilisation=util,
        ax=ax,
        ay=ay,
        psi_dot=psi_dot,
        drag=drag,
        rolling=rolling,
    )
    return d_state, out


def derivatives(
    state: VehicleState,
    controls: Controls,
    params: VehicleParams,
    config: VehicleConfig = DEFAULT_CONFIG,
) -> VehicleState:
    """Time derivative of the state (the right-hand side of the 10-DOF model).

    Args:
        state: current state.
        controls: road-wheel steer and per-wheel drive / brake torques.
        params: vehicle parameters.
        config: static settings (``jax.jit(derivatives, static_argnames="config")``).

    Returns:
        ``d_state``: a :class:`VehicleState` holding d/dt of every field.

    Example:
        >>> from diffveh.presets import default_car
        >>> p = default_car()
        >>> ds = derivatives(static_state(p, 15.0), Controls.straight(0.02), p)
        >>> bool(ds.r > 0)  # positive steer: yaw rate builds up to the left
        True
    """
    return evaluate(state, controls, params, config)[0]


def outputs(
    state: VehicleState,
    controls: Controls,
    params: VehicleParams,
    config: VehicleConfig = DEFAULT_CONFIG,
) -> VehicleOutputs:
    """Diagnostics (normal loads, tyre forces, slips, utilisation, accelerations).

    Example:
        >>> from diffveh.presets import default_car
        >>> p = default_car()
        >>> fz = outputs(static_state(p, 0.0), Controls.straight(), p).fz
    """
    return evaluate(state, controls, params, config)[1]


def static_state(params: VehicleParams, speed_mps=0.0) -> VehicleState:
    """State at the static ride height, heading along +x at ``speed_mps``, wheels rolling.

    At zero speed this is the exact static equilibrium (every derivative ~0).

    Example:
        >>> from diffveh.presets import default_car
        >>> s = static_state(default_car(), 20.0)
    """
    zero = jnp.zeros_like(jnp.asarray(params.mass))
    speed = zero + speed_mps
    return VehicleState(
        x=zero,
        y=zero,
        psi=zero,
        z=zero,
        phi=zero,
        theta=zero,
        u=speed,
        v=zero,
        w=zero,
        p=zero,
        q=zero,
        r=zero,
        omega=jnp.ones(4, dtype=zero.dtype) * speed / params.wheel_radius,
    )


def controls_from_pedals(
    params: VehicleParams, state: VehicleState, steer, pedal, smooth: bool = False
) -> Controls:
    """Controls from a steer angle and one pedal signal t in [-1, 1] (throttle > 0 > brake).

    Uses :func:`diffveh.powertrain.pedal_torques` with the gear chosen by the speed ``u``.

    Example:
        >>> from diffveh.presets import default_car
        >>> p = default_car()
        >>> c = controls_from_pedals(p, static_state(p, 20.0), 0.0, 0.3)
    """
    from diffveh import powertrain

    drive, brake = powertrain.pedal_torques(params, pedal, state.omega, state.u, smooth=smooth)
    return Controls(steer=jnp.asarray(steer, dtype=float), drive_torque=drive, brake_torque=brake)


# --------------------------------------------------------------------------------------------
# Roll stiffness and handling balance
# --------------------------------------------------------------------------------------------


def wheelbase(params: VehicleParams):
    """Wheelbase L = a + b [m]."""
    return params.a + params.b


def roll_stiffness(params: VehicleParams):
    """Axle roll stiffnesses ``K_phi = k t^2/2 + K_arb`` [N m/rad] as ``(front, rear)``."""
    return suspension.axle_roll_stiffness(params)


def roll_front_share(params: VehicleParams):
    """Front share of the total roll stiffness, ``K_f / (K_f + K_r)`` [-]."""
    kf, kr = roll_stiffness(params)
    return kf / (kf + kr)


def roll_axis_height(params: VehicleParams):
    """Roll-axis height at the mass centre, ``h_r = (h_rf b + h_rr a) / L`` [m] (thesis 2.22)."""
    return (params.h_rc_front * params.b + params.h_rc_rear * params.a) / wheelbase(params)


def roll_gradient(params: VehicleParams):
    """Steady roll angle per lateral acceleration of this model [rad per m/s^2].

    ``m (h_cg - h_r) / (K_f + K_r)`` (roll moment of the lateral tyre forces about the roll
    axis over the total roll stiffness; the overturning moment of the displaced mass centre is
    neglected, see :func:`overturning_ratio`).
    """
    kf, kr = roll_stiffness(params)
    return params.mass * (params.h_cg - roll_axis_height(params)) / (kf + kr)


def overturning_ratio(params: VehicleParams):
    """Size of the neglected overturning moment, ``m g (h_cg - h_r) / K_phi`` [-].

    The roll gradient with that moment included would be larger by ``1 / (1 - ratio)``.
    """
    kf, kr = roll_stiffness(params)
    return params.mass * GRAVITY_MPS2 * (params.h_cg - roll_axis_height(params)) / (kf + kr)


def achievable_roll_share_range(params: VehicleParams) -> tuple[float, float]:
    """Front roll-stiffness shares reachable with non-negative anti-roll bars [-].

    At the current total roll stiffness ``K = K_f + K_r``: from ``k_f t_f^2 / (2 K)`` (no front
    bar) to ``1 - k_r t_r^2 / (2 K)`` (no rear bar). Needs concrete parameters.
    """
    sf, sr = suspension.spring_roll_stiffness(params)
    total = sum(float(k) for k in roll_stiffness(params))
    return float(sf) / total, 1.0 - float(sr) / total


def with_roll_front_share(params: VehicleParams, share) -> VehicleParams:
    """Set the front share of the total roll stiffness, keeping the total fixed.

    The anti-roll bars take up the change: ``K_arb,f = share K - k_f t_f^2 / 2`` and
    ``K_arb,r = (1 - share) K - k_r t_r^2 / 2``. Differentiable in ``share`` (and in the
    parameters); high share = more understeer, low = more oversteer (SPEC section 3).

    Args:
        params: vehicle parameters.
        share: front share in (0, 1); when concrete it must lie in
            :func:`achievable_roll_share_range` (non-negative bars).

    Returns:
        The parameters with new ``k_arb_front`` / ``k_arb_rear``.

    Raises:
        ValueError: a concrete share outside (0, 1) or outside the achievable range.

    Example:
        >>> from diffveh.presets import default_car
        >>> p = with_roll_front_share(default_car(), 0.7)
        >>> round(float(roll_front_share(p)), 6)
        0.7
    """
    kf, kr = roll_stiffness(params)
    total = kf + kr
    sf, sr = suspension.spring_roll_stiffness(params)
    if not isinstance(share, jax.core.Tracer) and not any(
        isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(params)
    ):
        s = float(share)
        lo, hi = achievable_roll_share_range(params)
        if not (0.0 < s < 1.0) or not math.isfinite(s):
            raise ValueError(f"roll front share: expected a number in (0, 1), got {s}")
        if s < lo - 1e-12 or s > hi + 1e-12:
            raise ValueError(
                f"roll front share {s:.4f} needs a negative anti-roll bar; with these springs "
                f"and a total roll stiffness of {float(total):.0f} N m/rad the achievable range "
                f"is {lo:.4f} .. {hi:.4f}"
            )
    return dataclasses.replace(
        params, k_arb_front=share * total - sf, k_arb_rear=(1.0 - share) * total - sr
    )
