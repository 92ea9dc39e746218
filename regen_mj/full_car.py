"""The full car: parameters, TOML loader, MJCF builder and the exact 7-DOF linear theory.

Seven degrees of freedom: the sprung body's heave z [m], pitch theta [rad] and roll phi [rad], and
four unsprung masses on suspension slides (corners ``fl fr rl rr``). ``build_full_car`` compiles
``models/full_car.xml`` and attaches ``models/corner.xml`` four times with MjSpec (prefixes
``fl_ fr_ rl_ rr_``); the numbers come from `FullCarParams` only. `mass_matrix`,
`stiffness_matrix` and `modal_frequencies` are the textbook 7-DOF model written from the same
parameters, the reference the MuJoCo car is checked against (tests/test_full_car.py).

Geometry (DESIGN.md: z up, +x forward; +y left): the centre of mass is the origin of the body,
corner c sits at (x_c, y_c) = (+a, +tf/2) fl, (+a, -tf/2) fr, (-b, +tr/2) rl, (-b, -tr/2) rr, and the
body point above it moves by ``zs_c = z - x_c theta + y_c phi`` (small angles).

Default car (derived from the paper's quarter car, Wei et al. 2025 Table 7, not a measured
vehicle): four corners of the paper's quarter car (ms = 360 kg each, so M = 1440 kg, mt = 40 kg,
Ks = 19 kN/m, Kt = 200 kN/m, c = 1500 N s/m) with the centre of mass midway (a = b = 1.35 m,
wheelbase 2.70 m) so that each corner carries the paper's 360 kg statically; tracks 1.50 m; pitch
and roll inertias 2100 and 500 kg m^2, chosen as typical of a compact car (pitch dynamic index
k_y^2 / (a b) = 0.80). See docs/full_car.md.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import mujoco
import numpy as np
import scipy.linalg

from .corner_names import CORNERS  # re-exported: ``regen_mj.full_car.CORNERS`` stays valid
from .model import ENGINES, add_bump_stop, config_number, elemrd_config, lookup, model_path, plain_elemrd
from .params import (GRAVITY, ElemrdParams, ParameterError, QuarterCarParams, VehicleParams,
                     _build, _check_nonnegative, _check_positive, read_toml)
from .road import ELEVATION_FLOOR, RoadProfile

STATIC_KEYFRAME = "static_equilibrium"
HFIELD_ROWS = 4  # road rows across y: right, right, left, left (rows 1 and 2 lie under the tracks)


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BodyParams:
    """The sprung body (one rigid body; the paper's quarter car has 360 kg a corner)."""

    mass: float = 1440.0  # M, sprung mass [kg] (4 x the paper's 360 kg)
    pitch_inertia: float = 2100.0  # Iy about the lateral axis through the CoM [kg m^2]
    roll_inertia: float = 500.0  # Ix about the longitudinal axis through the CoM [kg m^2]
    cg_to_front_axle: float = 1.35  # a [m]
    cg_to_rear_axle: float = 1.35  # b [m]
    track_front: float = 1.5  # tf, wheel centre to wheel centre [m]
    track_rear: float = 1.5  # tr [m]
    ride_height: float = 0.35  # CoM above the wheel centres at equilibrium (visual only) [m]

    def __post_init__(self) -> None:
        _check_positive(self, "mass", "pitch_inertia", "roll_inertia",
                        "cg_to_front_axle", "cg_to_rear_axle", "track_front", "track_rear",
                        "ride_height")

    @property
    def wheelbase(self) -> float:
        """L = a + b [m]."""
        return self.cg_to_front_axle + self.cg_to_rear_axle


@dataclass(frozen=True)
class CornerParams:
    """One axle's corner (both corners of an axle share it). Paper Table 7 defaults."""

    unsprung_mass: float = 40.0  # mt [kg]
    spring_stiffness: float = 19000.0  # Ks [N/m]
    tire_stiffness: float = 200000.0  # Kt [N/m]
    passive_damping: float = 1500.0  # reference passive damper [N s/m]
    anti_roll_stiffness: float = 0.0  # axle's anti-roll bar as a rate on (s_left - s_right) [N/m]
    wheel_radius: float = 0.3  # visual [m]
    tire_lift_off: bool = True  # tire pushes only (force >= 0)
    stroke_limit: float = 0.04  # |zs - zt| before the bump stop [m] (QuarterCarParams.stroke_limit)
    bump_stop: bool = False  # the paper's model has none
    bump_stop_stiffness: float = 2.0e5  # linear bump-stop rate beyond the stroke limit [N/m]

    def __post_init__(self) -> None:
        _check_positive(self, "unsprung_mass", "spring_stiffness", "tire_stiffness", "wheel_radius",
                        "stroke_limit", "bump_stop_stiffness")
        _check_nonnegative(self, "passive_damping", "anti_roll_stiffness")


@dataclass(frozen=True)
class FullCarParams:
    """Everything physical about the full car: body, front and rear corners, the ELEMRD (one per
    corner, all four alike)."""

    body: BodyParams = field(default_factory=BodyParams)
    front: CornerParams = field(default_factory=CornerParams)
    rear: CornerParams = field(default_factory=CornerParams)
    elemrd: ElemrdParams = field(default_factory=ElemrdParams)

    def __post_init__(self) -> None:
        for name, cls in (("body", BodyParams), ("front", CornerParams), ("rear", CornerParams),
                          ("elemrd", ElemrdParams)):
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(f"FullCarParams.{name} = {getattr(self, name)!r}: accepted is a {cls.__name__}")

    # -- geometry -------------------------------------------------------------------------------
    def corner(self, name: str) -> CornerParams:
        """The CornerParams of corner ``name`` (fl, fr: front; rl, rr: rear)."""
        if name not in CORNERS:
            raise ParameterError(f"corner {name!r}: accepted are {', '.join(CORNERS)}")
        return self.front if name[0] == "f" else self.rear

    @property
    def corner_x(self) -> np.ndarray:
        """x_c of the corners [m], (4,): +a, +a, -b, -b."""
        a, b = self.body.cg_to_front_axle, self.body.cg_to_rear_axle
        return np.array([a, a, -b, -b])

    @property
    def corner_y(self) -> np.ndarray:
        """y_c of the corners [m], (4,): +tf/2, -tf/2, +tr/2, -tr/2."""
        tf, tr = self.body.track_front, self.body.track_rear
        return np.array([tf / 2, -tf / 2, tr / 2, -tr / 2])

    @property
    def corner_sprung_mass(self) -> np.ndarray:
        """Static share of the body on each corner [kg], (4,): M b / (2 L) front, M a / (2 L) rear."""
        body = self.body
        front = body.mass * body.cg_to_rear_axle / (2.0 * body.wheelbase)
        rear = body.mass * body.cg_to_front_axle / (2.0 * body.wheelbase)
        return np.array([front, front, rear, rear])

    def per_corner(self, field_name: str) -> np.ndarray:
        """A CornerParams field for the four corners, (4,)."""
        return np.array([float(getattr(self.corner(c), field_name)) for c in CORNERS])

    @property
    def static_suspension_deflection(self) -> np.ndarray:
        """Spring compression at equilibrium [m], (4,): corner sprung load / Ks (the springrefs).

        The body on four springs is statically indeterminate; with the CoM on the centre line and
        left and right alike, the left-right symmetric split is the one with level body and zero
        anti-roll-bar twist, so qpos = 0 is an equilibrium."""
        return self.corner_sprung_mass * GRAVITY / self.per_corner("spring_stiffness")

    @property
    def static_tire_load(self) -> np.ndarray:
        """(sprung share + mt) g [N], (4,)."""
        return (self.corner_sprung_mass + self.per_corner("unsprung_mass")) * GRAVITY

    @property
    def static_tire_deflection(self) -> np.ndarray:
        """Static tire load / Kt [m], (4,)."""
        return self.static_tire_load / self.per_corner("tire_stiffness")

    # -- views ----------------------------------------------------------------------------------
    def quarter_car(self, axle: str) -> VehicleParams:
        """The quarter car of one axle ("front" or "rear"): its corner with the static sprung share.

        What a decentralised controller designed per corner is given; for the decoupling inertias
        (`decoupled`) and identical tracks it is exactly what each corner of the full car obeys."""
        if axle not in ("front", "rear"):
            raise ParameterError(f"axle {axle!r}: accepted are 'front', 'rear'")
        corner = self.front if axle == "front" else self.rear
        ms = float(self.corner_sprung_mass[0 if axle == "front" else 2])
        car = QuarterCarParams(
            sprung_mass=ms, unsprung_mass=corner.unsprung_mass,
            spring_stiffness=corner.spring_stiffness, tire_stiffness=corner.tire_stiffness,
            passive_damping=corner.passive_damping, tire_lift_off=corner.tire_lift_off,
            wheel_radius=corner.wheel_radius, ride_height=self.body.ride_height,
            stroke_limit=corner.stroke_limit, bump_stop=corner.bump_stop,
            bump_stop_stiffness=corner.bump_stop_stiffness)
        return VehicleParams(car=car, elemrd=self.elemrd)

    def decoupled(self) -> FullCarParams:
        """A copy with the inertias for which the corners decouple (docs/full_car.md):

        ``Iy = M a b`` and ``Ix = M (b tf^2 + a tr^2) / (4 L)``. Then the body's kinetic energy equals
        that of four point masses m_c = corner_sprung_mass at the corners, for every rigid motion."""
        body = self.body
        a, b, length = body.cg_to_front_axle, body.cg_to_rear_axle, body.wheelbase
        iy = body.mass * a * b
        ix = body.mass * (b * body.track_front**2 + a * body.track_rear**2) / (4.0 * length)
        return dataclasses.replace(self, body=dataclasses.replace(body, pitch_inertia=iy, roll_inertia=ix))

    def with_load(self, load_resistance: float) -> FullCarParams:
        """A copy with another generator load Ra [ohm] on all four ELEMRDs."""
        return dataclasses.replace(self, elemrd=self.elemrd.with_load(load_resistance))


def full_car_for(vehicle: VehicleParams, base: FullCarParams | None = None) -> FullCarParams:
    """``base`` (default `FullCarParams()`, four corners of the paper's quarter car) with the ELEMRD
    and the bump stops (stroke limit, rate, on or off) of the quarter-car ``vehicle`` on every corner."""
    base = base or FullCarParams()
    car = vehicle.car
    stops = {"stroke_limit": car.stroke_limit, "bump_stop": car.bump_stop,
             "bump_stop_stiffness": car.bump_stop_stiffness}
    return dataclasses.replace(base, elemrd=vehicle.elemrd, front=dataclasses.replace(base.front, **stops),
                               rear=dataclasses.replace(base.rear, **stops))


def default_full_car() -> FullCarParams:
    """The full car every engine and task uses when none is given: `FullCarParams()` with the default
    vehicle's ELEMRD (damper dynamics, FEM generator tables) and bump stops on all four corners
    (`regen_mj.params.default_vehicle`, `full_car_for`). `FullCarParams()` is the paper's model."""
    from .params import default_vehicle

    return full_car_for(default_vehicle())


def load_full_car(path: str | Path) -> FullCarParams:
    """Read a TOML file with optional tables [body], [corner.front], [corner.rear], [elemrd]
    (and [elemrd.bench]). Missing keys keep the defaults. ParameterError names the file and key.

    ``path`` may also name a shipped (quarter-car) vehicle, ``"paper"`` or ``"default"``: then the
    car is `FullCarParams()` with that vehicle's ELEMRD and bump stops on every corner (`full_car_for`)."""
    from .params import load_vehicle
    from .presets import is_name

    if isinstance(path, str) and is_name(path):
        return full_car_for(load_vehicle(path))
    path = Path(path)
    table = read_toml(path)
    unknown = set(table) - {"body", "corner", "elemrd"}
    if unknown:
        raise ParameterError(f"parameter file {str(path)!r}: unknown table(s) {sorted(unknown)}; "
                             "accepted are ['body', 'corner', 'elemrd']")
    corners = table.get("corner", {})
    if not isinstance(corners, dict) or set(corners) - {"front", "rear"}:
        raise ParameterError(f"parameter file {str(path)!r}: [corner] accepts only the tables "
                             "[corner.front] and [corner.rear]")
    try:
        body = _build(BodyParams, table.get("body", {}), f"{path}:[body]")
        front = _build(CornerParams, corners.get("front", {}), f"{path}:[corner.front]")
        rear = _build(CornerParams, corners.get("rear", {}), f"{path}:[corner.rear]")
        elemrd = _build(ElemrdParams, table.get("elemrd", {}), f"{path}:[elemrd]", path.parent)
    except (TypeError, ValueError) as exc:
        message = str(exc)
        if str(path) not in message:
            message = f"parameter file {str(path)!r}: {message}"
        raise ParameterError(message) from None
    return FullCarParams(body=body, front=front, rear=rear, elemrd=elemrd)


# --------------------------------------------------------------------------------------------
# Exact linear theory (textbook 7-DOF model, coordinates [z, theta, phi, zt_fl, zt_fr, zt_rl, zt_rr])
# --------------------------------------------------------------------------------------------


def corner_map(params: FullCarParams) -> np.ndarray:
    """E [m/m, m/rad], (4, 3): body point above each corner ``zs = E [z, theta, phi]``; row c is
    ``[1, -x_c, y_c]``."""
    return np.column_stack([np.ones(4), -params.corner_x, params.corner_y])


def mass_matrix(params: FullCarParams) -> np.ndarray:
    """M, (7, 7), coordinates [z, theta, phi, zt_fl, zt_fr, zt_rl, zt_rr]: diag(M, Iy, Ix, mt_c)
    [kg, kg m^2, kg m^2, kg]."""
    body = params.body
    return np.diag([body.mass, body.pitch_inertia, body.roll_inertia, *params.per_corner("unsprung_mass")])


def _spring_matrix(params: FullCarParams, rate: np.ndarray, antiroll: np.ndarray) -> np.ndarray:
    """Quadratic form of sum_c rate_c s_c^2 / 2 + sum_axle k (s_left - s_right)^2 / 2 with the
    suspension deflections s = E p - zt, in [z, theta, phi, zt]."""
    s = np.hstack([corner_map(params), -np.eye(4)])  # (4, 7): s_c as a row over the coordinates
    k = s.T @ np.diag(rate) @ s
    for axle, (left, right) in enumerate(((0, 1), (2, 3))):
        diff = s[left] - s[right]
        k += antiroll[axle] * np.outer(diff, diff)
    return k


def stiffness_matrix(params: FullCarParams) -> np.ndarray:
    """K, (7, 7), same coordinates: suspension springs, anti-roll bars and tires (zt_c^2 Kt_c / 2)."""
    antiroll = np.array([params.front.anti_roll_stiffness, params.rear.anti_roll_stiffness])
    k = _spring_matrix(params, params.per_corner("spring_stiffness"), antiroll)
    k[3:, 3:] += np.diag(params.per_corner("tire_stiffness"))
    return k


def damping_matrix(params: FullCarParams) -> np.ndarray:
    """C [N s/m ...], (7, 7): the four passive dampers (passive_damping) on the suspension."""
    return _spring_matrix(params, params.per_corner("passive_damping"), np.zeros(2))


def modal_frequencies(params: FullCarParams) -> np.ndarray:
    """The seven undamped natural frequencies [Hz], ascending, from ``K phi = omega^2 M phi``."""
    omega2 = scipy.linalg.eigh(stiffness_matrix(params), mass_matrix(params), eigvals_only=True)
    return np.sqrt(omega2) / (2.0 * math.pi)


def max_timestep(params: FullCarParams) -> float:
    """Largest accepted physics timestep [s]: 50 steps a period of the fastest mode, every fitted
    bump stop engaged (`check_timestep`)."""
    from .stability import linear_mode_limits

    return linear_mode_limits(mass_matrix(params), engaged_stiffness_matrix(params))["dt_modes"]


def check_full_car(params: FullCarParams) -> None:
    """ParameterError unless the full car's static loads, deflections and modes are finite numbers
    > 0 (`regen_mj.stability.check_car`, the quarter car's check)."""
    from .stability import check_car

    check_car(params, lambda: (mass_matrix(params), engaged_stiffness_matrix(params)), what="the full car")


def check_timestep(dt: float, params: FullCarParams, damping: float | None = None) -> None:
    """Raise ParameterError unless ``dt`` integrates every mode of the full car: its seven undamped
    modes (with every fitted bump stop engaged, the stiffest state) and, with ``damping`` [N s/m]
    (the struts' largest linearised rate, on all four corners), its damping modes
    (`regen_mj.stability`)."""
    from .stability import check_linear_modes

    c = None if damping is None else _spring_matrix(params, np.full(4, float(damping)), np.zeros(2))
    check_linear_modes(dt, mass_matrix(params), engaged_stiffness_matrix(params), c, what="the full car",
                       damping_source=f"a strut damping of {damping:.4g} N s/m" if damping is not None
                       else "the strut damping")


def engaged_stiffness_matrix(params: FullCarParams) -> np.ndarray:
    """`stiffness_matrix` with every fitted bump stop's rate added at its corner (all resting on
    their stops: the stiffest state the car can be in)."""
    rates = np.array([c.bump_stop_stiffness if c.bump_stop else 0.0
                      for c in (params.corner(n) for n in CORNERS)])
    k = stiffness_matrix(params)
    return k + _spring_matrix(params, rates, np.zeros(2)) if rates.any() else k


# --------------------------------------------------------------------------------------------
# MJCF
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FullCarModel:
    """A compiled full car and the indices of its named elements, looked up once by name."""

    model: mujoco.MjModel
    params: FullCarParams
    body_qpos: np.ndarray  # (3,) qpos addresses of heave, pitch, roll
    body_dof: np.ndarray  # (3,) dof addresses of heave, pitch, roll
    suspension_qpos: np.ndarray  # (4,) qpos addresses of <c>_suspension (zs - zt) in CORNERS order
    suspension_dof: np.ndarray  # (4,)
    elemrd_actuator: np.ndarray  # (4,) ctrl index of <c>_elemrd: F [N]
    tire_actuator: np.ndarray  # (4,) ctrl index of <c>_tire: road height under the patch [m]
    carrier_mocap: int  # mocap index of body "carrier"
    keyframe: int  # index of keyframe "static_equilibrium"

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)


def _limited(flag: bool) -> Any:
    return mujoco.mjtLimited.mjLIMITED_TRUE if flag else mujoco.mjtLimited.mjLIMITED_FALSE


def body_height(params: FullCarParams) -> float:
    """Height of the CoM (and hinge axes) above the road at equilibrium [m]: front wheel centre
    (r - static tire deflection) plus the ride height."""
    return float(params.front.wheel_radius - params.static_tire_deflection[0] + params.body.ride_height)


@dataclass(frozen=True, eq=False)
class TrackField:
    """Two road tracks laid out as one MuJoCo heightfield (rows across y: right, right, left, left).

    Rows 1 and 2 lie at y = -/+ half_width / 3, so ``half_width = 1.5 * track`` puts them exactly
    under the wheels of that track; each row is linear in x between samples, like
    `RoadProfile.height_at`."""

    data: np.ndarray  # (4, ncol) float32 in [0, 1]
    elevation: float
    base: float
    x_center: float
    half_length: float


def track_field(left: RoadProfile, right: RoadProfile) -> TrackField:
    """Normalise two tracks on one grid into heightfield data (the same mapping as `hfield_data`)."""
    if left.spacing != right.spacing or left.start != right.start or left.nx != right.nx:
        raise ParameterError("left and right tracks must share spacing, start and length")
    both = np.stack([right.heights, right.heights, left.heights, left.heights])
    lo = float(both.min())
    span = float(both.max()) - lo
    elevation = span if span > ELEVATION_FLOOR else ELEVATION_FLOOR
    data = np.clip((both - lo) / elevation, 0.0, 1.0).astype(np.float32)
    half = 0.5 * left.length
    return TrackField(data=data, elevation=elevation, base=lo, x_center=left.start + half, half_length=half)


ROAD_NUMERIC = "road_profile"  # the chassis's numeric the native tires read (models/full_car.xml)


def plain_tire(spec: mujoco.MjSpec, name: str) -> None:
    """Turn the plugin actuator ``name`` (a corner's ``tire``) into the general affine actuator the
    numpy engine drives (ctrl = road height [m], ctrlrange +-1000 m), dropping its plugin instance;
    `build_spec` writes its gain and bias."""
    actuator = spec.actuator(name)
    for instance in [p for p in spec.plugins if p.name == name]:
        spec.delete(instance)
    actuator.plugin.active = False
    actuator.plugin.name = ""
    actuator.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    actuator.ctrlrange = [-1000.0, 1000.0]


def build_spec(params: FullCarParams, timestep: float, *, engine: str = "python") -> mujoco.MjSpec:
    """The chassis template with four corners attached and every number written (uncompiled).

    ``engine="python"``: each corner's ``elemrd`` a force motor (ctrl = F) and ``tire`` a general
    affine actuator (ctrl = zr), for `regen_mj.full_car_rollout`; ``"native"``: the corners'
    plugins, the ELEMRD configured from ``params.elemrd`` and observing the body point above its
    corner, the tire reading the chassis's road numeric (`regen_mj.native` adds the law and road).
    """
    if engine not in ENGINES:
        raise ParameterError(f"engine {engine!r}: accepted are {', '.join(ENGINES)}")
    spec = mujoco.MjSpec.from_file(str(model_path("full_car.xml")))
    spec.option.timestep = timestep
    spec.option.gravity = [0.0, 0.0, -GRAVITY]
    body = spec.body("body")
    bp = params.body
    body.mass = bp.mass
    # No yaw freedom: Iz = Ix + Iy (a flat plate's) only keeps the inertia physically valid.
    body.inertia = [bp.roll_inertia, bp.pitch_inertia, bp.roll_inertia + bp.pitch_inertia]
    height = body_height(params)
    body.pos = [0.0, 0.0, height]
    spec.geom("body_shell").size = [0.5 * bp.wheelbase + 0.65, 0.5 * max(bp.track_front, bp.track_rear) + 0.05, 0.12]

    xs, ys = params.corner_x, params.corner_y
    springref = params.static_suspension_deflection
    tire_deflection = params.static_tire_deflection
    for c, name in enumerate(CORNERS):
        corner = params.corner(name)
        frame = spec.frame(name)
        frame.pos = [float(xs[c]), float(ys[c]), 0.0]
        corner_spec = mujoco.MjSpec.from_file(str(model_path("corner.xml")))
        if engine == "python":
            plain_elemrd(corner_spec)  # the full-car engine applies the ELEMRD force through ctrl
            plain_tire(corner_spec, "tire")  # and the road height through ctrl
        spec.attach(corner_spec, frame=name, prefix=f"{name}_")
        for numeric in [n for n in spec.numerics if n.name == f"{name}_{ROAD_NUMERIC}"]:
            spec.delete(numeric)  # the corner's own road copy: the tires read the chassis's
        wheel = spec.body(f"{name}_wheel")
        wheel.mass = corner.unsprung_mass
        joint = spec.joint(f"{name}_suspension")
        joint.stiffness = [corner.spring_stiffness, 0.0, 0.0]
        joint.springref = float(springref[c])
        # Visual: the wheel centre hangs below the hinge height by the ride height at this corner.
        drop = height - (corner.wheel_radius - float(tire_deflection[c]))
        for geom in ("tire", "rim"):
            g = spec.geom(f"{name}_{geom}")
            g.pos = [0.0, 0.0, -drop]
        spec.geom(f"{name}_tire").size = [corner.wheel_radius, 0.1, 0.0]
        spec.geom(f"{name}_rim").size = [0.6 * corner.wheel_radius, 0.102, 0.0]
        # Visual: the strut stands 0.12 m behind the tire on a knuckle from the hub (corner.xml).
        behind = corner.wheel_radius + 0.12
        spec.geom(f"{name}_elemrd_rod").pos = [-behind, 0.0, -0.5 * drop]
        knuckle = spec.geom(f"{name}_knuckle")
        knuckle.pos = [-0.5 * behind, 0.0, -drop]
        knuckle.size = [0.025, 0.5 * behind, 0.0]
        spec.site(f"{name}_contact_patch").pos = [0.0, 0.0, -drop - corner.wheel_radius]
        tire = spec.actuator(f"{name}_tire")
        tire.refsite = "world_reference"  # vertical force, length = the hub's world z (see corner.xml)
        # force = Kt (ctrl - z_patch), z_patch = z_hub - (height + static tire deflection): at
        # equilibrium z_hub = height and the tire carries Kt * static deflection.
        bias = corner.tire_stiffness * (height + float(tire_deflection[c]))
        if engine == "python":
            tire.gainprm[0] = corner.tire_stiffness
            tire.biasprm[0] = bias
            tire.biasprm[1] = -corner.tire_stiffness
            tire.biasprm[2] = 0.0
        else:
            plugin = next(p for p in spec.plugins if p.name == f"{name}_tire")
            plugin.config = dict(plugin.config, stiffness=config_number(corner.tire_stiffness), bias=config_number(bias),
                                 road=ROAD_NUMERIC)
            elemrd = next(p for p in spec.plugins if p.name == f"{name}_elemrd")
            # The body point above the corner, z - x_c theta + y_c phi (full_car_rollout.FullCarCorners).
            elemrd.config = dict(elemrd.config, **elemrd_config(params.elemrd), body_joint="heave pitch roll",
                                 body_weight=f"1 {config_number(-float(xs[c]))} {config_number(float(ys[c]))}",
                                 tire=f"{name}_tire")
            spec.actuator(f"{name}_elemrd").ctrlrange = [0.0, params.elemrd.max_current]
        tire.forcelimited = _limited(corner.tire_lift_off)
        if corner.bump_stop:
            add_bump_stop(spec, f"{name}_suspension", f"{name}_bump_stop", corner.stroke_limit,
                          corner.bump_stop_stiffness)

    for axle, (left, right) in (("front", ("fl", "fr")), ("rear", ("rl", "rr"))):
        k = getattr(params, axle).anti_roll_stiffness
        if k > 0:
            # A fixed tendon of length s_left - s_right with stiffness k: the bar's twist spring.
            tendon = spec.add_tendon()
            tendon.name = f"anti_roll_{axle}"
            tendon.stiffness = [k, 0.0, 0.0]
            tendon.springlength = [0.0, 0.0]
            tendon.wrap_joint(f"{left}_suspension", 1.0)
            tendon.wrap_joint(f"{right}_suspension", -1.0)

    key = spec.add_key()
    key.name = STATIC_KEYFRAME
    return spec


def build_full_car(
    params: FullCarParams | None = None,
    *,
    left: RoadProfile | None = None,
    right: RoadProfile | None = None,
    timestep: float = 5e-4,
    engine: str = "python",
    edit: Callable[[mujoco.MjSpec], None] | None = None,
) -> FullCarModel:
    """Compile the full car with the two road tracks as its heightfield (flat 100 m when None).

    Physics never touches the heightfield: the tires read the road from the same profiles.
    ``engine``: as `build_spec`; ``edit`` is called with the spec just before it is compiled
    (`regen_mj.native` writes the law and the road there)."""
    params = params or default_full_car()
    check_timestep(timestep, params)
    if engine != "python" and params.elemrd.energy is not None:
        from .energy import leak_factor

        leak_factor(params.elemrd.energy, timestep)  # a clear error, not the plugin's compile failure
    spec = build_spec(params, timestep, engine=engine)
    if left is None:
        left = RoadProfile(spacing=1.0, heights=np.zeros(101), start=-50.0)
    right = left if right is None else right
    tf = track_field(left, right)
    hfield = spec.hfields[0]
    hfield.nrow, hfield.ncol = tf.data.shape
    hfield.userdata = tf.data.ravel()  # float32 array: no Python float per sample (memory)
    hfield.size = [tf.half_length, 1.5 * params.body.track_front, tf.elevation, 0.05]
    spec.geom("road").pos = [tf.x_center, 0.0, tf.base]
    if edit is not None:
        edit(spec)
    model = spec.compile()
    key = lookup(model, mujoco.mjtObj.mjOBJ_KEY, STATIC_KEYFRAME)
    model.key_qpos[key] = 0.0
    model.key_ctrl[key] = 0.0

    joint = lambda n: lookup(model, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
    actuator = lambda n: lookup(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n)  # noqa: E731
    body_joints = [joint(n) for n in ("heave", "pitch", "roll")]
    suspension = [joint(f"{c}_suspension") for c in CORNERS]
    return FullCarModel(
        model=model,
        params=params,
        body_qpos=np.array([model.jnt_qposadr[j] for j in body_joints]),
        body_dof=np.array([model.jnt_dofadr[j] for j in body_joints]),
        suspension_qpos=np.array([model.jnt_qposadr[j] for j in suspension]),
        suspension_dof=np.array([model.jnt_dofadr[j] for j in suspension]),
        elemrd_actuator=np.array([actuator(f"{c}_elemrd") for c in CORNERS]),
        tire_actuator=np.array([actuator(f"{c}_tire") for c in CORNERS]),
        carrier_mocap=int(model.body_mocapid[lookup(model, mujoco.mjtObj.mjOBJ_BODY, "carrier")]),
        keyframe=key,
    )


# --------------------------------------------------------------------------------------------
# Linearising the MuJoCo car
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Linearisation:
    """Continuous-time linearisation of the MuJoCo full car at static equilibrium on a flat road.

    State x = [qpos (nv), qvel (nv)] in MuJoCo's order (heave, pitch, roll, then the suspensions
    in CORNERS order); ``x' = A x + B F + Br zr`` with F the four ELEMRD forces [N] and zr the four
    road heights under the patches [m]. Recovered exactly from `mujoco.mjd_transitionFD` of the
    semi-implicit Euler step: its velocity rows are ``dt * d(qacc)/d(.)``."""

    A: np.ndarray  # (2 nv, 2 nv)
    B: np.ndarray  # (2 nv, 4)
    Br: np.ndarray  # (2 nv, 4)
    stiffness: np.ndarray  # (nv, nv): -d(qacc)/d(qpos), i.e. M^-1 K in MuJoCo's coordinates

    def modal_frequencies(self) -> np.ndarray:
        """Undamped natural frequencies [Hz], ascending, from the eigenvalues of M^-1 K."""
        omega2 = np.sort(np.linalg.eigvals(self.stiffness).real)
        return np.sqrt(np.maximum(omega2, 0.0)) / (2.0 * math.pi)


def linearise(fcm: FullCarModel, eps: float = 1e-6) -> Linearisation:
    """Linearise ``fcm`` at its keyframe with `mjd_transitionFD` (centred differences)."""
    model = fcm.model
    if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        raise ParameterError("linearise: the model must use the Euler integrator")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, fcm.keyframe)
    mujoco.mj_forward(model, data)
    nv, nu = model.nv, model.nu
    a_d = np.zeros((2 * nv, 2 * nv))
    b_d = np.zeros((2 * nv, nu))
    mujoco.mjd_transitionFD(model, data, eps, True, a_d, b_d, None, None)
    dt = model.opt.timestep
    dadq = a_d[nv:, :nv] / dt
    dadv = (a_d[nv:, nv:] - np.eye(nv)) / dt
    dadu = b_d[nv:, :] / dt
    a = np.zeros((2 * nv, 2 * nv))
    a[:nv, nv:] = np.eye(nv)
    a[nv:, :nv] = dadq
    a[nv:, nv:] = dadv
    b = np.zeros((2 * nv, 4))
    br = np.zeros((2 * nv, 4))
    b[nv:] = dadu[:, fcm.elemrd_actuator]
    br[nv:] = dadu[:, fcm.tire_actuator]
    return Linearisation(A=a, B=b, Br=br, stiffness=-dadq)


def modes_report(params: FullCarParams) -> dict[str, Any]:
    """JSON-ready: the seven ``modes_hz`` of the 7-DOF matrices and of the linearised MuJoCo car."""
    theory = modal_frequencies(params)
    mujoco_modes = linearise(build_full_car(params)).modal_frequencies()
    return {"modes_hz": [float(f) for f in theory],
            "modes_hz_mujoco": [float(f) for f in mujoco_modes],
            "corner_sprung_mass": params.corner_sprung_mass.tolist(),
            "decoupling_inertias": {"pitch_inertia": params.decoupled().body.pitch_inertia,
                                    "roll_inertia": params.decoupled().body.roll_inertia}}
