"""The 10-DOF vehicle model (thesis chapter 2) as pure JAX functions: its parameters, state,
inputs and outputs, and the right-hand side :func:`evaluate` / :func:`derivatives`.

Six body degrees of freedom (x, y, z; roll phi, pitch theta, yaw psi) and four wheel spins.
ISO 8855 axes (x forward, y left, z up), positive steer turns left, wheel order FL, FR, RL, RR.
The equations, each with its thesis number, are derived in docs/physics.md section 3:

* translation (2.8-2.10) in the yaw-aligned horizontal frame, which turns at ``psi_dot``;
* rotation (2.11-2.13, diagonal inertia) with the roll-centre model's moments (2.17-2.19 in
  ISO signs): lateral tyre forces act at the roll centres, longitudinal ones at the ground;
* Euler kinematics roll-pitch-yaw (2.54/2.55);
* suspension, normal loads and the jacking fixed point (2.22-2.27;
  :mod:`diffveh.model.suspension`, docs/physics.md section 4);
* tyres (2.52/2.53): contact-point velocities rotated into each wheel's frame by its
  road-wheel angle (:mod:`diffveh.model.steering`), relaxed slips (:mod:`diffveh.model.wheel`,
  docs/physics.md section 3b), combined-slip forces (:mod:`diffveh.model.tire`) rotated back;
  right-hand tyres are the mirror images of the left-hand ones;
* wheel spin (2.29) and the resistances (:mod:`diffveh.model.resistance`).

The named simplifications (the neglected overturning moment,
:func:`diffveh.model.balance.overturning_ratio`; no anti-dive / anti-squat, no unsprung
masses, no aligning moment, parallel steer, no camber; the standstill fade of the tyres'
horizontal shifts below ``VehicleConfig.shift_fade_mps``) are listed and sized in
docs/physics.md section 3. Why this module is longer than 400 lines: the state, controls and
outputs containers and :func:`evaluate`, which builds and fills them in one pass of the
equations above (~190 lines), belong together; the setup levers, starting states and pedal
mapping live in :mod:`diffveh.model.balance`, :mod:`diffveh.model.equilibrium` and
:mod:`diffveh.model.pedals`.

Example:
    >>> import jax
    >>> from diffveh.io.presets import default_car
    >>> from diffveh.model.equilibrium import static_state
    >>> p = default_car()
    >>> ds = jax.jit(derivatives)(static_state(p, 0.0), Controls.straight(), p)
    >>> bool(abs(ds.w) < 1e-9 and abs(ds.u) < 1e-9)  # a parked car is in equilibrium
    True
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from diffveh.model import resistance, steering, suspension, tire, wheel
from diffveh.model.brakes import BrakeParams
from diffveh.model.powertrain import PowertrainParams
from diffveh.model.resistance import ResistanceParams
from diffveh.model.steering import SteeringParams
from diffveh.model.suspension import GRAVITY_MPS2, SuspensionParams
from diffveh.model.wheel import WheelParams
from diffveh.numerics import fastmath
from diffveh.numerics.fields import Spec, param, spec_of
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
    "derivatives",
    "evaluate",
    "field_names",
    "field_spec",
    "get_field",
    "load_guess",
    "outputs",
    "replace_fields",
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

    mass: float = param("kg", 0.0, 100000.0, "total vehicle mass", lo_open=True)
    i_xx: float = param("kg m^2", 0.0, 1000000.0, "roll moment of inertia", lo_open=True)
    i_yy: float = param("kg m^2", 0.0, 1000000.0, "pitch moment of inertia", lo_open=True)
    i_zz: float = param("kg m^2", 0.0, 1000000.0, "yaw moment of inertia", lo_open=True)
    a: float = param("m", 0.0, 10.0, "mass centre to front axle", lo_open=True)
    b: float = param("m", 0.0, 10.0, "mass centre to rear axle", lo_open=True)
    h_cg: float = param("m", 0.0, 5.0, "mass-centre height", lo_open=True)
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


def field_spec(name: str) -> Spec:
    """The unit and documented range of the flat field ``name`` (:mod:`diffveh.numerics.fields`).

    Example:
        >>> s = field_spec("mass")
        >>> s.unit, s.lo, s.lo_open
        ('kg', 0.0, True)
    """
    if name not in FIELD_OWNER:
        raise KeyError(f"unknown vehicle parameter {name!r}")
    owner = FIELD_OWNER[name]
    spec = spec_of(_SUBSYSTEM_TYPES[owner] if owner else VehicleParams, name)
    if spec is None:
        raise KeyError(f"vehicle parameter {name!r} has no documented range")
    return spec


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
            passes (10: docs/physics.md section 4).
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
            faded out (standstill equilibrium; docs/physics.md section 3).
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
        >>> from diffveh.model.equilibrium import static_state
        >>> ds, out = evaluate(static_state(p, 0.0), Controls.straight(), p)
        >>> round(float(out.fz.sum() / (p.mass * GRAVITY_MPS2)), 9)
        1.0
    """
    m = params.mass
    wh = params.wheels
    geom = suspension.corner_geometry(params.suspension, m, params.a, params.b)
    tp = wheel.axle_tire(wh)

    # Shared trigonometry of the attitude, once per evaluation (docs/performance.md, "One lap").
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
        >>> from diffveh.model.equilibrium import static_state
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
        >>> from diffveh.model.equilibrium import static_state
        >>> fz = outputs(static_state(p, 0.0), Controls.straight(), p).fz
        >>> round(float(fz.sum() / (p.mass * GRAVITY_MPS2)), 9)
        1.0
    """
    return evaluate(state, controls, params, config)[1]
