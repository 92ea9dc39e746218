"""Compile the MJCF quarter car from its template and the parameter dataclasses.

`build_quarter_car` reads ``models/quarter_car.xml`` into an `mujoco.MjSpec`, writes every
physical number from `VehicleParams` (so the numbers live in one place), sizes the road
heightfield from a `RoadProfile`, and returns a `QuarterCarModel`: the compiled model plus the
indices of the named elements the rest of the code uses, looked up once by name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from .params import GRAVITY, ElemrdParams, ParameterError, QuarterCarParams, VehicleParams, default_vehicle
from .road import RoadProfile, hfield_data
from .stability import MIN_STEPS_PER_PERIOD, check_linear_modes, linear_mode_limits, quarter_car_matrices  # noqa: F401

STATIC_KEYFRAME = "static_equilibrium"
ROAD_HALF_WIDTH = 1.0  # hfield half width across the lane [m]; visual only

def model_path(name: str = "quarter_car.xml") -> Path:
    """Path of a shipped MJCF file (installed package data, or models/ in a source checkout)."""
    try:
        candidate = Path(str(resources.files("regen_mj.models").joinpath(name)))
        if candidate.is_file():
            return candidate
    except ModuleNotFoundError:
        pass
    return Path(__file__).resolve().parent.parent / "models" / name


def max_timestep(vehicle: VehicleParams) -> float:
    """Largest accepted physics timestep [s] for this vehicle: MIN_STEPS_PER_PERIOD steps a period
    of its fastest mode (body or wheel hop, the exact eigenvalues of the 2x2 M and K, tire included;
    see `regen_mj.stability`)."""
    mass, stiffness, _ = quarter_car_matrices(vehicle.car)
    return linear_mode_limits(mass, stiffness)["dt_modes"]


def check_timestep(dt: float, vehicle: VehicleParams, damping: float | None = None) -> None:
    """Raise ParameterError unless ``dt`` integrates every mode of the vehicle: its undamped modes
    and, with ``damping`` [N s/m] (the strut's largest linearised rate), its damping modes."""
    mass, stiffness, unit = quarter_car_matrices(vehicle.car)
    check_linear_modes(dt, mass, stiffness, None if damping is None else damping * unit,
                       what="the quarter car", damping_source=f"a strut damping of {damping:.4g} N s/m"
                       if damping is not None else "the strut damping")


@dataclass(frozen=True)
class QuarterCarModel:
    """A compiled quarter car and the indices of its named elements."""

    model: mujoco.MjModel
    vehicle: VehicleParams
    heave_qpos: int  # qpos address of joint "heave" (zs)
    suspension_qpos: int  # qpos address of joint "suspension" (zs - zt)
    heave_dof: int
    suspension_dof: int
    elemrd_actuator: int  # ctrl index of actuator "elemrd": F [N]
    tire_actuator: int  # ctrl index of actuator "tire": road height under the patch [m]
    carrier_mocap: int  # mocap index of body "carrier"
    keyframe: int  # index of keyframe "static_equilibrium"

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)


def lookup(model: mujoco.MjModel, objtype: mujoco.mjtObj, name: str) -> int:
    """Index of the element ``name`` of type ``objtype``; ParameterError if the model has none."""
    index = mujoco.mj_name2id(model, objtype, name)
    if index < 0:
        raise ParameterError(f"model has no {objtype.name[6:].lower()} named {name!r}")
    return index


def add_bump_stop(spec: mujoco.MjSpec, joint: str, name: str, clearance: float, stiffness: float) -> None:
    """Bump stops on slide ``joint`` of ``spec``: a fixed tendon of length q (the deflection) with a
    deadband spring, ``springlength = (-clearance, clearance)``, ``stiffness`` [N/m].

    MuJoCo (>= 3) applies no force while -c <= q <= c and -k (|q| - c) sgn(q) beyond, as a passive
    force (``qfrc_spring``), so the bump stops act in any MuJoCo tool from the MJCF alone, in
    `mujoco.rollout` and `Batch` alike, and add no actuator (ctrl keeps its layout)."""
    tendon = spec.add_tendon()
    tendon.name = name
    tendon.stiffness = [stiffness, 0.0, 0.0]
    tendon.springlength = [-clearance, clearance]
    tendon.wrap_joint(joint, 1.0)


ENGINES = ("python", "native")


def config_number(value: float) -> str:
    """A config value: repr round-trips every double exactly through the plugin's strtod."""
    return "inf" if value == math.inf else repr(float(value))


def elemrd_config(params: ElemrdParams) -> dict[str, str]:
    """The ``regen_mj.elemrd`` plugin's config for an ELEMRD (docs/native.md lists the keys).

    The C1 table and the cosine ke(x) are the ones `Elemrd` identifies from the bench, so the
    plugin and the numpy law run on the same numbers; with generator tables, their ke and Fc.
    """
    from .elemrd import Elemrd  # the identification lives with the numpy law

    law = Elemrd(params)
    out = {
        "c0": config_number(params.viscous_damping),
        "yield_current": " ".join(map(config_number, law.yield_current)),
        "yield_force": " ".join(map(config_number, law.yield_force_table)),
        "max_current": config_number(params.max_current),
        "v_eps": config_number(params.sign_velocity),
        "ra": config_number(params.load_resistance),
        "r0": config_number(params.coil_resistance),
        "tau_drv": config_number(params.driver_time_constant),
        "coil_inductance": config_number(params.excitation_coil_inductance),
        "coil_resistance": config_number(params.excitation_coil_resistance),
        "supply_voltage": config_number(params.driver_supply_voltage),
        "tau_mr": config_number(params.mr_time_constant),
        "winding_inductance": config_number(params.winding_inductance),
    }
    if law.table is None:
        out.update(ke_peak=config_number(law.back_emf_peak), ke_half_period=config_number(law.back_emf_half_period),
                   cogging_peak=config_number(params.cogging_force_peak), slot_pitch=config_number(params.slot_pitch))
    else:
        out.update(table_x=" ".join(map(config_number, law.table.positions)),
                   table_ke=" ".join(map(config_number, law.table.back_emf)),
                   table_fc=" ".join(map(config_number, law.table.cogging)))
    if law.hysteretic:  # Bouc-Wen MR law (its yield_force table above is already bench-scaled)
        out.update(mr_model="bouc-wen", bw_yield_displacement=config_number(params.bouc_wen.yield_displacement),
                   bw_beta_ratio=config_number(params.bouc_wen.beta_ratio))
    if params.energy is not None:  # the self-powered loop (docs/energy.md): every EnergyParams field
        from dataclasses import fields

        out.update({f.name: config_number(getattr(params.energy, f.name)) for f in fields(params.energy)})
    return out


def plain_elemrd(spec: mujoco.MjSpec) -> None:
    """Turn the plugin actuator ``elemrd`` of ``spec`` into a force motor (ctrl = F [N], gear
    -1) and drop its plugin instance: the ELEMRD the numpy engines drive (models/corner.xml)."""
    for instance in [p for p in spec.plugins if p.name == "elemrd"]:
        spec.delete(instance)
    actuator = spec.actuator("elemrd")
    actuator.plugin.active = False
    actuator.plugin.name = ""
    actuator.ctrlrange = [-20000.0, 20000.0]


def _plain_actuators(spec: mujoco.MjSpec, car: QuarterCarParams) -> None:
    """Turn the template's plugin actuators into the ones the numpy engine drives through ctrl:
    ``elemrd`` a motor (ctrl = F [N], gear -1), ``tire`` an affine spring Kt (ctrl - z_patch)
    (ctrl = zr [m]); the plugin instances go, so the model needs no plugin library."""
    for instance in list(spec.plugins):
        spec.delete(instance)
    for name in ("elemrd", "tire"):
        actuator = spec.actuator(name)
        actuator.plugin.active = False
        actuator.plugin.name = ""
    spec.actuator("elemrd").ctrlrange = [-20000.0, 20000.0]
    tire = spec.actuator("tire")
    tire.refsite = "world_reference"
    tire.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    tire.ctrlrange = [-1000.0, 1000.0]


def build_spec(vehicle: VehicleParams, timestep: float, *, engine: str = "python") -> mujoco.MjSpec:
    """The template with the vehicle's numbers written in (uncompiled).

    ``engine="python"``: plain ``elemrd`` (ctrl = F) and ``tire`` (ctrl = zr) actuators for the
    numpy engine (`regen_mj.rollout`); ``"native"``: the template's plugin actuators with the
    vehicle's ELEMRD config (`elemrd_config`) and tire stiffness (`regen_mj.native` adds the law
    and the road).
    """
    if engine not in ENGINES:
        raise ParameterError(f"engine {engine!r}: accepted are {', '.join(ENGINES)}")
    car = vehicle.car
    spec = mujoco.MjSpec.from_file(str(model_path("quarter_car.xml")))
    if engine == "python":
        _plain_actuators(spec, car)
    else:
        if vehicle.elemrd.energy is not None:
            from .energy import leak_factor

            leak_factor(vehicle.elemrd.energy, timestep)  # a clear error, not the plugin's compile failure
        elemrd = next(p for p in spec.plugins if p.name == "elemrd")
        elemrd.config = dict(elemrd.config, **elemrd_config(vehicle.elemrd))
        spec.actuator("elemrd").ctrlrange = [0.0, vehicle.elemrd.max_current]
        tire_plugin = next(p for p in spec.plugins if p.name == "tire")
        tire_plugin.config = dict(tire_plugin.config, stiffness=config_number(car.tire_stiffness))
    spec.option.timestep = timestep
    spec.option.gravity = [0.0, 0.0, -GRAVITY]

    body = spec.body("body")
    wheel = spec.body("wheel")
    body.mass = car.sprung_mass
    wheel.mass = car.unsprung_mass

    # Static equilibrium at qpos = 0: the tire carries (ms + mt) g at deflection (ms + mt) g / Kt,
    # the suspension spring carries ms g at compression ms g / Ks (its springref).
    wheel_centre = car.wheel_radius - car.static_tire_deflection
    body.pos = [0.0, 0.0, wheel_centre + car.ride_height]
    wheel.pos = [0.0, 0.0, -car.ride_height]
    spec.site("contact_patch").pos = [0.0, 0.0, -car.wheel_radius]
    spec.geom("tire").size = [car.wheel_radius, 0.1, 0.0]
    spec.geom("rim").size = [0.6 * car.wheel_radius, 0.102, 0.0]

    suspension = spec.joint("suspension")
    suspension.stiffness = [car.spring_stiffness, 0.0, 0.0]
    suspension.springref = car.static_suspension_deflection

    tire = spec.actuator("tire")
    tire.gainprm[0] = car.tire_stiffness
    tire.biasprm[0] = 0.0
    tire.biasprm[1] = -car.tire_stiffness
    tire.biasprm[2] = 0.0
    tire.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE if car.tire_lift_off else mujoco.mjtLimited.mjLIMITED_FALSE

    if car.bump_stop:
        add_bump_stop(spec, "suspension", "bump_stop", car.stroke_limit, car.bump_stop_stiffness)
    return spec


def build_quarter_car(
    vehicle: VehicleParams | None = None,
    *,
    road: RoadProfile | None = None,
    timestep: float = 5e-4,
    engine: str = "python",
    edit: Callable[[mujoco.MjSpec], None] | None = None,
) -> QuarterCarModel:
    """Compile the quarter car for ``vehicle`` with the road heightfield of ``road``.

    Args:
      vehicle: the physical parameters (the default vehicle, `default_vehicle`, when None;
        ``VehicleParams()`` is the paper's model).
      road: profile shown as the heightfield (flat 100 m road when None). Physics never touches
        the heightfield: the tire reads the road height from the same profile each step.
      timestep: physics timestep [s], checked against the wheel-hop mode.
      engine: "python" (actuators driven through ctrl) or "native" (the plugins; `build_spec`).
      edit: called with the spec just before it is compiled (`regen_mj.native` writes the law and
        the road there).
    """
    vehicle = vehicle or default_vehicle()
    if not isinstance(vehicle, VehicleParams):
        raise ParameterError(f"vehicle = {vehicle!r}: accepted is a regen_mj.params.VehicleParams")
    check_timestep(timestep, vehicle)
    spec = build_spec(vehicle, timestep, engine=engine)
    if road is None:
        road = RoadProfile(spacing=1.0, heights=np.zeros(101), start=-50.0)
    field = hfield_data(road)
    hfield = spec.hfields[0]
    hfield.nrow, hfield.ncol = field.data.shape
    hfield.userdata = field.data.ravel()  # float32 array: no Python float per sample (memory)
    hfield.size = [field.half_length, ROAD_HALF_WIDTH, field.elevation, 0.05]
    spec.geom("road").pos = [field.x_center, 0.0, field.base]
    if edit is not None:
        edit(spec)
    model = spec.compile()

    joint = lambda n: lookup(model, mujoco.mjtObj.mjOBJ_JOINT, n)  # noqa: E731
    heave, suspension = joint("heave"), joint("suspension")
    return QuarterCarModel(
        model=model,
        vehicle=vehicle,
        heave_qpos=int(model.jnt_qposadr[heave]),
        suspension_qpos=int(model.jnt_qposadr[suspension]),
        heave_dof=int(model.jnt_dofadr[heave]),
        suspension_dof=int(model.jnt_dofadr[suspension]),
        elemrd_actuator=lookup(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "elemrd"),
        tire_actuator=lookup(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "tire"),
        carrier_mocap=int(model.body_mocapid[lookup(model, mujoco.mjtObj.mjOBJ_BODY, "carrier")]),
        keyframe=lookup(model, mujoco.mjtObj.mjOBJ_KEY, STATIC_KEYFRAME),
    )


def refill_road(model: mujoco.MjModel, road: RoadProfile) -> None:
    """Write ``road`` into the compiled model's road heightfield, as `build_quarter_car` would.

    For a new road on the same grid each episode (dm-control tasks): ``hfield_data``, the
    elevation ``hfield_size[2]`` and the road geom's position are replaced in place, so the model
    afterwards equals one compiled with ``road=road``. Physics never reads the heightfield (the
    tire reads the profile), so this only changes what is drawn; a renderer that already holds the
    heightfield must upload it again (``mujoco.mjr_uploadHField``).

    Raises ParameterError if the road's grid (sample count or extent) differs from the compiled one.
    """
    hfield = lookup(model, mujoco.mjtObj.mjOBJ_HFIELD, "road")
    geom = lookup(model, mujoco.mjtObj.mjOBJ_GEOM, "road")
    nrow, ncol = int(model.hfield_nrow[hfield]), int(model.hfield_ncol[hfield])
    field = hfield_data(road, nrow=nrow)
    half_length = float(model.hfield_size[hfield, 0])
    if field.ncol != ncol or not math.isclose(field.half_length, half_length, rel_tol=1e-12, abs_tol=1e-12) \
            or not math.isclose(field.x_center, float(model.geom_pos[geom, 0]), rel_tol=1e-12, abs_tol=1e-12):
        raise ParameterError(
            f"road of {field.ncol} samples over x = {road.start:g} to {road.end:g} m: accepted is the "
            f"compiled heightfield's grid, {ncol} samples over x = "
            f"{float(model.geom_pos[geom, 0]) - half_length:g} to {float(model.geom_pos[geom, 0]) + half_length:g} m"
        )
    start = int(model.hfield_adr[hfield])
    model.hfield_data[start:start + nrow * ncol] = field.data.ravel()
    model.hfield_size[hfield, 2] = field.elevation
    model.geom_pos[geom] = [field.x_center, 0.0, field.base]
