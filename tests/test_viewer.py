"""The browser viewer: its page's state (timeline, overlays, side panel) on a live viser
server, its refusals (a port in use), and the page in a real headless Chromium."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from dyngrasp.cli import main
from dyngrasp.sim.recording import load_recording

ROOT = Path(__file__).parents[1]
#: Where the browser test's screenshot goes when ``DYNGRASP_UPDATE_SCREENSHOT=1``.
README_SHOT = ROOT / "docs" / "viewer.png"
#: Chromium's virtual-time budgets (ms) for the screenshot, tried in turn until the scene
#: is drawn (a loaded machine can stream the meshes slower than Chromium's virtual clock).
SHOT_BUDGETS_MS = (15000, 60000, 60000)
SHOT_SIZE = (960, 600)
#: Chromium's names on Debian and elsewhere.
CHROMIUM = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def viewer(recorded):
    """A :class:`~dyngrasp.viewer.TrialViewer` of the shared recording on a viser server
    on a free loopback port."""
    import contextlib
    import io

    import viser

    from dyngrasp.viewer import TrialViewer

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=_free_port(), verbose=False)
    try:
        yield TrialViewer(load_recording(recorded[3]), server)
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def test_the_page_follows_the_timeline_and_shows_each_cycle(viewer):
    rec = viewer.rec
    assert "no controller cycle yet" in viewer.panel.content
    first = float(rec["cycle_t"][0])
    viewer.jump_cycle(+1)
    assert viewer.t == pytest.approx(first) and viewer.slider.value == pytest.approx(first)
    assert f"cycle 1 of {rec.num_cycles}" in viewer.panel.content
    assert "status: **tracking**" in viewer.panel.content
    assert {"predicted", "grasps", "chosen", "planned"} <= set(viewer._overlay_handles)
    # the arm's link frames are posed from the frame at that time
    k = rec.frame_at(first)
    np.testing.assert_allclose(viewer.links[3].position, rec["frame_poses"][k, 3, :3], atol=1e-6)
    # toggles take overlays away and back
    viewer.toggles["grasps"].value = False
    viewer._redraw()
    assert "grasps" not in viewer._overlay_handles
    viewer.toggles["grasps"].value = True
    viewer._redraw()
    assert "grasps" in viewer._overlay_handles
    # playback at 2x advances twice the wall time, and stops at the end
    viewer.speed.value = "2"
    viewer.set_playing(True)
    viewer.tick(0.25)
    assert viewer.t == pytest.approx(first + 0.5)
    viewer.tick(1e3)
    assert viewer.t == pytest.approx(rec.duration_s) and not viewer.playing
    last = rec.num_cycles
    assert f"cycle {last} of {last}" in viewer.panel.content
    assert "status: **approaching**" in viewer.panel.content
    assert "final approach: close at" in viewer.panel.content
    viewer.jump_cycle(-1)
    assert viewer.t == pytest.approx(float(rec["cycle_t"][-1]))


def test_a_port_in_use_is_one_line_and_exit_2(recorded, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["view", str(recorded[3]), "--port", str(port)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"port {port} on 127.0.0.1 is in use" in err[0]


def test_the_page_listens_on_the_loopback_only_by_default():
    from dyngrasp.viewer import DEFAULT_HOST

    assert DEFAULT_HOST == "127.0.0.1"


def _chromium() -> str | None:
    return next((p for name in CHROMIUM if (p := shutil.which(name))), None)


def _wait_http(url: str, proc: subprocess.Popen, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"the viewer exited: {proc.stderr.read().decode()}")
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.2)
    raise AssertionError(f"the viewer did not answer at {url} within {seconds} s")


def _arm_pixels(image: np.ndarray, rgb: tuple[float, float, float]) -> int:
    """Pixels of the 3D view (left of the panel, below the notices) whose colour is the
    arm's ``rgb`` shaded: the same channel ratios within 3%, neither black nor white."""
    view = image[160:, :600, :3].astype(float)
    r, g, b = (view[..., k] for k in range(3))
    lit = (r > 60) & (r < 245)
    ratios = np.abs(g / np.maximum(r, 1) - rgb[1] / rgb[0]) < 0.03
    ratios &= np.abs(b / np.maximum(r, 1) - rgb[2] / rgb[0]) < 0.03
    grey = (np.abs(r - g) < 2) & (np.abs(g - b) < 2)
    return int((lit & ratios & ~grey).sum())


def test_the_page_shows_the_scene_in_headless_chromium(recorded, tmp_path):
    """The viewer serves the recording; headless Chromium (WebGL in SwiftShader) loads the
    page and screenshots it once the scene has streamed in; the screenshot is not blank
    and shows the arm's colour. ``DYNGRASP_UPDATE_SCREENSHOT=1`` also writes it to
    ``docs/viewer.png`` (the README's)."""
    import imageio.v3 as iio

    browser = _chromium()
    if browser is None:
        pytest.skip(
            "no Chromium found (looked for " + ", ".join(CHROMIUM) + "): on Debian, "
            "`apt-get install -y chromium` (.ci/run does this where it runs as root)"
        )
    rec = load_recording(recorded[3])
    at = float(rec["cycle_t"][2])
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    viewer = subprocess.Popen(
        [sys.executable, "-m", "dyngrasp.cli", "view", str(recorded[3])]
        + ["--port", str(port), "--time-s", str(at)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    shot = tmp_path / "viewer.png"
    arm = tuple(next(s for s in rec.header["shapes"] if s["body"] == "arm")["rgba"][:3])

    def drawn(image: np.ndarray) -> bool:
        return image[..., :3].astype(float).std() > 20 and _arm_pixels(image, arm) > 1000

    try:
        url = f"http://127.0.0.1:{port}/"
        _wait_http(url, viewer, 60)
        w, h = SHOT_SIZE
        for budget_ms in SHOT_BUDGETS_MS:
            subprocess.run(
                [browser, "--headless=new", "--no-sandbox", "--disable-dev-shm-usage"]
                + ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars"]
                + [f"--window-size={w},{h}", f"--virtual-time-budget={budget_ms}"]
                + [f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}", url],
                check=True,
                capture_output=True,
                timeout=180,
            )
            if drawn(iio.imread(shot)):
                break
    finally:
        viewer.terminate()
        viewer.wait(timeout=30)
    image = iio.imread(shot)
    assert image.shape[:2] == (SHOT_SIZE[1], SHOT_SIZE[0])
    assert image[..., :3].astype(float).std() > 20, "the page is blank"
    pixels = _arm_pixels(image, arm)
    assert pixels > 1000, f"no arm in the 3D view ({pixels} pixels of its colour)"
    if os.environ.get("DYNGRASP_UPDATE_SCREENSHOT") == "1":
        README_SHOT.parent.mkdir(exist_ok=True)
        shutil.copyfile(shot, README_SHOT)
