"""End to end: the real TkAgg window under Xvfb, driven by xdotool at the --layout-out rectangles.

Real X pointer moves, clicks and wheel events go through Tk and matplotlib into the GUI; the
test then checks RESULT.json. Xvfb and xdotool come from Debian's packages (``.ci/run`` installs
them). Missing, the test fails (it does not skip): the window is the system's main interface.
"""

import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from _scenarios import small_scenario

SCENARIO = small_scenario(steps_per_goal=60)
CLICKS = [(0.1, 0.1), (0.7, 0.15), (0.6, 0.6), (0.2, 0.5)]


@pytest.fixture(scope="module")
def display():
    """A private Xvfb server on a free display number (Xvfb -displayfd picks it)."""
    missing = [tool for tool in ("Xvfb", "xdotool") if shutil.which(tool) is None]
    if missing:
        pytest.fail(f"{' and '.join(missing)} not found: install the Debian packages xvfb and "
                    "xdotool (.ci/run does) to run the end-to-end window test")
    read, write = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1280x1024x24",
                               "-nolisten", "tcp"], pass_fds=(write,), stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    os.close(write)
    number = b""
    deadline = time.time() + 30
    while not number.endswith(b"\n") and time.time() < deadline:
        chunk = os.read(read, 16)
        if not chunk:
            break
        number += chunk
    os.close(read)
    if not number.strip():
        server.kill()
        pytest.fail("Xvfb did not start")
    yield f":{number.decode().strip()}"
    server.terminate()
    server.wait(10)


def xdotool(env, *args):
    subprocess.run(["xdotool", *map(str, args)], env=env, check=True, timeout=30)


def wait_for(path, process, seconds=90):
    deadline = time.time() + seconds
    while time.time() < deadline:
        if path.exists() and path.stat().st_size > 0:
            return json.loads(path.read_text())
        if process.poll() is not None:
            raise AssertionError(f"hsiopt gui ended early: {process.stderr.read()}")
        time.sleep(0.1)
    process.kill()
    raise AssertionError(f"{path.name} did not appear within {seconds} s")


def start_gui(tmp_path, display, scenario, *extra):
    scenario_path = tmp_path / "scenario.json"
    scenario_path.write_text(json.dumps(scenario))
    env = {**os.environ, "DISPLAY": display}
    env.pop("MPLBACKEND", None)
    command = [sys.executable, "-m", "hsiopt", "gui", "--scenario", str(scenario_path),
               "--layout-out", str(tmp_path / "layout.json"), "--out", str(tmp_path / "result.json"),
               *extra]
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    layout = wait_for(tmp_path / "layout.json", process)["panels"]

    def point(panel, px, py):
        x, y, w, h = layout[panel]
        return round(x + px * w), round(y + (1 - py) * h)

    return process, env, layout, point


def test_the_real_window_driven_by_xdotool(tmp_path, display):
    process, env, layout, point = start_gui(tmp_path, display, SCENARIO, "--exit-after-execution",
                                            "--record", str(tmp_path / "session.json"))
    assert set(layout) == {"current", "desired", "rotation", "scaling", "environment"}
    for px, py in CLICKS:
        xdotool(env, "mousemove", *point("desired", px, py))
        time.sleep(0.15)
        xdotool(env, "click", 1)
        time.sleep(0.15)
    xdotool(env, "click", 3)                        # close the polygon
    time.sleep(0.2)
    xdotool(env, "mousemove", *point("rotation", 0.5, 0.5))
    time.sleep(0.2)
    for button in (4, 4, 4, 5):                     # wheel: 3 up, 1 down
        xdotool(env, "click", button)
        time.sleep(0.15)
    xdotool(env, "mousemove", *point("scaling", 0.4, 0.6))
    time.sleep(0.2)
    xdotool(env, "click", 5)                        # wheel down: shrink once
    time.sleep(0.2)
    xdotool(env, "mousemove", *point("environment", 0.65, 0.4))
    time.sleep(0.2)
    xdotool(env, "click", 1)                        # the centroid: plan and execute
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 0, stderr
    result = json.loads((tmp_path / "result.json").read_text())
    intention = result["intention"]
    assert result["completed"] is True
    w, h = layout["desired"][2:]
    np.testing.assert_allclose(intention["panel_points"], CLICKS, atol=1.5 / min(w, h))
    assert intention["theta_deg"] == pytest.approx(30.0 + 2 * 5.0)
    assert intention["scale"] == pytest.approx(2.0 / 1.1)
    xmin, xmax, ymin, ymax = intention["environment_limits"]
    ew, eh = layout["environment"][2:]
    np.testing.assert_allclose(intention["centroid"],
                               [xmin + 0.65 * (xmax - xmin), ymin + 0.4 * (ymax - ymin)],
                               atol=1.5 * max((xmax - xmin) / ew, (ymax - ymin) / eh))
    assert result["final_errors"]["formation"] < result["initial_errors"]["formation"]
    assert result["timing"]["clock"] == "wall" and result["timing"]["frames"] > 5
    # the plan is what hsiopt plan prints for the scenario the window solved
    planned = tmp_path / "planned.json"
    planned.write_text(json.dumps(result["scenario"]))
    printed = subprocess.run([sys.executable, "-m", "hsiopt", "plan", str(planned), "--json"],
                             capture_output=True, text=True, timeout=120, check=True)
    assert json.loads(printed.stdout) == result["plan"]
    # the recorded session replays headless to the same intention
    replay = subprocess.run([sys.executable, "-m", "hsiopt", "gui", "--headless", "--script",
                             str(tmp_path / "session.json"), "--scenario",
                             str(tmp_path / "scenario.json"), "--json"],
                            capture_output=True, text=True, timeout=120, check=True)
    again = json.loads(replay.stdout)["intention"]
    np.testing.assert_allclose(again["panel_points"], intention["panel_points"], atol=1e-12)
    for key in ("theta_deg", "scale"):
        assert again[key] == pytest.approx(intention[key], rel=1e-12)
    np.testing.assert_allclose(again["centroid"], intention["centroid"], rtol=1e-12)


def test_closing_the_window_mid_execution(tmp_path, display):
    slow = {**SCENARIO, "steps_per_goal": 3000}
    process, env, layout, point = start_gui(tmp_path, display, slow, "--steps-per-frame", "2")
    for px, py in CLICKS[:3]:
        xdotool(env, "mousemove", *point("desired", px, py))
        time.sleep(0.15)
        xdotool(env, "click", 1)
        time.sleep(0.15)
    xdotool(env, "click", 3)
    time.sleep(0.2)
    xdotool(env, "mousemove", *point("environment", 0.5, 0.5))
    time.sleep(0.2)
    xdotool(env, "click", 1)
    time.sleep(3.0)                                 # planned, and executing (4500 frames long)
    xdotool(env, "key", "q")                        # matplotlib's close-window key
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 0, stderr
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["completed"] is False
    assert result["plan"] is not None and 0 < result["final_errors"]["step"] < 9000
