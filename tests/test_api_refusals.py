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


@pytest.mark.parametrize("call, match", [
    (lambda: RunConfig(duration=1e23), "accepted is at most 1e\\+11 steps"),
    (lambda: RunConfig(duration=1e308), "accepted is at most 1e\\+11 steps"),
    (lambda: RunConfig(duration=0.5, dt=1e-320), "dt = 1e-320: accepted range is a normal number"),
    (lambda: RunConfig(duration=0.5, road_spacing=1e-320), "road_spacing = 1e-320"),
    (lambda: RunConfig(duration=0.5, road="C"), "road = 'C': accepted is a regen_mj.road.RoadSpec"),
    (lambda: RunConfig(duration=0.5, seed=True), "seed = True"),
])
def test_run_config_refuses_what_would_overflow_or_hang(call, match):
    """Catches a RunConfig whose steps overflow int (duration 1e308, dt 1e-320: OverflowError) or
    that the API then spent minutes drawing a road for (duration 1e23)."""
    with pytest.raises(ParameterError, match=match):
        call()


def test_the_api_applies_the_commands_work_and_memory_bounds():
    """Catches regen_mj.run / run_batch drawing a road for a run the CLI refuses at once (a 1e6 s
    run: 238 GiB), or listing 10**12 seeds (MemoryError); also a road or sink of the wrong type."""
    from regen_mj import run, run_batch
    from regen_mj.controllers import PassiveDamper

    with pytest.raises(ParameterError, match="GiB of memory|simulation-steps"):
        run(PassiveDamper(1500.0), RunConfig(duration=1e6))
    with pytest.raises(ParameterError, match="simulation-steps"):
        run_batch(PassiveDamper(1500.0), RunConfig(duration=0.5), nsim=10**12)
    with pytest.raises(ParameterError, match="road = 'flat'"):
        run(PassiveDamper(1500.0), RunConfig(duration=0.5), road="flat")
    with pytest.raises(ParameterError, match="sink = 5"):
        run(PassiveDamper(1500.0), RunConfig(duration=0.5), sink=5)


def test_generator_table_values_are_held_to_the_plugins_bounds():
    """Catches a generator file with ke = 1e300 reaching the numpy law (OverflowError in ke^2 / R,
    a traceback from `regen-mj run --generator`): the table's values are refused with the range the
    plugin's table_ke / table_fc / table_x take (config_bounds.toml)."""
    from regen_mj.generator_table import GeneratorTable

    with pytest.raises(ParameterError, match="back_emf holds 1e\\+300: accepted range is each value -100000 to 100000"):
        GeneratorTable(positions=(-0.1, 0.0, 0.1), back_emf=(1e300, 1.0, 1.0), cogging=(0.0, 0.0, 0.0))
    with pytest.raises(ParameterError, match="cogging holds 1000000000000.0: accepted range is each value -1e\\+07 to 1e\\+07 N"):
        GeneratorTable(positions=(-0.1, 0.0, 0.1), back_emf=(1.0, 1.0, 1.0), cogging=(1e12, 0.0, 0.0))


@pytest.mark.parametrize("args, status, line", [
    (["run", "--duration", "0.5", "--html", ""], 2, "regen-mj: error: --html '': an empty path is no file or folder name"),
    (["run", "--duration", "0.5", "--json"], 4, "regen-mj: error: standard output or a file: standard output is closed"),
])
def test_cli_empty_output_and_closed_stdout_are_one_line(tmp_path, args, status, line):
    """Catches --html '' running and writing nothing with exit 0, and a closed stdout (>&-) ending
    in an AttributeError traceback (sys.stdout is None)."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-P", "-m", "regen_mj.cli", *args], cwd=tmp_path, stdin=subprocess.DEVNULL,
                          stdout=subprocess.DEVNULL if status == 2 else None, stderr=subprocess.PIPE, text=True,
                          close_fds=True, **({} if status == 2 else {"preexec_fn": lambda: __import__("os").close(1)}))
    assert done.returncode == status and done.stderr.strip().splitlines() == [line], done.stderr


@pytest.mark.parametrize("scenario", ["roll-bump", "pitch-step"])
def test_a_scenario_run_must_contain_its_event(scenario):
    """Catches a full-car scenario run that ends before its event (0.5 s after the warm-up, then the
    rears one wheelbase later): it measured a car at rest (heave 6e-16) with exit 0."""
    from regen_mj.full_car import FullCarParams
    from regen_mj.full_car_rollout import make_track_streams

    with pytest.raises(ParameterError, match=f"duration = 0.5 s: the {scenario} scenario's rear wheels are past"):
        make_track_streams(RunConfig(duration=0.5), FullCarParams(), scenario=scenario)
    make_track_streams(RunConfig(duration=2.0, warmup=0.5), FullCarParams(), scenario=scenario)


@pytest.mark.parametrize("output", [lambda n: [0.1] * (n + 2), lambda n: [[0.1] * 3] * n, lambda n: "a",
                                    lambda n: None])
@pytest.mark.parametrize("engine", ["native", "python"])
def test_a_user_controller_of_the_wrong_shape_is_refused(output, engine):
    """Catches a user controller returning n + 2 values, an (n, 3) array, a string or None failing
    inside numpy (ValueError, UFuncTypeError) on both loops."""
    from regen_mj import run

    class Bad:
        output_kind = output

        def __init__(self):
            self.output = "current"
            self.n = 0

        def reset(self, nsim, dt):
            self.n = nsim

        def __call__(self, observation):
            return Bad.output_kind(self.n)

    with pytest.raises(ParameterError, match="returned .*accepted is one real number per strut, shape \\(1,\\)"):
        run(Bad(), RunConfig(duration=0.5), engine=engine)
