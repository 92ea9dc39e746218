"""meshcat replays: the scene equals the compiled model, poses equal the run, the HTML draws in a
real browser (headless Chromium) with no console output, and the live server binds 127.0.0.1 only."""

from __future__ import annotations

import base64
import os
import re
import shutil
import subprocess
import tempfile
import urllib.request
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import assert_view_serves_and_ends_on_ctrl_c
import umsgpack

from regen_mj.controllers import ConstantCurrent
from regen_mj import RunConfig, build_quarter_car, run
from regen_mj.cli import main
from regen_mj.viz import Replay, scene_from_model, serve, static_html, write_html
from regen_mj.viz.scene import PoseSampler

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
REQUIRE_BROWSER = os.environ.get("REGEN_MJ_REQUIRE_BROWSER") == "1"
CONFIG = RunConfig(duration=1.0, warmup=0.2, seed=2)

# Chromium's WebGL notices when a screenshot reads the canvas back: performance hints, not errors.
BENIGN_CONSOLE = re.compile(r"GL Driver Message \(OpenGL, Performance")


@pytest.fixture(scope="module")
def replay():
    rec = Replay(fps=30)
    result = run(ConstantCurrent(0.6), CONFIG, record=True, sink=rec)
    return rec, result


# -- scene from the model ------------------------------------------------------------------------
def test_scene_is_the_compiled_model():
    """Every visible geom appears with the model's sizes; the road mesh is the hfield exactly."""
    qcm = build_quarter_car()
    model = qcm.model
    scene = scene_from_model(model)
    prims = {p.name: p for p in scene.primitives}
    geom = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
    np.testing.assert_array_equal(prims["body_shell"].size, 2 * model.geom_size[geom("body_shell")])
    tire = model.geom_size[geom("tire")]
    assert prims["tire"].size == (tire[0], 2 * tire[1]) and prims["tire"].body == "wheel"
    np.testing.assert_array_equal(prims["tire"].quat, model.geom_quat[geom("tire")])
    road = prims["road"]
    hid = int(model.geom_dataid[geom("road")])
    nrow, ncol = model.hfield_nrow[hid], model.hfield_ncol[hid]
    data = model.hfield_data[model.hfield_adr[hid]:model.hfield_adr[hid] + nrow * ncol]
    assert road.vertices.shape == (nrow * ncol, 3) and road.faces.shape == (2 * (nrow - 1) * (ncol - 1), 3)
    np.testing.assert_allclose(road.vertices[:, 2], model.hfield_size[hid][2] * data, rtol=0, atol=1e-15)
    assert road.vertices[:, 0].min() == -model.hfield_size[hid][0]
    # The ELEMRD strut replaces the model's own ELEMRD geoms, at their sideways offset.
    assert [s.name for s in scene.struts] == ["elemrd"]
    strut = scene.struts[0]
    assert (strut.upper_body, strut.lower_body) == ("body", "wheel")
    np.testing.assert_allclose(strut.upper_anchor, [0.0, -0.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(strut.lower_anchor, [0.0, -0.2, 0.0], atol=1e-12)
    assert strut.length == pytest.approx(-model.body_pos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "wheel")][2])
    assert "elemrd_rod" not in prims and "elemrd_cylinder" not in prims
    assert scene.bodies == ("body", "wheel") and set(scene.static_poses) == {"world"}
    assert scene.camera.body == "carrier"


FOUR_CORNERS = """
<mujoco>
  <asset><mesh name="tri" vertex="0 0 0  1 0 0  0 1 0  0 0 1"/></asset>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 1" rgba="0.5 0.5 0.5 1"/>
    <geom name="hidden" type="box" size="1 1 1" group="3"/>
    <body name="carrier" mocap="true">
      <body name="chassis" pos="0 0 0.6">
        <joint name="heave" type="slide" axis="0 0 1"/>
        <geom name="shell" type="ellipsoid" size="1.2 0.6 0.2" mass="1000"/>
        <geom name="antenna" type="capsule" size="0.01 0.1" pos="0 0 0.4" mass="0.1"/>
        <geom name="badge" type="mesh" mesh="tri" mass="0.1"/>
        {corners}
      </body>
    </body>
  </worldbody>
  <actuator>{actuators}</actuator>
</mujoco>
"""
CORNER = """
        <body name="{p}_wheel" pos="{x} {y} -0.3">
          <joint name="{p}_suspension" type="slide" axis="0 0 -1"/>
          <geom name="{p}_tire" type="cylinder" size="0.3 0.1" euler="1.5708 0 0" mass="40"/>
          <geom name="{p}_hub" type="sphere" size="0.05" mass="1"/>
        </body>"""


def test_full_car_shows_up_without_new_code():
    """Four prefixed corners give four struts; every geom type becomes primitives; group 3 is hidden."""
    corners = {"fl": (1.2, 0.8), "fr": (1.2, -0.8), "rl": (-1.2, 0.8), "rr": (-1.2, -0.8)}
    xml = FOUR_CORNERS.format(
        corners="".join(CORNER.format(p=p, x=x, y=y) for p, (x, y) in corners.items()),
        actuators="".join(f'<general name="{p}_elemrd" joint="{p}_suspension"/>' for p in corners),
    )
    model = mujoco.MjModel.from_xml_string(xml)
    scene = scene_from_model(model)
    assert [s.name for s in scene.struts] == [f"{p}_elemrd" for p in corners]
    for strut, (x, y) in zip(scene.struts, corners.values()):
        assert strut.upper_body == "chassis" and strut.lower_body.endswith("_wheel")
        np.testing.assert_allclose(strut.upper_anchor, [x, y, 0.0], atol=1e-12)
        assert strut.length == pytest.approx(0.3)
    names = {p.name: p for p in scene.primitives}
    assert "hidden" not in names
    assert names["ground"].kind == "box" and names["ground"].size[:2] == (100.0, 100.0)
    assert names["shell"].kind == "ellipsoid" and names["shell"].size == pytest.approx((1.2, 0.6, 0.2))
    assert {"antenna", "antenna/cap_top", "antenna/cap_bottom"} <= set(names)
    np.testing.assert_allclose(names["antenna/cap_top"].pos, [0, 0, 0.5], atol=1e-12)
    assert names["badge"].kind == "mesh" and names["badge"].faces.shape == (4, 3)
    assert len([p for p in scene.primitives if p.name.endswith("/housing")]) == 4
    assert set(scene.bodies) == {"chassis"} | {f"{p}_wheel" for p in corners}


def test_pose_sampler_follows_the_run(replay):
    """Frames at 30 fps; body poses from mj_kinematics equal the logged states and the travel."""
    rec, result = replay
    sampler = rec.sampler
    times = sampler.times
    assert len(times) == int(np.ceil(CONFIG.duration * 30))
    steps = np.rint(times / CONFIG.dt).astype(int)
    np.testing.assert_array_equal(times, result.time[steps])
    body, wheel = rec.scene.bodies.index("body"), rec.scene.bodies.index("wheel")
    pos = sampler.positions
    np.testing.assert_allclose(pos[:, body, 0], CONFIG.speed * times, rtol=0, atol=1e-9)  # carrier x = u t
    zs = result.log["body_position"][steps, 0]
    zt = result.log["wheel_position"][steps, 0]
    np.testing.assert_allclose(pos[:, body, 2] - zs, pos[0, body, 2] - zs[0], atol=1e-12)
    np.testing.assert_allclose(pos[:, wheel, 2] - zt, pos[0, wheel, 2] - zt[0], atol=1e-12)
    np.testing.assert_array_equal(sampler.quaternions[:, :, 0], 1.0)  # slides only: no rotation


def test_pose_sampler_keeps_a_bounded_number_of_frames():
    model = build_quarter_car().model
    sampler = PoseSampler(model, np.array([2, 3]), dt=5e-4, fps=10)
    result = run(ConstantCurrent(0.0), RunConfig(duration=2.0, warmup=0.0), record=False, sink=sampler)
    assert len(sampler.times) == 20 and len(result.time) == 4000


def test_static_html_is_self_contained(replay, tmp_path):
    """One file, no network: no external script, stylesheet or fetch; the commands decode back."""
    rec, _ = replay
    commands = rec.commands()
    html = static_html(commands)
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|https?://[^\"'\s]*\.js", html)
    blobs = re.findall(r'^"([A-Za-z0-9+/=]+)",?$', html, flags=re.M)
    assert len(blobs) == len(commands)
    assert umsgpack.unpackb(base64.b64decode(blobs[-1]))["type"] == "set_animation"
    animation = commands[-1]["animations"]
    paths = {a["path"] for a in animation}
    assert paths == {"/regen_mj/body", "/regen_mj/wheel", "/regen_mj/world"}
    path = tmp_path / "r.html"
    write_html(path, commands)
    assert path.read_text() == html
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html"]


# -- the browser ------------------------------------------------------------------------------
def _chromium_or_skip() -> str:
    if CHROMIUM is None:
        if REQUIRE_BROWSER:
            pytest.fail("REGEN_MJ_REQUIRE_BROWSER=1 but no chromium on PATH (apt-get install -y chromium)")
        pytest.skip("headless Chromium not installed (Debian: apt-get install -y chromium); "
                    "set REGEN_MJ_REQUIRE_BROWSER=1 to make this a failure")
    return CHROMIUM


def screenshot(html: Path, png: Path, size=(800, 600)) -> list[str]:
    """Open ``html`` in headless Chromium, save a screenshot; return the page's console lines.

    Flags found to work headless: WebGL needs --enable-unsafe-swiftshader; a fresh profile;
    no --virtual-time-budget (it hung). Console lines come from Chromium's own log on stderr.
    """
    browser = _chromium_or_skip()
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run(
            [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--enable-unsafe-swiftshader", f"--user-data-dir={profile}",
             f"--window-size={size[0]},{size[1]}", "--enable-logging=stderr", "--v=0",
             f"--screenshot={png}", html.resolve().as_uri()],
            capture_output=True, text=True, timeout=120,
        )
    assert png.is_file(), f"chromium wrote no screenshot (status {proc.returncode}): {proc.stderr[-2000:]}"
    return [line for line in proc.stderr.splitlines()
            if ":CONSOLE" in line and not BENIGN_CONSOLE.search(line)]


def _pixel_classes(png: Path) -> dict[str, float]:
    """Fractions of the image that are road grey, tire black and ELEMRD orange.

    meshcat's background is a saturated blue gradient; an empty page shows only its thin grey
    grid lines and the black "Open Controls" bar (the top rows, left out here).
    """
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=np.int64)[GUI_BAR_ROWS:]
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    spread = rgb.max(axis=-1) - rgb.min(axis=-1)
    return {
        "grey": float(np.mean((spread < 30) & (rgb.max(axis=-1) > 50))),
        "black": float(np.mean(rgb.max(axis=-1) < 35)),
        "orange": float(np.mean((r > 150) & (g > 70) & (g < 190) & (b < 90))),
        "colours": float(len(np.unique(rgb.reshape(-1, 3), axis=0))),
    }


GUI_BAR_ROWS = 24  # meshcat's control bar at the top of the page [px]


def scene_drew(classes: dict[str, float]) -> bool:
    """The thresholds that tell a drawn replay from an empty page (both are tested)."""
    return classes["grey"] > 0.05 and classes["black"] > 0.002 and classes["orange"] > 0.0002


def test_replay_draws_in_chromium(replay, tmp_path):
    """The static replay renders the road, the wheel and the strut, and logs nothing."""
    _chromium_or_skip()
    rec, _ = replay
    html = tmp_path / "replay.html"
    write_html(html, rec.commands())
    console = screenshot(html, tmp_path / "replay.png")
    assert console == []
    classes = _pixel_classes(tmp_path / "replay.png")
    assert scene_drew(classes), classes  # road grey, tire black, ELEMRD orange
    assert classes["colours"] > 500, classes


def test_browser_check_catches_errors_and_blank_pages(tmp_path):
    """Control: a meshcat page with no scene and a script error fails both checks above."""
    _chromium_or_skip()
    html = tmp_path / "broken.html"
    html.write_text(static_html([]).replace("</body>", "<script>undefinedFunction();</script></body>"))
    console = screenshot(html, tmp_path / "broken.png")
    assert any("undefinedFunction" in line for line in console)
    classes = _pixel_classes(tmp_path / "broken.png")
    assert not scene_drew(classes), classes
    assert classes["black"] < 0.002 and classes["orange"] < 0.0002, classes


def test_cli_run_html(tmp_path, capsys):
    path = tmp_path / "run.html"
    assert main(["run", "--duration", "0.5", "--warmup", "0.1", "--html", str(path)]) == 0
    assert "MeshCat.Viewer" in path.read_text()
    assert main(["run", "--duration", "0.5", "--warmup", "0", "--html", str(tmp_path / "no" / "run.html")]) == 4
    assert main(["run", "--duration", "0.5", "--warmup", "0", "--html", str(tmp_path / "run.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-2:] == [f"regen-mj: error: --html '{tmp_path / 'no' / 'run.html'}': folder '{tmp_path / 'no'}' "
                        "does not exist (output folders are never created: make it first); not written",
                        f"regen-mj: error: --html '{tmp_path / 'run.png'}': accepted file types are .html, .htm"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.html"]


# -- the live server ---------------------------------------------------------------------------
def _listening_addresses(pid: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp*) of the TCP sockets ``pid`` listens on."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A" and cols[9] in inodes:  # state LISTEN
                    out.append(cols[1].split(":")[0])
    return out


LOOPBACK_HEX = {"0100007F", "00000000000000000000000001000000"}  # 127.0.0.1, ::1


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc to list sockets")
def test_live_server_listens_on_loopback_only(replay):
    """Web and zmq ports are bound to 127.0.0.1 (meshcat's own server binds the web port to all)."""
    rec, _ = replay
    with serve(rec.commands()) as server:
        assert server.web_url.startswith("http://127.0.0.1:") and server.zmq_url.startswith("tcp://127.0.0.1:")
        addresses = _listening_addresses(server.process.pid)
        assert len(addresses) >= 2 and set(addresses) <= LOOPBACK_HEX, addresses
        page = urllib.request.urlopen(server.web_url, timeout=30).read().decode()
        assert "MeshCat" in page
    assert server.process.poll() is not None


def test_cli_view_prints_url_and_ends_on_ctrl_c():
    assert_view_serves_and_ends_on_ctrl_c("view", "--duration", "0.5", "--warmup", "0.1")


def test_the_full_car_model_shows_up():
    """The project's full car (issue 5) draws with four struts and five moving bodies, no new code."""
    full_car = pytest.importorskip("regen_mj.full_car")
    model = full_car.build_full_car(full_car.FullCarParams()).model
    scene = scene_from_model(model)
    corners = ("fl", "fr", "rl", "rr")
    assert [s.name for s in scene.struts] == [f"{c}_elemrd" for c in corners]
    assert set(scene.bodies) == {"body"} | {f"{c}_wheel" for c in corners}
    for strut in scene.struts:
        assert strut.upper_body == "body" and strut.length > 0
    assert any(p.kind == "mesh" and p.body == "world" for p in scene.primitives)  # the road
