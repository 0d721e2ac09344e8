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
* **Suspension and normal loads**: :mod:`diffveh.model.suspension` (2.22-2.27 and the jacking fixed
  point, 10 rolled passes by default).
* **Tyres** (:mod:`diffveh.model.tire`, combined slip; :mod:`diffveh.model.wheel` for the per-axle
tyre
  and the slip relaxation): contact-point velocity ``(u - psi_dot y_i - h_cg theta_dot,
  v + psi_dot x_i + (h_cg - h_rc,i) phi_dot)`` (the wheels are linked to the body at the roll
  centres laterally and at the ground longitudinally, so the body rolls about the roll axis
  and pitches about the ground-level pitch centre) rotated into each wheel's frame by its
  road-wheel angle (2.52; :mod:`diffveh.model.steering`: steer command, roll steer and compliance
  steer, the latter iterated with the jacking fixed point), forces rotated back to the body
  (2.53). Right-hand tyres are the mirror images of the left-hand ones.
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
  phi, theta); no tyre aligning moment; parallel steer (no Ackermann), no camber; drag and
  rolling resistance act at the mass centre (no pitch moment).
* The deflection rate uses Euler-angle rates instead of body rates (see
  :mod:`diffveh.model.suspension`).
* Standstill: the tyre formula's horizontal shifts (ply steer / conicity, S_h) are faded out
  below about ``VehicleConfig.shift_fade_mps`` of contact-point speed, so that a tyre at rest
  carries no force at zero slip and a parked car is in exact equilibrium. Above a few m/s
  the shifts act in full (at 10 m/s, 99.75 %). Vertical shifts (S_v; zero for set S1 at zero
  camber) are not faded.

Example:
    >>> import jax
    >>> from diffveh.io.presets import default_car
    >>> from diffveh.model.vehicle import Controls, derivatives, static_state
    >>> p = default_car()
    >>> s = static_state(p, 20.0)
    >>> ds = jax.jit(derivatives)(s, Controls.straight(), p)
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from diffveh.model import bicycle, powertrain, resistance, steering, suspension, tire, wheel
from diffveh.model import brakes as brakes_mod
from diffveh.model.brakes import BrakeParams
from diffveh.model.powertrain import PowertrainParams
from diffveh.model.resistance import ResistanceParams
from diffveh.model.steering import SteeringParams
from diffveh.model.suspension import GRAVITY_MPS2, SuspensionParams
from diffveh.model.wheel import WheelParams
from diffveh.numerics import fastmath
from diffveh.numerics.safe import smooth_abs, smooth_sign

__all__ = [
    "FIELD_OWNER",
    "GRAVITY_MPS2",
    "SUBSYSTEMS",
    "Controls",
    "LoadGuess",
    "VehicleConfig",
    "VehicleOutputs",
    "VehicleParams",
    "VehicleState",
    "achievable_roll_share_range",
    "controls_from_pedals",
    "derivatives",
    "evaluate",
    "field_names",
    "full_pedal_forces",
    "get_field",
    "load_guess",
    "outputs",
    "overturning_ratio",
    "pedal_torques",
    "replace_fields",
    "roll_front_share",
    "roll_gradient",
    "roll_stiffness",
    "select_gear",
    "static_state",
    "steady_cornering_state",
    "steady_load_guess",
    "weight_front_share",
    "wheelbase",
    "with_roll_front_share",
    "with_weight_front_share",
]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class VehicleParams:
    """Vehicle parameters: the body, composed with one parameter class per subsystem.

    A pytree of float leaves in SI units (differentiable and vmappable). Every leaf has a
    name that is unique over the whole car (``k_spring_front``, ``drag_area``, ...), so
    :func:`get_field` and :func:`replace_fields` address any of them by that flat name, as
    the TOML files, ``diffveh sweep`` and the optimiser do.

    Attributes:
        mass: () [kg] total vehicle mass (all of it treated as sprung).
        i_xx: () [kg m^2] roll moment of inertia about the mass centre.
        i_yy: () [kg m^2] pitch moment of inertia about the mass centre.
        i_zz: () [kg m^2] yaw moment of inertia.
        a: () [m] mass centre to front axle (longitudinal).
        b: () [m] mass centre to rear axle.
        h_cg: () [m] mass-centre height above the ground.
        suspension: :class:`~diffveh.model.suspension.SuspensionParams` (tracks, roll centres,
            springs, dampers, anti-roll bars).
        steering: :class:`~diffveh.model.steering.SteeringParams` (range, roll and compliance
            steer).
        wheels: :class:`~diffveh.model.wheel.WheelParams` (tyre per axle, radius, inertia,
            relaxation).
        powertrain: :class:`~diffveh.model.powertrain.PowertrainParams` (engine map, gears,
            driveline).
        brakes: :class:`~diffveh.model.brakes.BrakeParams` (maximum torque, bias).
        resistance: :class:`~diffveh.model.resistance.ResistanceParams` (drag, rolling).
    """

    mass: float
    i_xx: float
    i_yy: float
    i_zz: float
    a: float
    b: float
    h_cg: float
    suspension: SuspensionParams
    steering: SteeringParams
    wheels: WheelParams
    powertrain: PowertrainParams
    brakes: BrakeParams
    resistance: ResistanceParams


#: The subsystem attributes of :class:`VehicleParams`, in order.
SUBSYSTEMS = ("suspension", "steering", "wheels", "powertrain", "brakes", "resistance")
_SUBSYSTEM_TYPES = {
    "suspension": SuspensionParams,
    "steering": SteeringParams,
    "wheels": WheelParams,
    "powertrain": PowertrainParams,
    "brakes": BrakeParams,
    "resistance": ResistanceParams,
}
_BODY_FIELDS = ("mass", "i_xx", "i_yy", "i_zz", "a", "b", "h_cg")
#: flat field name -> owning subsystem attribute ("" for the body's own fields).
FIELD_OWNER = {
    **{name: "" for name in _BODY_FIELDS},
    **{f.name: sub for sub, cls in _SUBSYSTEM_TYPES.items() for f in dataclasses.fields(cls)},
}


def field_names() -> tuple[str, ...]:
    """Every flat field name of :class:`VehicleParams` (body first, then the subsystems)."""
    return tuple(FIELD_OWNER)


def get_field(params: VehicleParams, name: str):
    """The leaf ``name`` (a flat field name, e.g. ``"k_spring_front"``) of ``params``.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> round(float(get_field(default_car(), "wheel_radius")), 6)
        0.344
    """
    if name not in FIELD_OWNER:
        raise KeyError(f"unknown vehicle parameter {name!r}")
    owner = FIELD_OWNER[name]
    return getattr(getattr(params, owner) if owner else params, name)


def replace_fields(params: VehicleParams, **changes) -> VehicleParams:
    """``params`` with leaves replaced by flat name (differentiable, any owner).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> p = replace_fields(default_car(), mass=1200.0, drag_area=0.0)
    """
    body, per_sub = {}, {}
    for name, value in changes.items():
        if name not in FIELD_OWNER:
            raise KeyError(f"unknown vehicle parameter {name!r}")
        owner = FIELD_OWNER[name]
        if owner:
            per_sub.setdefault(owner, {})[name] = value
        else:
            body[name] = value
    for owner, vals in per_sub.items():
        body[owner] = dataclasses.replace(getattr(params, owner), **vals)
    return dataclasses.replace(params, **body)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class VehicleState:
    """Integrated state of the 10-DOF model (12 scalars, 4 wheel speeds, 8 tyre slips).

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
        slip_lat: (4,) [-] relaxed lateral slip, the tangent of the transient slip angle
            (:mod:`diffveh.model.wheel`; steady state ``v_y / |v_x|`` in the wheel frame).
        slip_long: (4,) [-] relaxed longitudinal slip ratio (steady state
            ``(omega R - v_x) / |v_x|``).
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
    slip_lat: jax.Array
    slip_long: jax.Array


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
        n_jacking_iter: number of normal-load / jacking (and compliance-steer) fixed-point
            passes (SPEC: 10).
        fz_eps_n: [N] smoothing width of the wheel-lift clamp ``smooth_relu(Fz)``.
        omega_eps_rad_s: [rad/s] width of the smooth sign that turns brake torque against the
            wheel's rotation. Below it the brake acts as a viscous damper of
            ``T_brake / omega_eps`` on the wheel; 4 rad/s keeps that mode within the explicit
            Euler step at 2 ms (``T dt / (omega_eps I_w)`` = 0.57 for a front wheel of the
            default car at full brake), where 1 rad/s made a braked wheel chatter.
        speed_eps_mps: [m/s] width of the smooth |u| / sign(u) in drag and rolling resistance.
        slip_v_eps_mps: [m/s] width of the smooth |v_x| in the slip relaxation (no division
            by it, so it may be small).
        shift_fade_mps: [m/s] contact speed below which the tyre's horizontal shifts are
            faded out (standstill equilibrium; module docstring).
    """

    n_jacking_iter: int = 10
    fz_eps_n: float = 10.0
    omega_eps_rad_s: float = 4.0
    speed_eps_mps: float = 0.5
    slip_v_eps_mps: float = 0.1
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
        slip_angle: (4,) [rad] ISO slip angles seen by the tyres (relaxed, with carcass
            damping).
        slip_ratio: (4,) [-] relaxed slip ratios (the states).
        utilisation: (4,) [-] tyre utilisation (used / available grip).
        delta: (4,) [rad] road-wheel angles (steer command, roll and compliance steer).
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
    delta: jax.Array
    ax: jax.Array
    ay: jax.Array
    psi_dot: jax.Array
    drag: jax.Array
    rolling: jax.Array


# --------------------------------------------------------------------------------------------
# The model
# --------------------------------------------------------------------------------------------

_DEG = 180.0 / math.pi


def _tyre_forces(tp: tire.TireParams, slip_lat, slip_long, fz, shift_keep, cos_d, sin_d):
    """Combined-slip tyre forces in wheel and body frames at loads ``fz`` (thesis 2.53).

    ``slip_lat`` is the tangent of the slip angle (ISO), ``slip_long`` the slip ratio.

    *Mirrored tyres.* The right-hand tyres are the mirror images of the left-hand ones: a
    right tyre gives ``Fy_R(alpha) = -Fy_L(-alpha)``. The set's lateral shifts (S_h, S_v:
    ply steer and conicity, which S1 has at zero camber) then push the left and right tyres
    of an axle in opposite directions, so straight running with zero steer has zero net side
    force and zero yaw moment (a car whose tyres all pull the same way would drift left).

    ``shift_keep`` in [0, 1] scales the formula's horizontal shifts (standstill fade): the
    slips passed to the tyre are offset by ``-(1 - shift_keep) S_h`` so that the formula sees
    ``slip + shift_keep * S_h``. S_h is the tyre's own expression at zero camber
    (``a9 Fz + a10`` [deg], ``b9 Fz + b10`` [%], Fz in kN).
    """
    side = suspension.per_wheel(1.0, 1.0, left_right_sign=True).astype(fz.dtype)
    alpha = fastmath.atan(slip_lat)
    fz_kn = 1e-3 * fz
    sh_y = (tp.a9 * fz_kn + tp.a10) / _DEG  # [rad]
    sh_x = (tp.b9 * fz_kn + tp.b10) * 1e-2  # [-]
    fade = 1.0 - shift_keep
    fx, fy_mirror, util = tire.combined(tp, side * alpha - fade * sh_y, slip_long - fade * sh_x, fz)
    fy = side * fy_mirror
    fx_body = cos_d * fx - sin_d * fy  # 2.53: f_v = R_delta^T f_t
    fy_body = sin_d * fx + cos_d * fy
    return alpha, fx, fy, util, fx_body, fy_body


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LoadGuess:
    """Starting point of the normal-load / jacking / compliance-steer fixed point.

    A time loop carries the previous evaluation's solution (:func:`load_guess`) so that each
    step starts the fixed point near its answer (a warm start) and needs fewer passes.

    Attributes:
        f_jack: (4,) [N] jacking forces on the body.
        fy_axles: (2,) [N] front and rear axle lateral tyre forces (wheel frames), the
            compliance steer's input.
    """

    f_jack: jax.Array
    fy_axles: jax.Array


def load_guess(out: VehicleOutputs) -> LoadGuess:
    """The :class:`LoadGuess` an evaluation's outputs give for the next one."""
    fy = out.fy_tire
    return LoadGuess(f_jack=out.f_jack, fy_axles=jnp.stack([fy[0] + fy[1], fy[2] + fy[3]]))


def evaluate(
    state: VehicleState,
    controls: Controls,
    params: VehicleParams,
    config: VehicleConfig = DEFAULT_CONFIG,
    guess: LoadGuess | None = None,
) -> tuple[VehicleState, VehicleOutputs]:
    """State derivative and diagnostic outputs of the 10-DOF model (module docstring).

    Args:
        state: current state.
        controls: steer and per-wheel torques.
        params: vehicle parameters.
        config: static settings (hashable; static under ``jit``).
        guess: optional warm start of the normal-load fixed point (default: zero jacking
            force and axle forces, the cold start of ``config.n_jacking_iter`` passes).

    Returns:
        ``(d_state, outputs)``: the time derivative as a :class:`VehicleState` and the
        :class:`VehicleOutputs`.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> p = default_car()
        >>> ds, out = evaluate(static_state(p, 0.0), Controls.straight(), p)
        >>> round(float(out.fz.sum() / (p.mass * GRAVITY_MPS2)), 9)
        1.0
    """
    m = params.mass
    wh = params.wheels
    geom = suspension.corner_geometry(params.suspension, m, params.a, params.b)
    tp = wheel.axle_tire(wh)

    # Shared trigonometry of the attitude, once per evaluation (SPEC section 10).
    # (vectorisable sin / cos: XLA's CPU backend does not vectorise jnp.sin,
    # diffveh.numerics.fastmath)
    s_phi, c_phi = fastmath.sin(state.phi), fastmath.cos(state.phi)
    s_th, c_th = fastmath.sin(state.theta), fastmath.cos(state.theta)
    s_psi, c_psi = fastmath.sin(state.psi), fastmath.cos(state.psi)

    # Euler kinematics, thesis 2.55 (roll-pitch-yaw).
    yaw_part = state.q * s_phi + state.r * c_phi
    phi_dot = state.p + yaw_part * s_th / c_th
    theta_dot = state.q * c_phi - state.r * s_phi
    psi_dot = yaw_part / c_th

    # Suspension forces, 2.23-2.27.
    f_susp = suspension.suspension_forces(
        geom, state.z, state.phi, state.theta, state.w, phi_dot, theta_dot, config.fz_eps_n
    )

    # Contact-point velocities in the road plane. The wheels are linked to the body at the
    # roll centres laterally and at the ground longitudinally (where the model applies the
    # tyre forces), so a rolling body sways its mass centre over the wheels and a pitching
    # one surges it: roll about the roll axis and pitch about the ground-level pitch centre,
    # the parallel-axis terms appearing through the tyres' hold on those points.
    vx_b = state.u - psi_dot * geom.y - params.h_cg * theta_dot
    vy_b = state.v + psi_dot * geom.x + (params.h_cg - geom.h_rc) * phi_dot
    speed_sq = vx_b * vx_b + vy_b * vy_b
    shift_keep = speed_sq / (speed_sq + config.shift_fade_mps**2)
    tau = wh.carcass_damping

    def tyres(fz, fy_axles):
        """Road-wheel angles from the axle forces (compliance), slips, then the tyres."""
        d_front, d_rear = steering.road_wheel_angles(
            params.steering, controls.steer, state.phi, fy_axles[0], fy_axles[1]
        )
        d_axles = jnp.stack([d_front, d_rear])
        s_ax, c_ax = fastmath.sin(d_axles), fastmath.cos(d_axles)
        sin_d = suspension.per_wheel(s_ax[0], s_ax[1])
        cos_d = suspension.per_wheel(c_ax[0], c_ax[1])
        vx_w = cos_d * vx_b + sin_d * vy_b  # 2.52: wheel frames
        vy_w = -sin_d * vx_b + cos_d * vy_b
        v_abs = smooth_abs(vx_w, config.slip_v_eps_mps)
        d_lat, d_long = wheel.relaxed_slip_rates(
            wh, state.slip_lat, state.slip_long, vx_w, vy_w, state.omega, v_abs
        )
        # Carcass damping: the formula sees the slip plus tau times its rate.
        forces = _tyre_forces(
            tp,
            state.slip_lat + tau * d_lat,
            state.slip_long + tau * d_long,
            fz,
            shift_keep,
            cos_d,
            sin_d,
        )
        return forces, (d_lat, d_long), suspension.per_wheel(d_front, d_rear)

    def tyres_and_side_forces(fz, fy_axles):
        forces, rates, delta = tyres(fz, fy_axles)
        fy = forces[2]
        fy_next = jnp.stack([fy[0] + fy[1], fy[2] + fy[3]])
        return forces[5], fy_next, (forces, rates, delta)

    # Normal loads with jacking, iterated jointly with the compliance steer (rolled
    # fori_loop), the tyres' last pass at the converged loads and angles.
    fz, f_jack, _, tyre_out = suspension.solve_normal_loads_and_forces(
        geom,
        f_susp,
        tyres_and_side_forces,
        config.n_jacking_iter,
        config.fz_eps_n,
        aux_init=jnp.zeros(2, dtype=f_susp.dtype) if guess is None else guess.fy_axles,
        f_jack_init=None if guess is None else guess.f_jack,
    )
    (alpha, fx, fy, util, fx_b, fy_b), (d_lat, d_long), delta = tyre_out

    # Resistances (may be zero).
    sum_fz = jnp.sum(fz)
    drag, rolling = resistance.resistance_forces(
        params.resistance, state.u, sum_fz, config.speed_eps_mps
    )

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
    domega = (controls.drive_torque - brake - fx * wh.wheel_radius) / wh.wheel_inertia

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
        slip_lat=d_lat,
        slip_long=d_long,
    )
    out = VehicleOutputs(
        fz=fz,
        f_jack=f_jack,
        fx_tire=fx,
        fy_tire=fy,
        fx_body=fx_b,
        fy_body=fy_b,
        slip_angle=alpha,
        slip_ratio=state.slip_long,
        utilisation=util,
        delta=delta,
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
        >>> from diffveh.io.presets import default_car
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
        >>> from diffveh.io.presets import default_car
        >>> p = default_car()
        >>> fz = outputs(static_state(p, 0.0), Controls.straight(), p).fz
    """
    return evaluate(state, controls, params, config)[1]


def steady_cornering_state(params: VehicleParams, speed_mps, curvature) -> VehicleState:
    """:func:`static_state` turned into the linear model's steady turn of ``curvature``.

    Yaw rate ``u kappa``; roll ``dphi/da_y a_y`` (:func:`roll_gradient`); tyre slips at
    which each axle carries its steady share of ``m a_y`` (front ``b / L``, rear ``a / L``)
    with the tyres' own cornering stiffness
    (:func:`diffveh.model.bicycle.tyre_cornering_stiffness`);
    lateral velocity from the rear axle's kinematics including its roll and compliance steer.
    Small-angle, linear: a start close to, not exactly at, the 10-DOF car's steady state,
    so that a lap on a curve does not begin with a step of the tyres' relaxed slips.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> s = steady_cornering_state(default_car(), 20.0, 0.01)  # R = 100 m, 4 m/s^2
    """
    car = static_state(params, speed_mps)
    u = car.u
    r = u * curvature
    ay = u * r
    y_front, y_rear = _steady_axle_forces(params, ay)
    c_front, c_rear = bicycle.tyre_cornering_stiffness(params)
    phi = roll_gradient(params) * ay
    st = params.steering
    delta_rear = st.roll_steer_rear * phi + st.compliance_steer_rear * y_rear
    slip_front = -y_front / c_front  # ISO: the lateral force is -C tan(alpha)
    slip_rear = -y_rear / c_rear
    v = u * (slip_rear + delta_rear) + params.b * r
    return dataclasses.replace(
        car,
        r=r,
        v=v,
        phi=phi,
        slip_lat=suspension.per_wheel(slip_front, slip_rear),
    )


def _steady_axle_forces(params: VehicleParams, ay):
    """() [N] front and rear axle side forces of a steady turn at ``ay`` [m/s^2]: each axle's
    static share of ``m a_y`` (front ``b / L``, rear ``a / L``)."""
    length = wheelbase(params)
    return params.mass * ay * params.b / length, params.mass * ay * params.a / length


def steady_load_guess(params: VehicleParams, speed_mps, curvature) -> LoadGuess:
    """The :class:`LoadGuess` of the linear steady turn of :func:`steady_cornering_state`:
    axle side forces ``m a_y b / L`` and ``m a_y a / L``, split equally between the wheels,
    and the jacking forces they give. A first warm start without a tyre evaluation (a time
    loop then refines it step by step).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> g = steady_load_guess(default_car(), 20.0, 0.01)
    """
    y_front, y_rear = _steady_axle_forces(params, speed_mps * speed_mps * curvature)
    geom = suspension.corner_geometry(params.suspension, params.mass, params.a, params.b)
    f_jack = suspension.jacking_forces(geom, suspension.per_wheel(0.5 * y_front, 0.5 * y_rear))
    return LoadGuess(f_jack=f_jack, fy_axles=jnp.stack([y_front, y_rear]))


def static_state(params: VehicleParams, speed_mps=0.0) -> VehicleState:
    """State at the static ride height, heading along +x at ``speed_mps``, wheels rolling.

    At zero speed this is the exact static equilibrium (every derivative ~0).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> s = static_state(default_car(), 20.0)
    """
    zero = jnp.zeros_like(jnp.asarray(params.mass))
    speed = zero + speed_mps
    zeros4 = jnp.zeros(4, dtype=zero.dtype)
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
        omega=jnp.ones(4, dtype=zero.dtype) * speed / params.wheels.wheel_radius,
        slip_lat=zeros4,
        slip_long=zeros4,
    )


#: [-] pedal travel (fraction of full travel) over which the smooth split of
#: :func:`pedal_torques` (``smooth=True``) builds up the throttle or the brake: the actuators'
#: free travel, ~5 mm of a 120 mm pedal (see :func:`pedal_torques`).
PEDAL_BLEND = 0.04


def pedal_torques(
    params: VehicleParams, pedal, omega_wheels, speed_mps, smooth: bool = False, gear=None
):
    """Map one pedal signal t in [-1, 1] (SPEC section 6) to drive and brake torques per wheel.

    ``t > 0`` is throttle (:func:`diffveh.model.powertrain.drive_torques`), ``t < 0`` brake
    (:func:`diffveh.model.brakes.brake_torques`); ``gear`` (0-based index) selects a gear
    explicitly.

    ``smooth=False``: throttle ``clip(t, 0, 1)``, brake ``clip(-t, 0, 1)`` (a kink at t = 0).
    ``smooth=True`` (and the smooth gear choice): throttle ``r(t)``, brake ``r(-t)`` with
    ``r(x) = x smoothstep(x / w)`` (:func:`diffveh.model.powertrain.pedal_ramp`), C1, exact for
    ``|t| >= w``, and never throttle and brake at once. The width ``w =`` :data:`PEDAL_BLEND`
    ``= 0.04`` of the pedal travel is sized by the actuators, not by numerics: a brake pedal
    has a few mm of free travel before the master cylinder pushes the pads onto the discs
    (typically 3-6 mm of 100-150 mm), and the first few per cent of throttle travel open the
    throttle progressively (cable slack, the drive-by-wire pedal's dead zone), so between
    lifting off the throttle and the brake biting there are ~5 mm (~4 %) of travel where the
    torque builds up gradually. With the driver's law ``t = tanh(0.2 e_u^3)`` the band is
    ``|e_u| < (0.04 / 0.2)^(1/3) = 0.58 m/s`` of speed error.

    Returns:
        ``(drive_torque, brake_torque)``, each (4,) [N m].

    Example:
        >>> import jax.numpy as jnp
        >>> from diffveh.io.presets import default_car
        >>> drive, brake = pedal_torques(default_car(), -0.5, jnp.full(4, 50.0), 17.2)
    """
    if smooth:
        throttle = powertrain.pedal_ramp(pedal, PEDAL_BLEND)
        brake = powertrain.pedal_ramp(-pedal, PEDAL_BLEND)
    else:
        throttle = jnp.clip(pedal, 0.0, 1.0)
        brake = jnp.clip(-pedal, 0.0, 1.0)
    drive = powertrain.drive_torques(
        params.powertrain,
        params.wheels.wheel_radius,
        throttle,
        omega_wheels,
        speed_mps,
        smooth=smooth,
        gear=gear,
    )
    return drive, brakes_mod.brake_torques(params.brakes, brake)


def controls_from_pedals(
    params: VehicleParams, state: VehicleState, steer, pedal, smooth: bool = False
) -> Controls:
    """Controls from a steer angle and one pedal signal t in [-1, 1] (throttle > 0 > brake).

    Uses :func:`pedal_torques` with the gear chosen by the speed ``u``.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> p = default_car()
        >>> c = controls_from_pedals(p, static_state(p, 20.0), 0.0, 0.3)
    """
    drive, brake = pedal_torques(params, pedal, state.omega, state.u, smooth=smooth)
    return Controls(steer=jnp.asarray(steer, dtype=float), drive_torque=drive, brake_torque=brake)


def full_pedal_forces(params: VehicleParams, state: VehicleState, smooth: bool = False):
    """``(drive, brake)`` [N]: the wheel force of full throttle in the gear chosen by speed
    (at the current wheel speeds, :func:`pedal_torques`' gear choice) and of full brake, both
    as torque over the wheel radius (what a driver's pedal can ask for).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> p = default_car()
        >>> drive, brake = full_pedal_forces(p, static_state(p, 20.0))
    """
    pt, radius = params.powertrain, params.wheels.wheel_radius
    per_gear = powertrain.wheel_torque_per_gear(pt, state.omega)
    if smooth:
        torque = jnp.sum(powertrain.smooth_gear_weights(pt, radius, state.u) * per_gear)
    else:
        torque = per_gear[powertrain.select_gear(pt, radius, state.u)]
    return torque / radius, params.brakes.brake_torque_max / radius


def select_gear(params: VehicleParams, speed_mps):
    """0-based gear index the speed-based gear choice uses (:func:`powertrain.select_gear`)."""
    return powertrain.select_gear(params.powertrain, params.wheels.wheel_radius, speed_mps)


# --------------------------------------------------------------------------------------------
# Roll stiffness and handling balance
# --------------------------------------------------------------------------------------------


def wheelbase(params: VehicleParams):
    """Wheelbase L = a + b [m]."""
    return params.a + params.b


def roll_stiffness(params: VehicleParams):
    """Axle roll stiffnesses ``K_phi = k t^2/2 + K_arb`` [N m/rad] as ``(front, rear)``."""
    return suspension.axle_roll_stiffness(params.suspension)


def roll_front_share(params: VehicleParams):
    """Front share of the total roll stiffness, ``K_f / (K_f + K_r)`` [-]."""
    kf, kr = roll_stiffness(params)
    return kf / (kf + kr)


def roll_axis_height(params: VehicleParams):
    """Roll-axis height at the mass centre, ``h_r = (h_rf b + h_rr a) / L`` [m] (thesis 2.22)."""
    return suspension.roll_axis_height(params.suspension, params.a, params.b)


def roll_gradient(params: VehicleParams):
    """Steady roll angle per lateral acceleration of this model [rad per m/s^2].

    ``m (h_cg - h_r) / (K_f + K_r)`` (roll moment of the lateral tyre forces about the roll
    axis over the total roll stiffness; the overturning moment of the displaced mass centre is
    neglected, see :func:`overturning_ratio`).
    """
    return suspension.roll_gradient(params.suspension, params.mass, params.a, params.b, params.h_cg)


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
    sf, sr = suspension.spring_roll_stiffness(params.suspension)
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
        >>> from diffveh.io.presets import default_car
        >>> p = with_roll_front_share(default_car(), 0.7)
        >>> round(float(roll_front_share(p)), 6)
        0.7
    """
    kf, kr = roll_stiffness(params)
    total = kf + kr
    sf, sr = suspension.spring_roll_stiffness(params.suspension)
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
    return replace_fields(
        params, k_arb_front=share * total - sf, k_arb_rear=(1.0 - share) * total - sr
    )


def weight_front_share(params: VehicleParams):
    """Static front axle load share ``b / L`` [-] (thesis 2.23)."""
    return params.b / wheelbase(params)


#: Documented range of :func:`with_weight_front_share` [-] (front-heavy 0.65 to rear-engined
#: 0.35 covers road cars from front-drive saloons to rear-engined sports cars).
WEIGHT_SHARE_RANGE = (0.35, 0.65)


def with_weight_front_share(params: VehicleParams, share) -> VehicleParams:
    """Move the mass centre along the car so that the front axle carries ``share`` of the
    weight, at fixed wheelbase and fixed yaw inertia (a balance lever: ballast or component
    placement; Milliken & Milliken 1995, ch. 5: the static weight distribution sets the
    tyres' share of the understeer gradient).

    Differentiable in ``share``; a concrete value must lie in :data:`WEIGHT_SHARE_RANGE`.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> p = with_weight_front_share(default_car(), 0.5)
        >>> round(float(p.a / (p.a + p.b)), 6)
        0.5
    """
    if not isinstance(share, jax.core.Tracer):
        s = float(share)
        lo, hi = WEIGHT_SHARE_RANGE
        if not (math.isfinite(s) and lo <= s <= hi):
            raise ValueError(f"weight front share: expected a number in [{lo}, {hi}], got {s}")
    length = wheelbase(params)
    return dataclasses.replace(params, a=(1.0 - share) * length, b=share * length)
