"""The Python API refuses wrong types and unknown options as ParameterError naming them (the
adversarial round of issue 22: each raised a TypeError or AttributeError from inside)."""

from __future__ import annotations

import pytest

from regen_mj import RunConfig, VehicleParams, build_quarter_car, load_vehicle, run_full_car, run_full_car_batch
from regen_mj.control import make_controller
from regen_mj.errors import ParameterError


@pytest.mark.parametrize("call, match", [
    (lambda: run_full_car(None, "x"), "config = 'x'"),
    (lambda: run_full_car(None, RunConfig(duration=0.5), road="x"), "road = 'x'"),
    (lambda: run_full_car_batch(None, RunConfig(duration=0.5), params="x"), "params = 'x'"),
    (lambda: run_full_car("x", RunConfig(duration=0.5)), "controller = 'x'"),
    (lambda: make_controller("add", bogus_option=1), "option bogus_option = 1 is not one it takes"),
    (lambda: make_controller("passive", vehicle="paper"), "option vehicle = 'paper'"),
    (lambda: make_controller("lqr", vehicle="paper"), "vehicle = 'paper': accepted is a regen_mj.params.VehicleParams"),
    (lambda: make_controller(3), "controller = 3"),
    (lambda: make_controller("constant-current", current=True), "current = True A: accepted is a number"),
    (lambda: make_controller("passive", damping=True), "damping = True"),
    (lambda: VehicleParams(car="x"), "VehicleParams.car = 'x'"),
    (lambda: load_vehicle(5), "vehicle = 5"),
    (lambda: build_quarter_car("x"), "vehicle = 'x'"),
])
def test_wrong_types_are_parameter_errors(call, match):
    with pytest.raises(ParameterError, match=match):
        call()
