"""``--gui``: one clear line where no display exists, and, under a virtual X display
(Xvfb, where installed), PyBullet's window with the overlays drawn as debug lines."""

from __future__ import annotations

import json
import os
import select
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dyngrasp.cli import main

ROOT = Path(__file__).parents[1]


@pytest.mark.parametrize("argv", [["run", "--gui"], ["demo", "--gui"]])
def test_no_display_is_one_line_and_exit_2(argv, monkeypatch, tmp_path, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "demo"
    assert main([*argv, *(["--out", str(out)] if argv[0] == "demo" else [])]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dyngrasp: error: --gui: no display")
    assert "dyngrasp view" in err[0] and not out.exists()


def test_a_display_that_does_not_answer_is_named(monkeypatch):
    import ctypes.util

    from dyngrasp.sim.gui import display_problem

    if not sys.platform.startswith("linux") or ctypes.util.find_library("X11") is None:
        pytest.skip("needs Linux with libX11 to ask an X display")
    monkeypatch.setenv("DISPLAY", ":987")
    assert "X display :987 (DISPLAY) does not accept a connection" in display_problem()


WINDOW_SCRIPT = """
import json

import numpy as np

from dyngrasp.bullet import pybullet as p
from dyngrasp.motions import sample_task
from dyngrasp.pipeline.controller import Command, CycleTrace, Status
from dyngrasp.planning.trajectory import JointTrajectory
from dyngrasp.robots import fk, get_robot
from dyngrasp.sim.gui import LiveView
from dyngrasp.sim.world import World

robot = get_robot("ur5")
w = World(sample_task("ur5", "linear", "cube", 0, 0), robot, "primitive", gui=True)
info = p.getConnectionInfo(physicsClientId=w.client)
assert info["isConnected"] and info["connectionMethod"] == p.GUI, info
view = LiveView()
view.start(w, None)
tcp = fk(robot, robot.home)
row = np.r_[tcp[:3, 3], 0, 0, 0, 1]
path = np.tile(row, (5, 1)) + np.outer(np.arange(5), [0.01, 0, 0, 0, 0, 0, 0])
trace = CycleTrace(
    0.2, row, predicted_path=path, ranked=np.arange(3), ranked_tcp=np.tile(row, (3, 1)),
    grasp=tcp, pregrasp=tcp,
)
q = np.stack([robot.home, robot.home + 0.2])
traj = JointTrajectory.from_waypoints(0.2, np.array([0.0, 1.0]), q)
view.cycle(Command(0.1, Status.TRACKING, traj, trace=trace))
w.step(10)
view.after_step(w)
assert all(i >= 0 for v in view._items.values() for i in v), view._items
print("COUNTS", json.dumps({k: len(v) for k, v in view._items.items()}), flush=True)
w.close()
"""


def _await_x_socket(path: Path, proc: subprocess.Popen, timeout_s: float = 30.0) -> None:
    """Wait until the X server behind the socket ``path`` accepts a connection."""
    deadline = time.monotonic() + timeout_s
    while True:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
            try:
                sock.connect(str(path))
                return
            except OSError:
                pass
        if proc.poll() is not None or time.monotonic() > deadline:
            pytest.fail(f"Xvfb's socket {path} accepts no connection")
        time.sleep(0.1)


@pytest.fixture
def xvfb():
    """A virtual X display (Xvfb) for this test: its DISPLAY name. Xvfb picks a free
    display itself (``-displayfd``) and names it once it accepts connections, so tests
    running at the same time never race for one."""
    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.skip("no Xvfb (Debian: apt-get install -y xvfb; .ci/run does this as root)")
    read, write = os.pipe()
    proc = subprocess.Popen(
        [exe, "-displayfd", str(write), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        pass_fds=(write,),
    )
    os.close(write)
    try:
        answer = b""
        deadline = time.monotonic() + 30
        while not answer.endswith(b"\n"):
            ready, _, _ = select.select([read], [], [], 0.2)
            if ready:
                chunk = os.read(read, 16)
                if not chunk:
                    pytest.fail("Xvfb exited before naming its display")
                answer += chunk
            elif proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail("Xvfb did not name a display within 30 s")
        n = int(answer)
        _await_x_socket(Path(f"/tmp/.X11-unix/X{n}"), proc)
        yield f":{n}"
    finally:
        os.close(read)
        proc.terminate()
        proc.wait(timeout=10)


def test_the_window_opens_and_draws_a_cycles_overlays(xvfb, monkeypatch):
    """In a child process (PyBullet allows one window per process): the world in the
    window, the live view started, and one cycle's overlays drawn as debug lines."""
    env = {**os.environ, "DISPLAY": xvfb, "PYTHONPATH": str(ROOT / "src")}
    for _ in range(3):  # a loaded machine's X server can refuse a first client
        done = subprocess.run(
            [sys.executable, "-c", WINDOW_SCRIPT],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        if "cannot connect to X server" not in done.stderr:
            break
        time.sleep(1.0)
    assert done.returncode == 0, done.stderr[-2000:]
    line = next(x for x in done.stdout.splitlines() if x.startswith("COUNTS "))
    counts = json.loads(line.removeprefix("COUNTS "))
    # 4 segments per hand glyph: 3 ranked grasps, the chosen grasp and pre-grasp (+ link)
    assert counts["grasps"] == 12 and counts["chosen"] == 9
    assert counts["predicted"] == 4 and counts["planned"] > 1 and counts["conveyor"] > 10
