"""One bounds table for the plugins' configs (regen_mj/plugin/config_bounds.toml).

* every numeric config key the C init reads has a bound, and every bound is a key it reads;
* for every key, values outside its range (below, above, NaN, subnormal, inf where not taken,
  a fraction where whole) are refused by the compiled plugin and by the Python check, with the
  same one message naming the key, the parameter and the range; the shipped vehicles pass both;
* a road header whose counts overflow int no longer compiles (it read outside the numeric).
"""

from __future__ import annotations

import dataclasses
import math
import re

import mujoco
import pytest

from regen_mj import native
from regen_mj.errors import ParameterError
from regen_mj.model import build_spec
from regen_mj.params import VehicleParams, default_vehicle, load_vehicle
from regen_mj.plugin import bounds
from regen_mj.plugin.bounds import Bound, bounds as table, check_config, message

ENERGY_KEYS = {"rectifier_forward_voltage", "converter_efficiency", "driver_efficiency", "store_capacitance",
               "store_esr", "store_leakage_resistance", "store_voltage_min", "store_voltage_max",
               "store_initial_voltage"}
ANALYTIC_KEYS = {"ke_peak", "ke_half_period", "cogging_peak", "slot_pitch"}
TABLE_KEYS = {"table_x", "table_ke", "table_fc"}


def _spec(key: str) -> mujoco.MjSpec:
    """A native quarter car whose init reads ``key`` (the right vehicle for it)."""
    if key in ENERGY_KEYS:
        vehicle = load_vehicle("self-powered")
    elif key in TABLE_KEYS:
        vehicle = default_vehicle()
        assert default_vehicle().elemrd.generator is not None
    else:
        vehicle = VehicleParams()  # the paper's analytic generator
    spec = build_spec(vehicle, 5e-4, engine="native")
    elemrd = next(p for p in spec.plugins if p.name == "elemrd")
    if key.startswith("bw_"):
        elemrd.config = dict(elemrd.config, mr_model="bouc-wen", bw_yield_displacement="0.001", bw_beta_ratio="0.5")
    return spec


def _set(spec: mujoco.MjSpec, bound: Bound, text: str) -> None:
    plugin = next(p for p in spec.plugins if p.name == bound.plugin)
    plugin.config = dict(plugin.config, **{bound.key: text})


def _outside(bound: Bound) -> list[str]:
    """Values the bound refuses, as config text."""
    values = ["nan", "1e-320"]
    if math.isfinite(bound.low):
        values.append(repr(bound.low - max(1.0, abs(bound.low))) if not bound.low_open else repr(bound.low))
    values.append(repr(bound.high) if bound.high_open else repr(bound.high * 10 + 1))
    if not bound.inf:
        values.append("inf")
    if bound.integer:
        values.append("0.5")
    values.append("-inf")
    return values


def test_every_key_the_plugin_reads_has_one_bound():
    """Catches a numeric key added to elemrd.c without a range in the table (it would take any
    double again) or a stale bound for a key the plugin no longer reads."""
    from conftest import REPO  # the installed package ships no C source: read the checkout's

    source = "\n".join(p.read_text() for p in sorted((REPO / "regen_mj" / "plugin").glob("*.c")))
    read = set(re.findall(r'read_(?:number|list)\(m, \w+, "(\w+)"', source))
    read |= set(re.findall(r'energy_number\(m, instance, "(\w+)"', source))
    assert read == set(table()), (read ^ set(table()))


@pytest.mark.parametrize("key", sorted(table()))
def test_plugin_and_python_refuse_the_same_values_in_the_same_words(key):
    """Catches the plugin stepping a config Python refuses (or the reverse): tire stiffness
    1e-320, ke_peak 1e308, metric_start_step -1 and the like compiled and gave NaN or
    meaningless states. Each value outside the bound fails compile with the table's message, and
    `check_config` raises ParameterError with the same text."""
    bound = table()[key]
    for text in _outside(bound):
        value = f"1 {text}" if bound.list else text  # a list: one bad element is enough
        spec = _spec(key)
        _set(spec, bound, value)
        with pytest.raises(ValueError, match="plugin->init failed") as failure:
            spec.compile()  # MuJoCo's compile error carries the plugin's warnings, line by line
        expected = message(bound, value)
        assert expected in str(failure.value).splitlines(), (key, value, str(failure.value))
        with pytest.raises(ParameterError) as error:
            check_config({key: value})
        assert str(error.value) == expected


@pytest.mark.parametrize("vehicle", ["default", "paper", "self-powered"])
def test_shipped_vehicles_pass_both_sides(vehicle):
    """Catches a bound too tight for a vehicle we ship: every config the native builder writes for
    it passes the Python check and compiles."""
    params = load_vehicle(vehicle)
    config = native.RunConfig(duration=1.0)
    road = native.make_road(config)
    for law in ("passive", "lqr", "pid"):
        native.build_native_quarter_car(params, [road], config.speed, config.dt, law, True, 10)


def test_python_builder_refuses_before_compile():
    """Catches a value outside the table reaching MuJoCo from the Python side (its message would
    be MuJoCo's "plugin->init failed"): a speed of 1e4 m/s is refused as the tire's bound."""
    vehicle = default_vehicle()
    config = native.RunConfig(duration=1.0)
    with pytest.raises(ParameterError, match=r"regen_mj.tire: config speed = '10000.0' \(RunConfig.speed\)"):
        native.build_native_quarter_car(vehicle, [native.make_road(config)], 1e4, config.dt, "passive")


@pytest.mark.parametrize("header", [(65537.0, 65536.0), (1e300, 1.0), (2.5, 1.0), (2.0, -1.0)])
def test_road_header_counts_cannot_overflow(header):
    """Catches the tire's header check in int arithmetic: nx nroads = 65537 x 65536 wrapped, the
    model compiled, and stepping read outside the numeric (qpos -3 m, then SIGSEGV)."""
    spec = build_spec(VehicleParams(), 5e-4, engine="native")
    numeric = next(n for n in spec.numerics if n.name == native.ROAD_NUMERIC)
    # As many heights as the wrapped int product says (65537 x 65536 = 65536 mod 2^32): the old
    # check passed exactly this numeric.
    wrapped = int(header[0]) * int(header[1]) % 2**32 if header == (65537.0, 65536.0) else 2
    numeric.data = [0.0, 0.1, *header, *([0.0] * wrapped)]
    numeric.size = len(numeric.data)
    with pytest.raises(ValueError, match="plugin->init failed") as failure:
        spec.compile()
    assert "does not match its" in str(failure.value)


def test_bound_words():
    """Catches the range text losing its open ends or inf (the message a user reads)."""
    ra = table()["ra"]
    assert ra.text() == "accepted range is above 0 to 1e+09 ohm, or inf"
    assert dataclasses.replace(ra, inf=False).accepts(math.inf) is False
    assert table()["metric_start_step"].accepts(3.5) is False


@pytest.mark.parametrize("coil_resistance", [None, "0"])
def test_self_powered_loop_needs_a_coil_resistance(coil_resistance):
    """Catches a hand-written self-powered config without coil_resistance (or 0) compiling and
    giving NaN forces from the first step (the driver's quadratic in I divides by it)."""
    from regen_mj.model import elemrd_config

    spec = build_spec(VehicleParams(), 5e-4, engine="native")
    elemrd = next(p for p in spec.plugins if p.name == "elemrd")
    config = dict(elemrd.config, **elemrd_config(load_vehicle("self-powered").elemrd))
    config.pop("coil_resistance")
    if coil_resistance is not None:
        config["coil_resistance"] = coil_resistance
    config.pop("coil_inductance")  # else the coil's own check (inductance needs a resistance) speaks first
    elemrd.config = config
    with pytest.raises(ValueError, match="self-powered loop .* needs coil_resistance > 0"):
        spec.compile()


@pytest.mark.parametrize("text, accepted", [
    ("1000", True), (" 1e3 ", True), ("+1.5e2", True), (".5e3", True), ("1.", True),
    ("1_0", False), ("0x10", False), ("1e3\t", False), ("\u0663", False), ("1e", False), ("--1", False),
    ("abc", False), ("1 2", False),
])
def test_both_sides_parse_the_same_numbers(text, accepted):
    """Catches the C reading a number Python refuses or the reverse (review: strtod took "0x10",
    Python's float took "1_0", a tab and Arabic-Indic digits): tire stiffness ``text`` compiles
    exactly when `check_config` passes it."""
    spec = build_spec(VehicleParams(), 5e-4, engine="native")
    _set(spec, table()["stiffness"], text)
    python_accepts = bounds.refusal("stiffness", text) is None
    try:
        spec.compile()
        c_accepts = True
    except ValueError:
        c_accepts = False
    assert python_accepts == c_accepts == accepted, (python_accepts, c_accepts)


@pytest.mark.parametrize("text, accepted", [("0 0.5 1.5", True), ("0, 0.5,\t1.5", True), ("0 1_0 2", False),
                                            ("0 0x1 2", False), ("0 0.5\r1.5", False)])
def test_both_sides_parse_the_same_lists(text, accepted):
    """The same for a list key (yield_current: its separators are space, tab, newline, comma)."""
    python_accepts = bounds.refusal("yield_current", text) is None
    assert python_accepts == accepted
    if not accepted:
        spec = build_spec(VehicleParams(), 5e-4, engine="native")
        _set(spec, table()["yield_current"], text)
        with pytest.raises(ValueError, match="config yield_current"):
            spec.compile()
