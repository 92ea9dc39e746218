"""Physical parameters: one frozen dataclass per physical thing, defaults from the paper.

Every number the simulator uses starts here (or in a TOML file loaded through here) and flows
to the MJCF model, the ELEMRD law, the road generator and the analysis from these objects.
Fields carry SI units in their comments; construction validates ranges and names the field.

Sources: Wei et al., World Electric Vehicle Journal 2025, 16(8), 455: Table 7 (quarter car),
section 3.5 (bench record of the prototype), Table 1 and Table 5 (generator), Table 6 (road).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ParameterError  # re-exported: ``regen_mj.params.ParameterError`` stays valid
from .files import read_toml  # re-exported: ``regen_mj.params.read_toml`` stays valid
from .generator_table import GeneratorTable  # re-exported: ``regen_mj.params.GeneratorTable`` stays valid

GRAVITY = 9.81
"""Gravitational acceleration [m/s^2], MuJoCo's default, used by the model and by the theory."""


def _check_positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                and math.isfinite(value) and value > 0):
            raise ParameterError(
                f"{type(obj).__name__}.{name} = {value!r}: accepted range is a finite number > 0"
            )


def _check_nonnegative(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                and math.isfinite(value) and value >= 0):
            raise ParameterError(
                f"{type(obj).__name__}.{name} = {value!r}: accepted range is a finite number >= 0"
            )


@dataclass(frozen=True)
class QuarterCarParams:
    """Quarter-car mechanics (paper Table 7). Geometry fields only place the visual model."""

    sprung_mass: float = 360.0  # ms [kg]
    unsprung_mass: float = 40.0  # mt [kg]
    spring_stiffness: float = 19000.0  # Ks [N/m]
    tire_stiffness: float = 200000.0  # Kt [N/m]
    passive_damping: float = 1500.0  # reference passive damper [N s/m]
    stroke_limit: float = 0.04  # |zs - zt| before the bump stop [m]
    bump_stop: bool = False  # the paper's model has none
    bump_stop_stiffness: float = 2.0e5  # linear bump-stop rate beyond the stroke limit [N/m]
    tire_lift_off: bool = True  # tire pushes only (force >= 0)
    wheel_radius: float = 0.3  # visual and contact-patch offset [m]
    ride_height: float = 0.35  # wheel centre to body reference point at equilibrium [m]

    def __post_init__(self) -> None:
        _check_positive(
            self,
            "sprung_mass",
            "unsprung_mass",
            "spring_stiffness",
            "tire_stiffness",
            "stroke_limit",
            "bump_stop_stiffness",
            "wheel_radius",
            "ride_height",
        )
        _check_nonnegative(self, "passive_damping")

    @property
    def static_tire_load(self) -> float:
        """(ms + mt) g [N]."""
        return (self.sprung_mass + self.unsprung_mass) * GRAVITY

    @property
    def static_suspension_deflection(self) -> float:
        """ms g / Ks [m], the spring's compression at static equilibrium."""
        return self.sprung_mass * GRAVITY / self.spring_stiffness

    @property
    def static_tire_deflection(self) -> float:
        """(ms + mt) g / Kt [m], the tire's compression at static equilibrium."""
        return self.static_tire_load / self.tire_stiffness


@dataclass(frozen=True)
class BenchRecord:
    """What the prototype's bench tests measured (paper section 3.5): the ELEMRD's calibration data.

    The ELEMRD law identifies its MR yield force C1(I) and its back-EMF curve ke(x) from these
    measurements (see `regen_mj.elemrd`); they are device data, in the same sense as a
    datasheet, not simulation results.
    """

    damping_frequency: float = 8.3  # QC/T 491-2018 damping test [Hz]
    damping_amplitude: float = 0.010  # [m]
    damping_current: tuple[float, ...] = (0.0, 0.5, 1.0, 1.5)  # [A]
    damping_peak_force: tuple[float, ...] = (81.0, 249.0, 784.0, 1415.0)  # [N]
    emf_frequency: float = 5.0  # open-circuit regeneration test [Hz]
    emf_amplitude: tuple[float, ...] = (0.005, 0.010)  # [m]
    emf_rms: tuple[float, ...] = (11.3, 20.7)  # induced voltage RMS [V]

    def __post_init__(self) -> None:
        _check_positive(self, "damping_frequency", "damping_amplitude", "emf_frequency")
        if len(self.damping_current) != len(self.damping_peak_force) or len(self.damping_current) < 2:
            raise ParameterError(
                "BenchRecord.damping_current and damping_peak_force: need equal lengths >= 2, got "
                f"{len(self.damping_current)} and {len(self.damping_peak_force)}"
            )
        if list(self.damping_current) != sorted(set(self.damping_current)):
            raise ParameterError(
                f"BenchRecord.damping_current = {self.damping_current!r}: must be strictly increasing"
            )
        if len(self.emf_amplitude) != 2 or len(self.emf_rms) != 2:
            raise ParameterError(
                "BenchRecord.emf_amplitude and emf_rms: need exactly two points (the ke(x) shape "
                f"has two parameters), got {len(self.emf_amplitude)} and {len(self.emf_rms)}"
            )


MR_MODELS = ("bingham", "bouc-wen")
"""Laws of the MR damper's adjustable force (docs/elemrd.md, "MR hysteresis: Bouc-Wen")."""


@dataclass(frozen=True)
class BoucWenParams:
    """Shape of the Bouc-Wen MR law (``ElemrdParams.mr_model = "bouc-wen"``), in normalised form.

    F_MR = y w, w' = (v / x_y) (1 - |w| (gamma_hat sgn(v w) + beta_hat)), |w| <= 1: the Bouc-Wen
    hysteresis with exponent n = 1 (its update over a step is then exact, regen_mj.elemrd), where
    beta_hat = beta / (beta + gamma), gamma_hat = 1 - beta_hat, x_y = z0 / A = 1 / (beta + gamma).
    The force amplitude y = alpha z0 is the MR yield force, scaled from the bench (regen_mj.elemrd).
    Defaults: beta = gamma = 300 1/m, A = 1.2, n = 1 of a large-scale (civil) simple Bouc-Wen MR damper
    model as used for the large-scale MR damper in the seismic benchmark literature (docs/elemrd.md).
    """

    yield_displacement: float = 1.0 / 600.0  # x_y = 1 / (beta + gamma): stroke over which w yields [m]
    beta_ratio: float = 0.5  # beta / (beta + gamma), in [0, 1): 0.5 = beta = gamma (linear unloading)

    def __post_init__(self) -> None:
        _check_positive(self, "yield_displacement")
        b = self.beta_ratio
        if not (isinstance(b, (int, float)) and not isinstance(b, bool) and 0 <= b < 1):
            raise ParameterError(
                f"BoucWenParams.beta_ratio = {b!r}: accepted range is 0 <= beta / (beta + gamma) < 1 "
                "(1 would freeze w at saturation on unloading)")


MAX_STORE_ENERGY = 1.0e9  # [J], C V_max^2 / 2 (EnergyParams: a step's energy must stay resolved)
MAX_STORE_ESR = 100.0  # [ohm]


@dataclass(frozen=True)
class EnergyParams:
    """The self-powered loop of one ELEMRD (docs/energy.md): winding -> diode bridge -> DC-DC
    converter -> supercapacitor -> MR coil driver. Values: the shipped ``self-powered`` vehicle
    (each with its source or estimate there); the defaults here are the same numbers.

    The converter emulates a resistor: it presents the rectified generator its ELEMRD's
    ``load_resistance`` Ra (one parameter, one place), so with an ideal bridge the winding sees
    R0 + Ra as without the loop. ``math.inf`` is allowed for ``store_leakage_resistance``.
    """

    rectifier_forward_voltage: float = 0.45  # V_d, one diode of the bridge (two conduct) [V]
    converter_efficiency: float = 0.85  # eta_c, output / input energy of the DC-DC stage [-]
    driver_efficiency: float = 0.90  # eta_d, coil driver (and its rail regulator) [-]
    store_capacitance: float = 10.0  # C, supercapacitor module [F]
    store_esr: float = 0.02  # equivalent series resistance [ohm]
    store_leakage_resistance: float = 1.0e5  # self-discharge, V^2 / R_leak [ohm]; inf: none
    store_voltage_min: float = 6.0  # V_min, the driver's undervoltage lockout: usable floor [V]
    store_voltage_max: float = 16.0  # V_max, rated voltage; a shunt dumps what would exceed it [V]
    store_initial_voltage: float = 6.0  # at the start of a run [V]; V_min: an empty store

    def __post_init__(self) -> None:
        _check_nonnegative(self, "rectifier_forward_voltage", "store_esr")
        # V_min > 0: the floor keeps the store's energy, hence its voltage, positive under any draw.
        _check_positive(self, "store_capacitance", "store_voltage_min", "store_voltage_max",
                        "store_initial_voltage")
        for name in ("converter_efficiency", "driver_efficiency"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and 0 < value <= 1):
                raise ParameterError(f"EnergyParams.{name} = {value!r}: accepted range is 0 < value <= 1")
        # The store's energy C V^2 / 2 is one float64, and a step's few millijoules must stay far
        # above its rounding: at C = 1e16 F one ulp was 32 J, and the loop ran on with a balance
        # error of 1e-15 and a wrong self-powered fraction. At the bound one ulp is about 1e-7 J.
        # (A vehicle module holds kJ: 10 F at 16 V is 1.3 kJ.) ESR: milliohms to an ohm in
        # supercapacitors; far above that the part is not one, and the value is a typo.
        full = 0.5 * self.store_capacitance * self.store_voltage_max**2
        if not full <= MAX_STORE_ENERGY:
            raise ParameterError(
                f"EnergyParams.store_capacitance = {self.store_capacitance!r} F at store_voltage_max = "
                f"{self.store_voltage_max!r} V holds {full:.3g} J: accepted range is C V_max^2 / 2 <= "
                f"{MAX_STORE_ENERGY:g} J")
        if not self.store_esr <= MAX_STORE_ESR:
            raise ParameterError(f"EnergyParams.store_esr = {self.store_esr!r}: accepted range is 0 to "
                                 f"{MAX_STORE_ESR:g} ohm")
        leak = self.store_leakage_resistance
        if not (isinstance(leak, (int, float)) and not isinstance(leak, bool) and leak > 0
                and not math.isnan(leak)):
            raise ParameterError(
                f"EnergyParams.store_leakage_resistance = {leak!r}: accepted range is > 0 ohm (inf: none)")
        if not self.store_voltage_min < self.store_voltage_max:
            raise ParameterError(
                f"EnergyParams.store_voltage_min = {self.store_voltage_min!r}: accepted range is below "
                f"store_voltage_max = {self.store_voltage_max!r} V")
        if not self.store_initial_voltage <= self.store_voltage_max:
            raise ParameterError(
                f"EnergyParams.store_initial_voltage = {self.store_initial_voltage!r}: accepted range is "
                f"0 < V <= store_voltage_max = {self.store_voltage_max!r} V")


@dataclass(frozen=True)
class ElemrdParams:
    """ELEMRD: MR damper (Bingham) + tubular linear generator (paper Table 7, sections 3.5, 4.1)."""

    viscous_damping: float = 156.0  # C0, MR damper at 0 A [N s/m]
    coil_resistance: float = 11.5  # R0, generator winding [ohm]
    load_resistance: float = 11.5  # Ra, external load [ohm]; math.inf for an open circuit
    excitation_coil_resistance: float = 1.5  # MR excitation coil [ohm]
    max_current: float = 1.5  # MR excitation current limit [A]
    cogging_force_peak: float = 18.6  # optimised generator, Table 5 [N]
    slot_pitch: float = 0.0333  # tau_s, Table 1: cogging period [m]
    sign_velocity: float = 0.02  # width of the regularised sign: tanh(v / sign_velocity) [m/s]
    # Damper dynamics (docs/elemrd.md, "Damper dynamics"); every default 0 = the paper's
    # instantaneous law. The coil current follows the command through a current driver:
    excitation_coil_inductance: float = 0.0  # L_c, MR excitation coil [H]; 0 = no voltage limit
    driver_supply_voltage: float = 12.0  # V_s, the coil driver's supply (+-V_s across the coil) [V]
    driver_time_constant: float = 0.0  # tau_drv, the driver's current loop (first order) [s]
    mr_time_constant: float = 0.0  # tau_mr, MR yield force behind C1(I_coil): fluid and eddy currents [s]
    winding_inductance: float = 0.0  # L_g, generator winding; tau_g = L_g / (Ra + R0) [H]
    bench: BenchRecord = field(default_factory=BenchRecord)
    # MR law: "bingham" (the paper's, y tanh(v / sign_velocity)) or "bouc-wen" (hysteretic, y w
    # with the state w of `bouc_wen`; docs/elemrd.md "MR hysteresis: Bouc-Wen").
    mr_model: str = "bingham"
    bouc_wen: BoucWenParams = field(default_factory=BoucWenParams)
    # ke(x) and F_c(x) tables from a generator design (`regen-mj run --generator FILE`); None:
    # the analytic law fitted to the bench (cosine ke, sinusoidal cogging of cogging_force_peak).
    generator: GeneratorTable | None = None
    # The self-powered loop ([elemrd.energy], docs/energy.md); None: the coil runs off the vehicle.
    energy: EnergyParams | None = None

    def __post_init__(self) -> None:
        if self.energy is not None and not isinstance(self.energy, EnergyParams):
            raise ParameterError(
                f"ElemrdParams.energy = {self.energy!r}: accepted is an EnergyParams or None")
        if self.mr_model not in MR_MODELS:
            raise ParameterError(
                f"ElemrdParams.mr_model = {self.mr_model!r}: accepted are {', '.join(MR_MODELS)}")
        if not isinstance(self.bouc_wen, BoucWenParams):
            raise ParameterError(
                f"ElemrdParams.bouc_wen = {self.bouc_wen!r}: accepted is a BoucWenParams")
        if self.generator is not None and not isinstance(self.generator, GeneratorTable):
            raise ParameterError(
                f"ElemrdParams.generator = {self.generator!r}: accepted is a GeneratorTable or None")
        _check_positive(
            self, "coil_resistance", "excitation_coil_resistance", "max_current", "slot_pitch",
            "sign_velocity",
        )
        _check_nonnegative(self, "viscous_damping", "cogging_force_peak", "mr_time_constant",
                           "excitation_coil_inductance", "driver_time_constant", "winding_inductance")
        _check_positive(self, "driver_supply_voltage")
        if self.driver_supply_voltage <= self.max_current * self.excitation_coil_resistance:
            raise ParameterError(
                f"ElemrdParams.driver_supply_voltage = {self.driver_supply_voltage!r}: accepted range "
                f"is above max_current * excitation_coil_resistance = "
                f"{self.max_current * self.excitation_coil_resistance:g} V (the driver must hold I_max)")
        ra = self.load_resistance
        if not (isinstance(ra, (int, float)) and ra > 0 and not math.isnan(ra)):
            raise ParameterError(
                f"ElemrdParams.load_resistance = {ra!r}: accepted range is > 0 ohm (inf = open circuit)"
            )
        if self.max_current > max(self.bench.damping_current):
            raise ParameterError(
                f"ElemrdParams.max_current = {self.max_current!r}: accepted range is up to the "
                f"highest bench current, {max(self.bench.damping_current)} A (C1(I) is not "
                "extrapolated)"
            )

    def with_load(self, load_resistance: float) -> ElemrdParams:
        """A copy with another external load Ra [ohm] (math.inf: open circuit)."""
        return dataclasses.replace(self, load_resistance=load_resistance)


@dataclass(frozen=True)
class VehicleParams:
    """Everything physical about one quarter-car vehicle: mechanics plus its ELEMRD."""

    car: QuarterCarParams = field(default_factory=QuarterCarParams)
    elemrd: ElemrdParams = field(default_factory=ElemrdParams)

    def __post_init__(self) -> None:
        for name, cls in (("car", QuarterCarParams), ("elemrd", ElemrdParams)):
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(f"VehicleParams.{name} = {getattr(self, name)!r}: accepted is a "
                                     f"regen_mj.params.{cls.__name__}")
        table = self.elemrd.generator
        limit = self.car.stroke_limit
        if table is not None and not (table.positions[0] <= -limit and table.positions[-1] >= limit):
            origin = f" from {table.source!r}" if table.source else ""
            raise ParameterError(
                f"generator table{origin} spans x = {table.positions[0]:g} to {table.positions[-1]:g} m: "
                f"accepted is a span covering the stroke to the bump stop, +-{limit:g} m "
                "(QuarterCarParams.stroke_limit)")


def _generator_table(value: Any, where: str, base: Path | None) -> GeneratorTable:
    """[elemrd] generator: a shipped generator name (``"initial"``), a generator file's path
    (relative to the vehicle file's folder ``base``), or an inline table of positions/back_emf/cogging."""
    if isinstance(value, str):
        from .generator.tables import load_generator
        from .presets import is_name

        path = Path(value)
        if not is_name(value) and not path.is_absolute() and base is not None:
            path = base / path
        return load_generator(value if is_name(value) else path)
    return _build(GeneratorTable, value, f"{where}.generator")


def _build(cls: type, table: Any, where: str, base: Path | None = None) -> Any:
    if not isinstance(table, dict):
        raise ParameterError(f"{where}: expected a table of keys, got {table!r}")
    names = {f.name: f for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in table.items():
        if key not in names:
            raise ParameterError(
                f"{where}: unknown key {key!r}; accepted keys are {sorted(names)}"
            )
        if key == "bench":
            kwargs[key] = _build(BenchRecord, value, f"{where}.bench")
        elif key == "energy" and cls is ElemrdParams:
            kwargs[key] = _build(EnergyParams, value, f"{where}.energy")
        elif key == "bouc_wen" and cls is ElemrdParams:
            kwargs[key] = _build(BoucWenParams, value, f"{where}.bouc_wen")
        elif key == "generator" and cls is ElemrdParams:
            kwargs[key] = _generator_table(value, where, base)
        elif isinstance(value, list):
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
                raise ParameterError(f"{where}.{key} = {value!r}: accepted is a list of numbers")
            kwargs[key] = tuple(float(v) for v in value)
        elif key in ("load_resistance", "store_leakage_resistance") and isinstance(value, str) \
                and value.lower() in ("inf", "open"):
            kwargs[key] = math.inf
        else:
            _check_type(names[key], value, f"{where}.{key}")
            kwargs[key] = value
    return cls(**kwargs)


def _check_type(f: dataclasses.Field, value: Any, where: str) -> None:
    """A parameter file is typed by the field's default: booleans only for boolean fields
    (``bump_stop = "false"`` would count as true), numbers only for numeric ones
    (``sprung_mass = true`` would be a 1 kg body)."""
    default = f.default
    if isinstance(default, str) and not isinstance(value, str):
        raise ParameterError(f"{where} = {value!r}: accepted is a string")
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParameterError(f"{where} = {value!r}: accepted is true or false")
    elif isinstance(default, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{where} = {value!r}: accepted is a number")


_BASE_DEPTH = 8  # a chain of base files longer than this is taken for a cycle


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``over``'s keys on top; tables merge key by key, other values replace."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def vehicle_table(path: str | Path, _depth: int = 0) -> dict[str, Any]:
    """The tables of a vehicle file with its ``base`` resolved: ``base = "default"`` (a shipped
    name, or a path relative to the file) starts from that vehicle's tables and this file's keys
    override them key by key, so a derived vehicle cannot drift from its base. A relative
    ``[elemrd] generator`` path of a base file stays relative to that base file."""
    from .presets import is_name, resolve

    path = resolve("vehicle", path)
    table = read_toml(path)
    unknown = set(table) - {"car", "elemrd", "base"}
    if unknown:
        raise ParameterError(
            f"parameter file {str(path)!r}: unknown table(s) {sorted(unknown)}; accepted are "
            "['base', 'car', 'elemrd']"
        )
    if "base" not in table:
        return table
    base = table.pop("base")
    if not isinstance(base, str) or not base:
        raise ParameterError(f"parameter file {str(path)!r}: base = {base!r}: accepted is a vehicle name or path")
    if _depth >= _BASE_DEPTH:
        raise ParameterError(
            f"parameter file {str(path)!r}: base = {base!r}: more than {_BASE_DEPTH} base files in a chain "
            "(a cycle?)")
    base_path = base if is_name(base) or Path(base).is_absolute() else str(path.parent / base)
    parent = vehicle_table(base_path, _depth + 1)
    parent_folder = resolve("vehicle", base_path).parent
    generator = parent.get("elemrd", {}).get("generator")
    if isinstance(generator, str) and not is_name(generator) and not Path(generator).is_absolute():
        parent["elemrd"]["generator"] = str(parent_folder / generator)
    return _merge(parent, table)


def load_vehicle(path: str | Path) -> VehicleParams:
    """Read a TOML file with optional tables [car], [elemrd], [elemrd.bench], [elemrd.energy] and
    [elemrd.bouc_wen], and an optional ``base`` vehicle it derives from (`vehicle_table`).

    ``path`` may also name a shipped vehicle (``"paper"``, ``"default"``; `regen_mj.presets`).
    Missing keys keep the paper's defaults. Raises ParameterError naming the file and key on any
    unknown key, bad value or TOML syntax error.
    """
    from .presets import resolve

    if not isinstance(path, (str, Path)):
        raise ParameterError(f"vehicle = {path!r}: accepted is a shipped vehicle's name or a TOML file's path")
    path = resolve("vehicle", path)
    table = vehicle_table(path)
    try:
        car = _build(QuarterCarParams, table.get("car", {}), f"{path}:[car]")
        elemrd = _build(ElemrdParams, table.get("elemrd", {}), f"{path}:[elemrd]", path.parent)
        return VehicleParams(car=car, elemrd=elemrd)
    except (TypeError, ValueError) as exc:  # ParameterError is a ValueError: add the file name
        message = str(exc)
        if str(path) not in message:
            message = f"parameter file {str(path)!r}: {message}"
        raise ParameterError(message) from None


DEFAULT_VEHICLE = "default"
"""The shipped vehicle `default_vehicle` reads: the paper's car with damper dynamics and bump stops."""


def default_vehicle() -> VehicleParams:
    """The default vehicle (shipped ``default``: the paper's car with realistic damper dynamics,
    bump stops and the FEM generator tables; docs/elemrd.md). What every engine, task and command
    uses when no vehicle is given. ``VehicleParams()`` (equally ``load_vehicle("paper")``) is the
    paper's model as printed."""
    return _default_vehicle_cached()


@functools.lru_cache(maxsize=1)
def _default_vehicle_cached() -> VehicleParams:
    return load_vehicle(DEFAULT_VEHICLE)


def elemrd_params_for_load(load: str | float, base: ElemrdParams | None = None) -> ElemrdParams:
    """ELEMRD parameters for a load given as "open", "matched" (Ra = R0) or ohms."""
    base = base or ElemrdParams()
    if isinstance(load, str):
        key = load.strip().lower()
        if key == "open":
            return base.with_load(math.inf)
        if key == "matched":
            return base.with_load(base.coil_resistance)
        try:
            load = float(key)
        except ValueError:
            raise ParameterError(f"load {load!r}: accepted are open, matched or a resistance > 0 ohm") from None
    if not (load > 0):
        raise ParameterError(f"load {load!r}: accepted are open, matched or a resistance > 0 ohm")
    return base.with_load(float(load))
