"""The driver: preview, four lateral laws, human limitations, tanh speed control (docs/driver.md;
docs/physics.md sec. 8).

Preview (thesis sec. 4.3, eq. 4.3): the look-ahead distance is ``l = 5 + 0.5 u`` metres, read
at the fractions ``[0, .1, .2, .3, .4, .6, .8, 1]`` of it (static shapes). The previewed track
curvature is averaged into the target curvature ``kappa_t``; the target speed is the smooth
minimum of the reference speed over the preview points, so the driver starts braking for a
corner before the reference profile does.

Lateral laws (:data:`LAWS`; ``DriverParams.law``, static). ISO 8855 signs: lateral offset
``d`` of the car from the line, left positive; heading error ``dpsi = psi - psi_track``;
forward speed ``u``; yaw rate ``r``. The internal model (:class:`InternalModel`) gives the
believed wheelbase ``L = a + b`` and understeer gradient ``K_us`` [rad per m/s^2] (thesis eq.
3.3 divided by g, with compliance and roll steer,
:func:`diffveh.model.bicycle.understeer_gradient`).

* ``"thesis"``, eq. 3.10 of the thesis: the steady-state feedforward
  ``delta = L/R + K_us a_y`` (3.1, 3.5) with the lateral acceleration replaced by the desired
  offset dynamics ``d'' + 2 xi omega d' + omega^2 d = 0``, ``d' = u tan(dpsi)`` (3.6-3.8), plus
  the curvature feedback (3.9)::

      delta = L kappa_t - K_us (2 xi omega u tan(dpsi) + omega^2 d) + K_p (kappa_t - r / u)

  The thesis measures d and dpsi from the car towards the line (its Fig. 3.2), i.e. minus
  ours, hence the minus sign. The path correction passes through the believed ``K_us``
  alone: a driver's belief about the car scales its correction gain directly, and a car with
  no understeer cannot be corrected at all. There is no ``K_us u^2 kappa_t`` term (the
  thesis replaces ``a_y`` rather than adding to it), so in a steady turn the understeer
  steer comes from a standing offset ``d = a_y / omega^2`` (2.2 m at 7 m/s^2 and 1.8 rad/s):
  the thesis's cars run wide in every corner by design.
* ``"heilmeier"`` (Heilmeier et al. 2019, the thesis's source): a corrective curvature
  ``kappa_c = -(2 xi omega u sin(dpsi) + omega^2 d) / u^2`` added to the target,
  ``kappa_ref = kappa_t + kappa_c``, then feedforward ``(L + K_us u^2) kappa_ref`` and feedback
  ``K_p (kappa_ref - r / u)``. The correction passes through ``L + K_us u^2 + K_p``: the
  believed mass barely changes it.
* ``"crossover"``: Heilmeier's law with ``omega`` and ``K_p`` *designed* by the driver
  from its internal model, its delay and lag at the current speed (:func:`crossover_gains`:
  both loops keep the phase margin ``phase_margin`` and the curvature loop the gain margin
  ``pi / (pi - 2 phase_margin)``, the crossover model of McRuer and Jex 1967), through a
  gain schedule over the speed built once per lap (:func:`with_gain_schedule`); ``xi`` stays
  the driver's and ``omega``, ``kp`` are ceilings. The driver also reads the road
  ``(reaction_delay_s + steer_lag_s) u`` further ahead.
  Experimental: docs/driver.md, "The crossover law", says where it stands.
* ``"eom"``: the Windsor lap simulator's driver (EoM_F463.jl), the ancestor's, for
  cross-checks: ``delta = L kappa_t - 1.1 dpsi - 0.1 d`` through a first-order lag of
  10 1/s, which here is the steering-lag stage with ``steer_lag_s = 0.1`` (its default for
  this law). Its two gains are the ancestor's constants, not tuned.

Every law's output is limited smoothly, ``delta_max tanh(delta / delta_max)``; inside the
limit the Heilmeier and crossover laws (and the others) add the driver's steering noise and,
with ``sideslip_gain`` > 0 (the limit driver), a countersteer once the rear tyres pass their
peak slip angle (:func:`countersteer`).

Noise (docs/driver.md, "Noise"): steering and pedal noise as unit Ornstein-Uhlenbeck
processes of correlation time ``noise_time_s`` drawn from ``noise_seed``
(:func:`noise_sequence`), scaled by ``steer_noise_rad`` and ``pedal_noise``; the human
profiles have 1 / 2 / 3 mrad and 2 / 4 / 6 % of pedal travel.

Human limitations (docs/driver.md, "Human limitations"; :data:`PROFILES`). The steering command
passes through

1. a pure reaction delay ``reaction_delay_s`` (0-0.4 s): a fixed-size buffer of past commands
   (:class:`DriverState`, :func:`history_length`) read with linear interpolation between the
   two nearest steps, so the steer is a differentiable (piecewise-linear) function of the
   delay; a zero delay reads the present command exactly;
2. a first-order neuromuscular lag ``steer_lag_s`` (0-0.3 s), discretised exactly for a
   command held over the step: ``delta_k = c_k + exp(-dt/T)(delta_{k-1} - c_k)``; ``T = 0``
   passes the command through unchanged.

The delay acts on the steering only. Named simplification: the speed law previews the
reference speed (its braking points are anticipated from the preview, not reacted to), and
the crossover-model literature the delays come from (McRuer and Jex 1967) measures
compensatory tracking, the steering task. A delayed pedal would move braking points by
``u tau`` (5 m at 25 m/s and 0.2 s), which a driver who knows the circuit does not do.

Driver skill as the thesis models it is the accuracy of the internal model: per-parameter
multipliers (:class:`ModelMultipliers`) on the true car's mass, a, b, axle cornering
stiffnesses, roll steer and the understeer gradient itself. The internal model is rebuilt from
the car being driven (:func:`internal_model`), so a driver of a changed setup keeps the same
*relative* error. ``skill`` in the API is the mass multiplier (the thesis's driver who believes
a 1234 kg car weighs 1000 kg has skill 0.81).

Longitudinal law (thesis eq. 3.11): ``t = tanh(k_u e_u^3)``, ``e_u = v_target - u``, with
``k_u = 0.2 s^3/m^3``; t > 0 is throttle through the engine map in the current gear, t < 0 brake
through the maximum brake torque and bias (:func:`diffveh.model.pedals.pedal_torques`).

Why this module is longer than 400 lines: the driver is one concept read by one step: its
parameters and named profiles (about 250 lines of documented data) and the laws that read them
(preview, the four lateral laws and the crossover design, the human delay and lag, the two
speed laws with slip control); splitting the laws from the parameters they document would send
a reader to two files for every gain.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from diffveh.driving.track import Track, interpolate, periodic_interp
from diffveh.model import bicycle, suspension, tire, wheel
from diffveh.model.powertrain import smoothstep
from diffveh.numerics import fastmath, lowrank
from diffveh.numerics.fields import param, specs
from diffveh.numerics.safe import safe_atan2, smooth_clip, smooth_max, smooth_min

#: Preview fractions of the look-ahead distance (thesis Fig. 4.6).
PREVIEW_FRACTIONS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0)
#: The lateral laws (module docstring).
LAWS = ("thesis", "heilmeier", "eom", "crossover")
#: The law of :func:`make_driver` when none is named (docs/driver.md says why).
DEFAULT_LAW = "heilmeier"
#: Speed laws: ``"preview"`` (thesis eq. 3.11, ``tanh(k_u e^3)`` on the smooth minimum of the
#: previewed reference speeds) and ``"feedforward"`` (the profile's own acceleration turned
#: into pedal through the car's drive and brake force, plus a proportional speed loop:
#: :func:`feedforward_pedal`).
SPEED_LAWS = ("preview", "feedforward")
DEFAULT_SPEED_LAW = "preview"
#: [rad/rad], [rad/m] the Windsor simulator's heading and offset gains (law ``"eom"``).
EOM_HEADING_GAIN = 1.1
EOM_OFFSET_GAIN = 0.1
#: [s] the Windsor simulator's steering lag (1 / (10 1/s)), the ``"eom"`` law's default.
EOM_STEER_LAG_S = 0.1
#: [rad] heading error at which the thesis law's tan(dpsi) is held (80 deg; the car counts as
#: spun at 90 deg, so the law is exact wherever a lap is still valid).
TAN_HEADING_LIMIT_RAD = math.radians(80.0)
#: [s] longest reaction delay a lap's history buffer holds.
MAX_REACTION_DELAY_S = 0.4
#: [rad] default phase margin of the ``"crossover"`` law's offset loop (45 deg, the textbook
#: robust choice; McRuer and Jex 1967 report human operators' margins of 20-60 deg in
#: compensatory tracking).
DEFAULT_PHASE_MARGIN_RAD = math.radians(45.0)


#: [rad] smoothing of the countersteer's onset at the rear tyres' peak slip angle
#: (:func:`countersteer`; 0.5 deg).
SIDESLIP_SMOOTHING_RAD = math.radians(0.5)
#: [s] shortest noise correlation time: five knots of the noise sequence (:data:`NOISE_KNOT_S`).
MIN_NOISE_TIME_S = 0.05
#: Largest noise seed: a whole number a float32 leaf still holds exactly (2^24).
MAX_NOISE_SEED = float(2**24)
#: [s] spacing of the noise sequence's knots (100 Hz; the steer is linearly interpolated
#: between them: :func:`noise_at`).
NOISE_KNOT_S = 0.01
#: [s] default correlation time of the driver noise (module docstring, "Noise").
DEFAULT_NOISE_TIME_S = 0.1
#: The root key the driver noise is drawn from (``fold_in`` of the seed).
NOISE_ROOT_KEY = 20200

#: Range of every internal-model multiplier.
MULTIPLIER_BOUNDS = (0.25, 4.0)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ModelMultipliers:
    """The driver's belief about the car as multipliers on the true values (1.0 = exact).

    Attributes:
        mass: () [-] on the mass (the thesis's skill multiplier).
        a: () [-] on the CG to front axle distance.
        b: () [-] on the CG to rear axle distance.
        c_front: () [-] on the effective front axle cornering stiffness.
        c_rear: () [-] on the effective rear axle cornering stiffness.
        roll_steer: () [-] on the roll-steer understeer per newton of lateral force.
        understeer_gradient: () [-] on the understeer gradient that results.
    """

    mass: float = param("-", *MULTIPLIER_BOUNDS, "internal-model multiplier", default=1.0)
    a: float = param("-", *MULTIPLIER_BOUNDS, "internal-model multiplier", default=1.0)
    b: float = param("-", *MULTIPLIER_BOUNDS, "internal-model multiplier", default=1.0)
    c_front: float = param("-", *MULTIPLIER_BOUNDS, "internal-model multiplier", default=1.0)
    c_rear: float = param("-", *MULTIPLIER_BOUNDS, "internal-model multiplier", default=1.0)
    roll_steer: float = param("-", *MULTIPLIER_BOUNDS, "internal-model multiplier", default=1.0)
    understeer_gradient: float = param(
        "-", *MULTIPLIER_BOUNDS, "internal-model multiplier", default=1.0
    )


#: The multiplier names (keys of ``multipliers`` dicts and TOML ``[internal_model]`` tables).
MULTIPLIER_KEYS = tuple(f.name for f in dataclasses.fields(ModelMultipliers))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class GainSchedule:
    """The ``"crossover"`` law's gains at the speeds :data:`SCHEDULE_SPEEDS`
    (:func:`gain_schedule`), read by linear interpolation in the speed.

    Attributes:
        omega: (K,) [rad/s] natural frequency of the desired offset decay.
        kp: (K,) [rad m] curvature feedback gain.
    """

    omega: jax.Array
    kp: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class InternalModel:
    """The driver's belief about the car: a linear yaw-plane model (thesis sec. 3.1).

    Attributes:
        mass: () [kg] believed mass.
        a: () [m] believed CG to front axle distance.
        b: () [m] believed CG to rear axle distance.
        c_front: () [N/rad] believed effective front axle cornering stiffness (with
            compliance steer, :func:`diffveh.model.bicycle.axle_cornering_stiffness`).
        c_rear: () [N/rad] believed effective rear axle cornering stiffness.
        roll_steer: () [rad/N] believed roll-steer understeer per newton of lateral force,
            ``(eps_f + eps_r)(h_cg - h_r) / K_phi``; times the believed mass it is
            :func:`diffveh.model.bicycle.roll_steer_gradient`, so a believed mass scales it too.
        understeer_scale: () [-] multiplier on the understeer gradient that results.
        yaw_inertia: () [kg m^2] believed yaw moment of inertia: the true one times the
            believed-mass multiplier (the driver knows the car's radius of gyration).
        relaxation_length: () [m] believed lateral tyre relaxation length (the true one):
            the tyres' side force lags the slip angle by ``sigma / u``.
        rear_peak_slip: () [rad] believed slip angle of the rear tyres' peak side force (the
            true tyres' at the static rear load): where :func:`countersteer` starts.
        schedule: the ``"crossover"`` driver's gains designed from this belief
            (:func:`with_gain_schedule`, once per lap), or None: then the law designs them at
            every call (:func:`crossover_gains`).
    """

    mass: float
    a: float
    b: float
    c_front: float
    c_rear: float
    roll_steer: float
    understeer_scale: float = 1.0
    yaw_inertia: float = 0.0
    relaxation_length: float = 0.0
    rear_peak_slip: float = 0.0
    schedule: GainSchedule | None = None

    def understeer_gradient(self):
        """() [rad per m/s^2] ``K_us,int = (m / L)(b / C_f - a / C_r) + roll steer``, the
        linear model's (:func:`diffveh.model.bicycle.understeer_gradient`), times the scale."""
        return (
            self.tyre_understeer_gradient() + self.mass * self.roll_steer
        ) * self.understeer_scale

    def tyre_understeer_gradient(self):
        """() [rad per m/s^2] the tyres' part ``(m / L)(b / C_f - a / C_r)`` alone (no roll
        steer, no scale): the single-track model's."""
        return self.mass / (self.a + self.b) * (self.b / self.c_front - self.a / self.c_rear)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class DriverParams:
    """Driver gains, human limitations and belief (every leaf a differentiable float).

    Attributes:
        xi: () [-] damping ratio of the desired offset decay.
        omega: () [rad/s] natural frequency of the desired offset decay.
        kp: () [rad m] curvature feedback gain K_p.
        speed_gain: () [s^3/m^3] k_u in ``tanh(k_u e_u^3)``.
        preview_base: () [m] constant part of the look-ahead distance.
        preview_time: () [s] speed-proportional part of the look-ahead distance.
        max_steer: () [rad] road-wheel steering limit (smooth).
        reaction_delay_s: () [s] pure delay of the steering command (0 = none).
        steer_lag_s: () [s] time constant of the first-order steering lag (0 = none).
        aggression: () [-] fraction of the car's g-g-v envelope the driver's reference speed
            uses (:func:`diffveh.driving.speed_profile.envelope_profile`; 1 = the car's limit). Only
            the envelope profile reads it; the fixed-limit profile ignores it.
        speed_kp: () [1/s] feedforward speed law: acceleration asked per m/s of speed error.
        speed_lead_s: () [s] feedforward speed law: the reference is read ``u * speed_lead_s``
            ahead of the car (to cover the delay from pedal to tyre force).
        slip_limit: () [-] feedforward speed law: slip ratio, as a fraction of the tyre's
            peak slip ratio, at which the slip control starts to take pedal away
            (:func:`slip_control`).
        phase_margin: () [rad] ``"crossover"`` law: the phase margin its offset loop keeps
            against the driver's effective delay (:func:`crossover_gains`).
        sideslip_gain: () [rad/rad] countersteer: steer added per rad of rear-axle slip angle
            beyond the rear tyres' peak (:func:`countersteer`; 0 = none).
        steer_noise_rad: () [rad] standard deviation of the driver's steering noise at the
            road wheels (:func:`noise_sequence`; 0 = none).
        pedal_noise: () [-] standard deviation of the pedal noise, in pedal travel, added to
            the speed law's demand before its saturation (0 = none).
        noise_time_s: () [s] correlation time of both noises (first-order, Ornstein-Uhlenbeck).
        noise_seed: () [-] which realisation of the noise: a whole number stored as a float
            (so the driver stays a pytree of floats and a batch can ``vmap`` over seeds).
        multipliers: the :class:`ModelMultipliers` of the driver's internal model.
        law: static; one of :data:`LAWS`.
        speed_law: static; one of :data:`SPEED_LAWS`.
    """

    xi: float = param("-", 0.2, 3.0, "damping ratio of the desired offset decay")
    omega: float = param("rad/s", 0.1, 5.0, "natural frequency of the desired offset decay")
    kp: float = param("rad m", 0.0, 20.0, "curvature feedback gain K_p")
    speed_gain: float = param("s^3/m^3", 0.01, 5.0, "k_u in tanh(k_u e_u^3)")
    preview_base: float = param("m", 0.0, 50.0, "constant part of the look-ahead distance")
    preview_time: float = param("s", 0.0, 3.0, "speed-proportional part of the look-ahead distance")
    max_steer: float
    reaction_delay_s: float = param(
        "s", 0.0, MAX_REACTION_DELAY_S, "pure delay of the steering command"
    )
    steer_lag_s: float = param("s", 0.0, 0.3, "time constant of the steering lag")
    aggression: float = param("-", 0.3, 1.1, "fraction of the car's envelope used")
    speed_kp: float = param("1/s", 0.0, 20.0, "feedforward speed law gain")
    speed_lead_s: float = param("s", 0.0, 1.0, "feedforward speed law lead time")
    slip_limit: float = param("-", 0.3, 3.0, "slip-control onset / peak slip ratio")
    phase_margin: float = param("rad", 0.1, 1.2, "crossover law: phase margin of the offset loop")
    sideslip_gain: float = param(
        "rad/rad", 0.0, 5.0, "countersteer per rad of rear slip angle past the tyres' peak"
    )
    steer_noise_rad: float = param("rad", 0.0, 0.05, "std of the road-wheel steering noise")
    pedal_noise: float = param("-", 0.0, 0.5, "std of the pedal noise")
    noise_time_s: float = param(
        "s", MIN_NOISE_TIME_S, 2.0, "correlation time of the steering and pedal noise"
    )
    noise_seed: float = param("-", 0.0, MAX_NOISE_SEED, "seed of the noise (a whole number)")
    multipliers: ModelMultipliers
    law: str = dataclasses.field(default=DEFAULT_LAW, metadata={"static": True})
    speed_law: str = dataclasses.field(default=DEFAULT_SPEED_LAW, metadata={"static": True})

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"driver law {self.law!r}: expected one of {', '.join(LAWS)}")
        if self.speed_law not in SPEED_LAWS:
            raise ValueError(
                f"driver speed law {self.speed_law!r}: expected one of {', '.join(SPEED_LAWS)}"
            )


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class DriverState:
    """What the driver remembers between steps (carried by the lap loop, not integrated).

    Attributes:
        history: (H,) [rad] past steering commands, newest first, one per step
            (:func:`history_length`).
        steer: () [rad] the steer applied at the last step (the lag's output).
    """

    history: jax.Array
    steer: jax.Array


#: Documented ranges of the driver's scalar leaves, from the fields' specs
#: (:mod:`diffveh.numerics.fields`; input validation and optimiser bounds).
BOUNDS = {name: (s.lo, s.hi) for name, s in specs(DriverParams).items()}

#: Default gains per law, chosen by the sweeps of ``studies/tune_driver.py`` (docs/driver.md).
#: The ``"eom"`` law does not use them (its gains are the ancestor's constants).
DEFAULT_GAINS = {
    "heilmeier": {"xi": 0.8, "omega": 4.0, "kp": 4.0},
    "thesis": {"xi": 1.5, "omega": 5.0, "kp": 0.0},
    "eom": {"xi": 0.8, "omega": 4.0, "kp": 4.0},
    # the ceilings of the designed omega and K_p (crossover_gains): the fields' upper bounds
    "crossover": {"xi": 0.8, "omega": 5.0, "kp": 20.0},
}

#: Named drivers (docs/driver.md gives the sources and the tuning). Each sets some of:
#: ``law``, ``reaction_delay_s``, ``steer_lag_s``, ``multipliers``, and ``gains`` per law (a
#: human with a delay adapts the loop gain, as the crossover model says, McRuer and Jex 1967;
#: a law without an entry keeps :data:`DEFAULT_GAINS`).
PROFILES = {
    "machine": {"reaction_delay_s": 0.0, "steer_lag_s": 0.0},
    "limit": {
        "reaction_delay_s": 0.0,
        "steer_lag_s": 0.0,
        "speed_law": "feedforward",
        "sideslip_gain": 4.0,
    },
    "expert": {
        "steer_noise_rad": 0.001,
        "pedal_noise": 0.02,
        "reaction_delay_s": 0.10,
        "steer_lag_s": 0.05,
        "aggression": 0.95,
        "gains": {"heilmeier": {"xi": 0.6, "omega": 3.0, "kp": 2.0}},
    },
    "average": {
        "steer_noise_rad": 0.002,
        "pedal_noise": 0.04,
        "reaction_delay_s": 0.20,
        "steer_lag_s": 0.10,
        "aggression": 0.85,
        "multipliers": {"mass": 1.25},
        "gains": {"heilmeier": {"xi": 0.8, "omega": 1.0, "kp": 1.0}},
    },
    "novice": {
        "steer_noise_rad": 0.003,
        "pedal_noise": 0.06,
        "reaction_delay_s": 0.30,
        "steer_lag_s": 0.15,
        "aggression": 0.75,
        "multipliers": {"mass": 1.5},
        "gains": {"heilmeier": {"xi": 0.8, "omega": 1.0, "kp": 2.0}},
    },
    "thesis-1.0": {"law": "thesis", "multipliers": {"mass": 1.0}},
    "thesis-1.25": {"law": "thesis", "multipliers": {"mass": 1.25}},
    "thesis-1.5": {"law": "thesis", "multipliers": {"mass": 1.5}},
}
#: The human profiles of the setup-versus-driver study, most to least skilled.
HUMAN_PROFILES = ("machine", "expert", "average", "novice")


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


def multipliers_of(multipliers: dict | None = None) -> ModelMultipliers:
    """:class:`ModelMultipliers` from a ``{key: value}`` dict (missing keys 1.0);
    ``ValueError`` naming an unknown key."""
    mult = dict(multipliers or {})
    unknown = set(mult) - set(MULTIPLIER_KEYS)
    if unknown:
        raise ValueError(
            f"internal model multipliers: unknown key(s) {sorted(unknown)}; expected "
            + ", ".join(MULTIPLIER_KEYS)
        )
    return ModelMultipliers(**mult)


def internal_model(vehicle, multipliers=1.0) -> InternalModel:
    """The driver's internal model of ``vehicle`` (traceable).

    Args:
        vehicle: the true :class:`diffveh.model.vehicle.VehicleParams`.
        multipliers: a :class:`ModelMultipliers`, a ``{key: value}`` dict, or a number (the
            mass multiplier alone: 1.0 = perfect knowledge; the thesis uses 1.25 and 1.5).

    Returns:
        The :class:`InternalModel`.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> im = internal_model(default_car(), {"mass": 1.25})
        >>> round(float(im.mass), 1)  # believes the 1093.3 kg car is 25 % heavier
        1366.6
    """
    if isinstance(multipliers, dict):
        multipliers = multipliers_of(multipliers)
    elif not isinstance(multipliers, ModelMultipliers):
        multipliers = ModelMultipliers(mass=multipliers)
    m = multipliers
    cf, cr = bicycle.axle_cornering_stiffness(vehicle)
    # the rear tyres' peak slip angle at their static load (mean of the two rear wheels)
    static = suspension.static_corner_loads(vehicle.mass, vehicle.a, vehicle.b)
    rear_peak = jnp.mean(tire.peak_slip_angle(wheel.axle_tire(vehicle.wheels), static)[2:])
    return InternalModel(
        mass=vehicle.mass * m.mass,
        a=vehicle.a * m.a,
        b=vehicle.b * m.b,
        c_front=cf * m.c_front,
        c_rear=cr * m.c_rear,
        roll_steer=bicycle.roll_steer_gradient(vehicle) / vehicle.mass * m.roll_steer,
        understeer_scale=m.understeer_gradient,
        yaw_inertia=vehicle.i_zz * m.mass,
        relaxation_length=vehicle.wheels.relaxation_length_lateral,
        rear_peak_slip=rear_peak,
    )


def profile_settings(name: str) -> dict:
    """A copy of the settings of profile ``name`` (``ValueError`` naming the known ones)."""
    if name not in PROFILES:
        raise ValueError(f"driver profile {name!r}: expected one of {', '.join(PROFILES)}")
    out = dict(PROFILES[name])
    out["multipliers"] = dict(out.get("multipliers", {}))
    out["gains"] = {k: dict(v) for k, v in out.get("gains", {}).items()}
    return out


def make_driver(
    vehicle,
    skill=None,
    multipliers: dict | None = None,
    *,
    law: str | None = None,
    profile: str | None = None,
    speed_law: str | None = None,
    **gains,
) -> DriverParams:
    """A driver for ``vehicle``: law defaults, then the profile, then the arguments.

    Args:
        vehicle: the car (its steering limit is the driver's).
        skill: the mass multiplier of the internal model (default: the profile's, else 1.0).
        multipliers: other internal-model multipliers (:data:`MULTIPLIER_KEYS`).
        law: one of :data:`LAWS` (default: the profile's, else :data:`DEFAULT_LAW`).
        profile: one of :data:`PROFILES`.
        speed_law: one of :data:`SPEED_LAWS` (default: the profile's, else
            :data:`DEFAULT_SPEED_LAW`).
        **gains: any scalar leaf of :class:`DriverParams` (``xi``, ``reaction_delay_s``, ...).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> drv = make_driver(default_car(), profile="novice", law="thesis")
        >>> drv.law, float(drv.reaction_delay_s), float(drv.multipliers.mass)
        ('thesis', 0.3, 1.5)
        >>> drv = make_driver(default_car(), skill=1.5, kp=3.0)
        >>> float(drv.multipliers.mass), float(drv.kp)
        (1.5, 3.0)
    """
    prof = profile_settings(profile) if profile is not None else {"multipliers": {}, "gains": {}}
    profile_law = prof.pop("law", DEFAULT_LAW)
    profile_speed_law = prof.pop("speed_law", DEFAULT_SPEED_LAW)
    speed_law = profile_speed_law if speed_law is None else speed_law
    if speed_law not in SPEED_LAWS:
        raise ValueError(f"driver speed law {speed_law!r}: expected one of {', '.join(SPEED_LAWS)}")
    law = profile_law if law is None else law
    if law not in LAWS:
        raise ValueError(f"driver law {law!r}: expected one of {', '.join(LAWS)}")
    values = {
        **DEFAULT_GAINS[law],
        "speed_gain": 0.2,
        "preview_base": 5.0,
        "preview_time": 0.5,
        "max_steer": vehicle.steering.max_steer,
        "reaction_delay_s": 0.0,
        "steer_lag_s": EOM_STEER_LAG_S if law == "eom" else 0.0,
        "aggression": 1.0,
        "speed_kp": 2.0,
        "speed_lead_s": 0.0,
        "slip_limit": 0.9,
        "phase_margin": DEFAULT_PHASE_MARGIN_RAD,
        "sideslip_gain": 0.0,
        "steer_noise_rad": 0.0,
        "pedal_noise": 0.0,
        "noise_time_s": DEFAULT_NOISE_TIME_S,
        "noise_seed": 0.0,
    }
    unknown = set(gains) - set(values)
    if unknown:
        raise ValueError(f"driver: unknown setting(s) {sorted(unknown)}; expected {sorted(values)}")
    mult = prof.pop("multipliers")
    values.update(prof.pop("gains").get(law, {}))
    values.update(prof)
    values.update(gains)
    if skill is not None:
        mult["mass"] = skill
    mult.update(multipliers or {})
    return DriverParams(multipliers=multipliers_of(mult), law=law, speed_law=speed_law, **values)


def validate(driver: DriverParams, where: str = "driver") -> DriverParams:
    """Check concrete values against :data:`BOUNDS` and :data:`MULTIPLIER_BOUNDS`;
    ``ValueError`` naming the setting."""
    for name, (lo, hi) in BOUNDS.items():
        val = float(getattr(driver, name))
        if not (lo <= val <= hi):
            raise ValueError(f"{where}: {name} = {val} is outside its range [{lo}, {hi}]")
    seed = float(driver.noise_seed)
    if seed != math.floor(seed):
        raise ValueError(f"{where}: noise_seed = {seed} is not a whole number")
    lo, hi = MULTIPLIER_BOUNDS
    for name in MULTIPLIER_KEYS:
        val = float(getattr(driver.multipliers, name))
        if not (lo <= val <= hi):
            raise ValueError(
                f"{where}: internal-model multiplier {name} = {val} is outside its range "
                f"[{lo}, {hi}]"
            )
    return driver


def _safe_speed(u):
    """Forward speed bounded smoothly below by ~1 m/s for the divisions by u."""
    return smooth_max(u, 1.0, 0.5)


def preview_distance(driver: DriverParams, u):
    """() [m] look-ahead distance ``preview_base + preview_time * u`` (thesis eq. 4.3).

    The ``"crossover"`` driver knows its own delay and lag and reads the road that much
    further ahead, ``preview_base + (preview_time + reaction_delay_s + steer_lag_s) u``, so
    that its delayed feed-forward arrives when the curvature does (predictive compensation).
    """
    lead = driver.reaction_delay_s + driver.steer_lag_s if driver.law == "crossover" else 0.0
    return driver.preview_base + (driver.preview_time + lead) * smooth_max(u, 0.0, 0.1)


def _design_speed(u):
    """Forward speed bounded smoothly below by 1 m/s for the design's divisions by u (within
    2e-5 m/s of ``u`` above 3 m/s)."""
    return smooth_max(u, 1.0, 0.05)


def _single_track(model: InternalModel, u):
    """Coefficients ``(n1, n2, d1, d2, t_r)`` of the believed car's normalised responses at
    speed ``u``: ``a_y / (G_a delta) = (1 + n1 s + n2 s^2) / (1 + d1 s + d2 s^2)`` and
    ``r / (G_r delta) = (1 + t_r s) / (1 + d1 s + d2 s^2)`` (:func:`vehicle_delay` gives
    the model)."""
    us = _design_speed(u)
    m, a, b, iz = model.mass, model.a, model.b, model.yaw_inertia
    cf, cr = model.c_front, model.c_rear
    wheelbase = a + b
    neutral = cf * cr * wheelbase**2 / us**2
    delta0 = neutral * smooth_max(1.0 - m * (a * cf - b * cr) / neutral, 0.05, 0.01)
    d1 = (m * (a * a * cf + b * b * cr) + iz * (cf + cr)) / (us * delta0)
    t_r = m * a * us / (wheelbase * cr)
    return b / us, iz / (wheelbase * cr), d1, m * iz / delta0, t_r


def vehicle_delay(model: InternalModel, u):
    """() [s] low-frequency delay of the believed car's lateral response to steer.

    The linear single-track model of the internal model (lateral velocity and yaw rate at
    constant forward speed ``u``; docs/driver.md, "The crossover law") has

        a_y / delta = G_a (1 + (b/u) s + I_z s^2 / (L C_r)) / (1 + d_1 s + d_2 s^2),
        r / delta = G_r (1 + m a u s / (L C_r)) / (1 + d_1 s + d_2 s^2),
        d_1 = (m E + I_z C) / (u Delta_0),  d_2 = m I_z / Delta_0,
        C = C_f + C_r,  E = a^2 C_f + b^2 C_r,  Delta_0 = C_f C_r L^2 / u^2 - m (a C_f - b C_r),

    whose lateral phase at low frequency is ``-w (d_1 - b/u)``: the delay ``d_1 - b/u``. At
    low speed it is negative (the kinematic response leads the steer); it is bounded below
    smoothly by 0. A believed car beyond its critical speed (``Delta_0 <= 0``) is held at
    5 % of its neutral ``Delta_0``.
    """
    n1, _, d1, _, _ = _single_track(model, u)
    return smooth_max(d1 - n1, 0.0, 1e-3)


#: Bisection steps of each loop of the crossover design (log w in [-3, 5]: 0.05-150 rad/s,
#: to 2e-11 relative), then one Newton step for the derivatives (:func:`_root_log`).
CROSSOVER_BISECTION_STEPS = 40
#: [m/s] speeds of the crossover law's gain schedule (:func:`gain_schedule`; 2 m/s apart).
SCHEDULE_SPEEDS = tuple(1.0 + 2.0 * k for k in range(46))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CrossoverDesign:
    """The ``"crossover"`` law's gains at one speed (:func:`crossover_gains`).

    Attributes:
        omega_c: () [rad/s] crossover frequency of the offset loop.
        omega: () [rad/s] natural frequency of the desired offset decay.
        kp: () [rad m] curvature feedback gain.
        omega_i: () [rad/s] crossover frequency of the curvature (yaw-rate) loop.
        tau_e: () [s] the lumped effective delay: reaction delay + steering lag + tyre lag
            + :func:`vehicle_delay`.
    """

    omega_c: jax.Array
    omega: jax.Array
    kp: jax.Array
    omega_i: jax.Array
    tau_e: jax.Array


def _root_log(f, params):
    """The first crossing of ``f(log w, params)`` from positive to negative in log w in
    [-3, 5] (bisection, :data:`CROSSOVER_BISECTION_STEPS`), or 5 where ``f`` stays positive.

    The bisection runs on ``stop_gradient(params)``: it is a constant for the derivatives
    (and is not differentiated); one Newton step from it, ``x - f(x) / f'(x)``, gives the
    root's derivatives w.r.t. ``params`` (the implicit-function theorem) and moves its value
    by ~1e-11.
    """
    lo, hi = -3.0, 5.0
    fixed = jax.lax.stop_gradient(params)

    def halve(_, bracket):
        a, b = bracket
        mid = 0.5 * (a + b)
        pos = f(mid, fixed) > 0.0
        return jnp.where(pos, mid, a), jnp.where(pos, b, mid)

    zero = jnp.zeros_like(f(jnp.asarray(lo), fixed))
    a, b = jax.lax.fori_loop(0, CROSSOVER_BISECTION_STEPS, halve, (zero + lo, zero + hi))
    x = 0.5 * (a + b)
    y, slope = jax.jvp(lambda x_: f(x_, params), (x,), (jnp.ones_like(x),))
    no_root = f(jnp.asarray(hi), fixed) > 0.0
    safe_slope = jnp.where(no_root, -1.0, smooth_min(slope, -1e-6, 1e-7))
    return jnp.where(no_root, hi, x - jnp.where(no_root, 0.0, y) / safe_slope)


def crossover_gains(driver: DriverParams, model: InternalModel, u) -> CrossoverDesign:
    """The ``"crossover"`` law's design at speed ``u``: both loops keep the crossover
    model's margins.

    Plant (the driver's internal model, :func:`vehicle_delay`): the steer reaches the car
    through ``A(s) = exp(-tau s) / ((1 + T s)(1 + T_s s))`` (reaction delay ``tau``,
    steering lag ``T``, tyre lag ``T_s = sigma / u``), the car answers with ``a_y`` and
    ``r`` as the linear single-track model says.

    1. **Curvature loop** (the ``K_p (kappa_ref - r / u)`` term, the driver's feel for the
       yaw rate): ``L_i = K_p A G_r / u``. ``K_p`` is the smaller (smoothly) of the gain
       that crosses over with the phase margin (``|L_i| = 1`` where ``arg(A G_r) = -pi +
       phase_margin``, at ``omega_i``) and the gain that keeps the gain margin ``pi / (pi -
       2 phase_margin)`` (2 at 45 deg: the crossover model's own, whose ``omega_c exp(-tau_e
       s) / s`` crosses -pi at ``pi / (2 tau_e)``) where ``arg(A G_r) = -pi``, held smoothly
       below ``driver.kp`` (the ceiling). With the phase margin alone the loop's gain margin
       was 1.2-1.6 (the yaw response's lag and lead make its phase fall steeply past the
       crossover): a believed mass or a tyre near its peak that raises the yaw gain by 20 %
       made it oscillate, and the average driver spun on 4 of 7 setups of the thesis course.
    2. **Offset loop** (the desired decay ``d'' + 2 xi omega d' + omega^2 d = 0``):
       ``L_o = (omega^2 + 2 xi omega s) / s^2 * H`` with ``H = kappa_car / kappa_ref`` the
       closed curvature loop, ``H = A (G_a / u^2)(L_b + K_p) / (1 + L_i)`` (``L_b = L +
       K_us u^2`` the feed-forward's believed steer per curvature). For the damping ratio
       ``xi`` and a crossover ``omega_c``, ``|L_o| = 1`` gives ``omega^2 = omega_c^2
       (sqrt(4 xi^4 + 1 / |H|^2) - 2 xi^2)``; the crossover model (McRuer and Jex 1967:
       the human adapts its gain to its delay, keeping a phase margin) fixes ``omega_c`` by
       ``atan(2 xi omega_c / omega) + arg H(j omega_c) = phase_margin``. ``omega`` is held
       smoothly below ``driver.omega`` (the ceiling).

    Both conditions are solved in ``log w`` (:func:`_root_log`). So the gains follow the
    believed car, the speed and the driver's own delay and lag: a new car needs no new gains.
    """
    xi, tau, lag, pm = driver.xi, driver.reaction_delay_s, driver.steer_lag_s, driver.phase_margin
    us = _design_speed(u)
    n1, n2, d1, d2, t_r = _single_track(model, us)
    t_s = model.relaxation_length / us
    wheelbase = model.a + model.b
    lb = wheelbase + model.understeer_gradient() * us * us
    # steady-state gain of the single-track model (no roll steer): a_y / (u^2 delta) =
    # r / (u delta) = 1 / (L + K u^2), K its tyres' understeer gradient
    gain = 1.0 / (wheelbase + model.tyre_understeer_gradient() * us * us)
    p = dict(xi=xi, tau=tau, lag=lag, pm=pm, n1=n1, n2=n2, d1=d1, d2=d2, t_r=t_r, t_s=t_s)
    p.update(lb=lb, gain=gain)
    tau_e = tau + lag + t_s + vehicle_delay(model, us)
    omega_i = jnp.exp(_root_log(_inner_margin, p))
    # the gain margin the crossover model has at this phase margin: its open loop
    # omega_c exp(-tau_e s) / s crosses -pi at pi / (2 tau_e), so GM = pi / (pi - 2 pm)
    omega_180 = jnp.exp(_root_log(_inner_phase, p))
    gain_margin = jnp.pi / (jnp.pi - 2.0 * pm)
    kp_pm = 1.0 / _inner(omega_i, p)[0]
    kp_gm = 1.0 / (gain_margin * _inner(omega_180, p)[0])
    p["kp"] = smooth_min(smooth_min(kp_pm, kp_gm, 0.05), driver.kp, 0.05)
    omega_c = jnp.exp(_root_log(_outer_margin, p))
    omega = smooth_min(_omega_of(omega_c, p), driver.omega, 0.05)
    return CrossoverDesign(omega_c=omega_c, omega=omega, kp=p["kp"], omega_i=omega_i, tau_e=tau_e)


# The crossover design's frequency responses at s = jw, as (magnitude, phase), of the
# parameters ``p`` of crossover_gains.
def _den(w, p):  # 1 + d1 s + d2 s^2
    re, im = 1.0 - p["d2"] * w * w, p["d1"] * w
    return jnp.hypot(re, im), safe_atan2(im, re)


def _actuation(w, p):  # A(s): delay, steering lag, tyre lag
    mag = 1.0 / jnp.sqrt((1.0 + (w * p["lag"]) ** 2) * (1.0 + (w * p["t_s"]) ** 2))
    return mag, -w * p["tau"] - jnp.arctan(w * p["lag"]) - jnp.arctan(w * p["t_s"])


def _inner(w, p):  # A G_r / u: the curvature loop per unit K_p
    dm, dp = _den(w, p)
    am, ap = _actuation(w, p)
    return am * p["gain"] * jnp.hypot(1.0, p["t_r"] * w) / dm, ap + jnp.arctan(p["t_r"] * w) - dp


def _inner_margin(x, p):  # phase above -pi + margin of the curvature loop at w = exp(x)
    return _inner(jnp.exp(x), p)[1] + jnp.pi - p["pm"]


def _inner_phase(x, p):  # phase above -pi of the curvature loop at w = exp(x)
    return _inner(jnp.exp(x), p)[1] + jnp.pi


def _closed(w, p):  # H = kappa_car / kappa_ref through the closed curvature loop
    im_, ip = _inner(w, p)
    li_re, li_im = p["kp"] * im_ * jnp.cos(ip), p["kp"] * im_ * jnp.sin(ip)
    dm, dp = _den(w, p)
    am, ap = _actuation(w, p)
    n_re, n_im = 1.0 - p["n2"] * w * w, p["n1"] * w
    mag = am * p["gain"] * jnp.hypot(n_re, n_im) / dm * (p["lb"] + p["kp"])
    mag = mag / jnp.hypot(1.0 + li_re, li_im)
    return mag, ap + safe_atan2(n_im, n_re) - dp - safe_atan2(li_im, 1.0 + li_re)


def _omega_of(w, p):  # the omega that puts |L_o(j w)| = 1
    hm, xi = _closed(w, p)[0], p["xi"]
    return w * jnp.sqrt(jnp.sqrt(4.0 * xi**4 + 1.0 / (hm * hm)) - 2.0 * xi * xi)


def _outer_margin(x, p):  # phase above -pi + margin of the offset loop at w = exp(x)
    w = jnp.exp(x)
    return jnp.arctan(2.0 * p["xi"] * w / _omega_of(w, p)) + _closed(w, p)[1] - p["pm"]


def gain_schedule(driver: DriverParams, model: InternalModel) -> GainSchedule:
    """:func:`crossover_gains` at every speed of :data:`SCHEDULE_SPEEDS` (one batch)."""
    speeds = jnp.asarray(SCHEDULE_SPEEDS, dtype=jnp.result_type(model.mass))
    design = jax.vmap(lambda u: crossover_gains(driver, model, u))(speeds)
    return GainSchedule(omega=design.omega, kp=design.kp)


def with_gain_schedule(driver: DriverParams, model: InternalModel) -> InternalModel:
    """``model`` with the ``"crossover"`` driver's :class:`GainSchedule` attached (other
    laws: unchanged). The lap calls it once at its start; the design then costs an
    interpolation per step instead of two root searches."""
    if driver.law != "crossover":
        return model
    return dataclasses.replace(model, schedule=gain_schedule(driver, model))


def scheduled_gains(driver: DriverParams, model: InternalModel, u):
    """``(omega, kp)`` of the ``"crossover"`` law at speed ``u``: from the model's schedule
    (linear in the speed, held at its ends) or, without one, designed at ``u``."""
    if model.schedule is None:
        design = crossover_gains(driver, model, u)
        return design.omega, design.kp
    speeds = jnp.asarray(SCHEDULE_SPEEDS, dtype=jnp.result_type(model.schedule.omega))
    return (
        jnp.interp(u, speeds, model.schedule.omega),
        jnp.interp(u, speeds, model.schedule.kp),
    )


def lateral_control(
    driver: DriverParams,
    model: InternalModel,
    d,
    dpsi,
    u,
    r,
    kappa_target,
    noise=0.0,
    *,
    lateral_velocity=None,
):
    """Road-wheel steer command [rad] of the driver's law (module docstring), before the
    human delay and lag.

    Args:
        driver: gains and law.
        model: the driver's :class:`InternalModel` of the car (:func:`internal_model`).
        d: [m] lateral offset from the reference line, left positive.
        dpsi: [rad] heading error psi - psi_track.
        u: [m/s] forward speed.
        r: [rad/s] yaw rate.
        kappa_target: [1/m] previewed target curvature.
        noise: [rad] the driver's steering noise, added to the law's command before the
            steering limit (so a noisy driver still cannot steer beyond the lock) and so
            before the delay (a delayed stationary noise is the same noise).
        lateral_velocity: [m/s] the car's lateral velocity, for the countersteer
            (:func:`countersteer`, ``sideslip_gain``); None: no countersteer term.

    Returns:
        steer [rad], smoothly limited to ``max_steer``.
    """
    us = _safe_speed(u)
    wheelbase = model.a + model.b  # the wheelbase the driver believes in
    k_us = model.understeer_gradient()
    if driver.law == "thesis":
        # thesis eq. 3.10 in ISO signs (its d and dpsi point from the car to the line)
        tan_h = jnp.tan(jnp.clip(dpsi, -TAN_HEADING_LIMIT_RAD, TAN_HEADING_LIMIT_RAD))
        correction = 2.0 * driver.xi * driver.omega * us * tan_h + driver.omega**2 * d
        delta = wheelbase * kappa_target - k_us * correction + driver.kp * (kappa_target - r / us)
    elif driver.law in ("heilmeier", "crossover"):
        # the crossover law is Heilmeier's with omega and K_p designed from the internal model
        if driver.law == "crossover":
            omega, kp = scheduled_gains(driver, model, u)
        else:
            omega, kp = driver.omega, driver.kp
        damping = 2.0 * driver.xi * omega * us * fastmath.sin(dpsi)
        kappa_c = -(damping + omega**2 * d) / us**2
        kappa_ref = kappa_target + kappa_c
        delta = (wheelbase + k_us * us**2) * kappa_ref + kp * (kappa_ref - r / us)
    else:  # "eom": the Windsor simulator's law; its lag is the steering-lag stage
        delta = wheelbase * kappa_target - EOM_HEADING_GAIN * dpsi - EOM_OFFSET_GAIN * d
    if lateral_velocity is not None:
        delta = delta + countersteer(driver, model, u, lateral_velocity, r)
    return driver.max_steer * jnp.tanh((delta + noise) / driver.max_steer)


def countersteer(driver: DriverParams, model: InternalModel, u, v, r):
    """[rad] Steer against a sliding rear axle: ``sideslip_gain (g(alpha_r - alpha_p) -
    g(-alpha_r - alpha_p))``.

    ``alpha_r = atan2(v - b r, u)`` is the rear axle's slip angle (ISO, with the believed
    ``b``) and ``alpha_p`` the slip angle of the rear tyres' peak side force
    (``InternalModel.rear_peak_slip``); ``g(x) = eps softplus(x / eps)``, ``eps`` =
    :data:`SIDESLIP_SMOOTHING_RAD`, is ~0 until the rear passes its peak. Past the peak the
    rear's side force falls as its slip grows, and the car spins unless the front wheels are
    turned towards the slide: in a left turn the rear slides out to the right, ``alpha_r <
    -alpha_p``, and the term steers right. Through ``-b r / u`` it also steers against the
    yaw rate (stabilising), through ``v / u`` with the slide. An understeering car (the front
    saturated, the rear below its peak) gets nothing: the front cannot be helped by more
    steer. Heilmeier's yaw feedback ``K_p (kappa_ref - r / u)`` countersteers too, but only
    once the yaw rate has built up, and with a gain tuned for tracking.
    """
    us = _safe_speed(u)
    alpha_r = safe_atan2(v - model.b * r, us)
    ap, eps = model.rear_peak_slip, SIDESLIP_SMOOTHING_RAD
    past = eps * jax.nn.softplus((alpha_r - ap) / eps) - eps * jax.nn.softplus(
        (-alpha_r - ap) / eps
    )
    return driver.sideslip_gain * past


def history_length(dt: float) -> int:
    """Static length of the command history for a time step ``dt`` [s]: enough for
    :data:`MAX_REACTION_DELAY_S` plus the interpolation's second point."""
    return math.ceil(MAX_REACTION_DELAY_S / dt - 1e-9) + 2


def initial_driver_state(command, dt: float) -> DriverState:
    """A driver who has been steering ``command`` [rad] for as long as it remembers."""
    command = jnp.asarray(command)
    return DriverState(history=jnp.full((history_length(dt),), command), steer=command)


def human_steer(driver: DriverParams, state: DriverState, command, dt: float):
    """The steer applied this step: ``command`` through the reaction delay and the steering
    lag (module docstring). Returns ``(steer, next DriverState)``.

    The delay reads the history at ``reaction_delay_s / dt`` steps back (clipped to the
    buffer), interpolating linearly between the two nearest entries.
    """
    n = state.history.shape[0]
    history = jnp.concatenate([jnp.reshape(command, (1,)), state.history[:-1]])
    delayed = _read_between(history, jnp.clip(driver.reaction_delay_s / dt, 0.0, n - 2.0))
    lag = driver.steer_lag_s
    has_lag = lag > 0.0
    decay = jnp.where(has_lag, jnp.exp(-dt / jnp.where(has_lag, lag, 1.0)), 0.0)
    steer = delayed + decay * (state.steer - delayed)
    return steer, DriverState(history=history, steer=steer)


def noise_knots(t_budget: float) -> int:
    """Static number of knots of a lap's noise sequence: its time budget ``t_budget`` [s]
    at :data:`NOISE_KNOT_S`, plus the interpolation's second point."""
    return math.ceil(t_budget / NOISE_KNOT_S - 1e-9) + 2


def noise_sequence(driver: DriverParams, n_knots: int):
    """(n_knots, 2) [-] the driver's noise at the knots ``k NOISE_KNOT_S``: unit-variance,
    first-order (Ornstein-Uhlenbeck) processes of correlation time ``noise_time_s``, column 0
    for the steering, 1 for the pedal (scaled by ``steer_noise_rad``, ``pedal_noise`` where
    they are used). Exact discretisation, ``x_{k+1} = a x_k + sqrt(1 - a^2) w_k`` with
    ``a = exp(-NOISE_KNOT_S / T)`` and the first knot drawn from the stationary law, so the
    noise is stationary from the start. The white samples ``w`` depend on ``noise_seed``
    alone (``fold_in`` of the seed into :data:`NOISE_ROOT_KEY`, drawn in float32): two drivers
    with the same seed meet the same noise whatever else differs (the lap's dtype included),
    and a batch over seeds is a ``vmap``.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> x = noise_sequence(make_driver(default_car(), noise_seed=3.0), 20001)
        >>> x.shape, bool(abs(float(x.std()) - 1.0) < 0.1)  # unit variance (200 s, T = 0.1 s)
        ((20001, 2), True)
    """
    dtype = jnp.result_type(driver.noise_time_s)
    seed = jax.lax.stop_gradient(jnp.asarray(driver.noise_seed)).astype(jnp.uint32)
    key = jax.random.fold_in(jax.random.PRNGKey(NOISE_ROOT_KEY), seed)
    # drawn in float32 whatever the lap's dtype: a float32 sweep and a float64 lap of the
    # same seed meet the same noise (to float32 rounding)
    w = jax.random.normal(key, (n_knots, 2), jnp.float32).astype(dtype)
    a = jnp.exp(-NOISE_KNOT_S / driver.noise_time_s)  # noise_time_s >= MIN_NOISE_TIME_S > 0
    b = jnp.sqrt(1.0 - a * a)

    def knot(x, wk):
        x = a * x + b * wk
        return x, x

    _, rest = jax.lax.scan(knot, w[0], w[1:])
    return jnp.concatenate([w[:1], rest])


def noise_at(sequence, t):
    """(2,) [-] the noise sequence (:func:`noise_sequence`) at time ``t`` [s], linearly
    interpolated between its knots (held at the last knot past the end)."""
    n = sequence.shape[0]
    return _read_between(sequence, jnp.clip(jax.lax.stop_gradient(t) / NOISE_KNOT_S, 0.0, n - 1.0))


def _read_between(buffer, pos):
    """``buffer`` (along its first axis) at the fractional index ``pos`` in [0, len - 1],
    linearly interpolated between the two nearest entries (differentiable in ``pos``; the
    index itself is not)."""
    k = jax.lax.stop_gradient(jnp.minimum(jnp.floor(pos), buffer.shape[0] - 2.0))
    k = k.astype(jnp.int32)
    frac = pos - k
    x0 = jax.lax.dynamic_index_in_dim(buffer, k, keepdims=False)
    x1 = jax.lax.dynamic_index_in_dim(buffer, k + 1, keepdims=False)
    return x0 + frac * (x1 - x0)


def feedforward_pedal(
    driver: DriverParams,
    mass,
    v_target,
    a_target,
    u,
    resistance,
    drive_force,
    brake_force,
    noise=0.0,
):
    """Pedal t in [-1, 1] of the ``"feedforward"`` speed law.

    The force the car needs to follow the profile, ``F = m (a_ref + k (v_ref - u)) + R(u)``
    (the profile's acceleration ``a_ref = v dv/ds``, a proportional speed loop of gain
    ``speed_kp``, and the drag and rolling resistance ``R``), over the largest drive force
    (throttle) or brake force (brake) the car has now. The two scales are blended by a
    logistic of ``F`` over 50 N so that the pedal is smooth through ``F = 0``.

    Args:
        driver: gains.
        mass: [kg] mass the driver reckons with (its internal model's, with the wheels'
            spin inertia).
        v_target, a_target: [m/s], [m/s^2] reference speed and acceleration ahead.
        u: [m/s] forward speed.
        resistance: [N] drag plus rolling resistance at ``u``.
        drive_force, brake_force: [N] full-throttle drive force in the current gear and
            full-pedal brake force (both > 0).
        noise: [-] the driver's pedal noise, added before the pedal's limits (a foot on
            the floor stays there).
    """
    force = mass * (a_target + driver.speed_kp * (v_target - u)) + resistance
    w = jax.nn.sigmoid(force / 50.0)
    pedal = force * (w / drive_force + (1.0 - w) / brake_force)
    return smooth_clip(pedal + noise, -1.0, 1.0, 0.02)


#: [-] width of the slip control's fade (normalised slip from onset to no pedal).
SLIP_CONTROL_WIDTH = 0.3


def slip_control(driver: DriverParams, pedal, rho, driven):
    """Traction control and ABS of the feedforward speed law: ``(pedal, brake_scale)``, the
    throttle faded as a driven tyre passes its peak, and each wheel's brake scaled by its own
    slip (a four-channel ABS).

    ``rho`` (4,) is each wheel's slip ratio over its peak slip ratio (1 at the peak of the
    longitudinal curve of :func:`diffveh.model.tire.combined`; the slip angle is not counted, see
    :func:`diffveh.sim.lap_controls.normalised_slip`).
    Throttle is faded by a smoothstep from ``rho = slip_limit`` on the driven wheels (their
    smooth maximum: an open differential drives both with one torque) to none
    ``SLIP_CONTROL_WIDTH`` later; the brake pedal is left as it is and each wheel's brake
    torque is faded likewise by that wheel's ``rho`` (``brake_scale``, (4,), 1 = untouched).
    A spinning or locking wheel gives less force than one at its peak, and no side force: a
    limit driver (or its car's TC and ABS) keeps the tyres near the peak. Before, one fade of
    the whole brake pedal by the wheels' smooth maximum let the inner wheel that locks first
    (a stiff axle unloads it in a corner) take the brakes off all four: at roll share 0.78 the
    car ran 8 m/s over its target into the thesis course's first hairpin with 4 % of pedal
    and left the track (docs/envelope.md section 3).
    """
    soft = 0.05  # [-] smooth maximum over the wheels (log-sum-exp)
    rho_drive = soft * jax.nn.logsumexp(rho / soft, b=driven)
    fade_drive = 1.0 - smoothstep((rho_drive - driver.slip_limit) / SLIP_CONTROL_WIDTH)
    brake_scale = 1.0 - smoothstep((rho - driver.slip_limit) / SLIP_CONTROL_WIDTH)
    w = jax.nn.sigmoid(pedal / 0.01)
    return pedal * (w * fade_drive + (1.0 - w)), brake_scale


def speed_at(v_ref, track: Track, s):
    """[m/s] the reference speed at arc lengths ``s`` (periodic Catmull-Rom).

    ``v_ref`` is the (M,) profile or a :class:`diffveh.numerics.lowrank.LowRank` of it (the
    lap's: a read's derivative goes to the profile's few limits, not to its M samples).
    """
    if isinstance(v_ref, lowrank.LowRank):
        return lowrank.read(periodic_interp, v_ref, track.length, s)
    return periodic_interp(v_ref, track.length, s)


def reference_ahead(driver: DriverParams, track: Track, v_ref, s, u):
    """Reference speed [m/s] and acceleration [m/s^2] ``u * speed_lead_s`` ahead of ``s``."""
    s_lead = s + driver.speed_lead_s * smooth_max(u, 0.0, 0.1)
    ds = track.ds
    v0 = speed_at(v_ref, track, s_lead)
    v1 = speed_at(v_ref, track, s_lead + ds)
    return v0, (v1 * v1 - v0 * v0) / (2.0 * ds)


def longitudinal_control(driver: DriverParams, v_target, u, noise=0.0):
    """Pedal t in [-1, 1]: ``tanh(k_u (v_target - u)^3 + noise)`` (thesis eq. 3.11; the
    driver's pedal ``noise`` [-] added inside the saturation)."""
    e = v_target - u
    return jnp.tanh(driver.speed_gain * e * e * e + noise)


def preview(driver: DriverParams, track: Track, v_ref, s, u, sharpness=0.2) -> Preview:
    """Read the track ahead at the preview points (static shape, :data:`PREVIEW_FRACTIONS`).

    Args:
        driver: gives the look-ahead distance.
        track: the processed track.
        v_ref: (M,) [m/s] reference speed at ``track.s`` (or its
            :class:`~diffveh.numerics.lowrank.LowRank`, :func:`speed_at`).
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
    v = speed_at(v_ref, track, s_pts)
    v_min = -sharpness * jax.nn.logsumexp(-v / sharpness, b=1.0 / v.shape[0])
    return Preview(kappa_target=jnp.mean(kappa), v_target=v_min, distance=dist)
