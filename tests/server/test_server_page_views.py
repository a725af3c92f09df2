"""The operator page's live views in headless Chromium with every request outside the server
refused: a real robot (`diffuseloco robot`, MuJoCo) walks on a shipped checkpoint served by a real
server, the 3D canvas draws it and changes as it walks, the plots fill, a checkpoint activated from
the page reaches the robot and shows in both views; /docs renders from local assets."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from playwright.sync_api import sync_playwright

from server.runner import RunningServer
from tests.support.browser import CHROMIUM, CHROMIUM_ARGS
from tests.support.servers import TOKEN, auth
from tests.support.waiting import wait_until

REPO = Path(__file__).resolve().parents[2]
SHIPPED = ("go1_walk.onnx", "go1_walk_ddim5.onnx")

pytestmark = pytest.mark.skipif(
    not os.path.exists(CHROMIUM), reason=f"no Chromium at {CHROMIUM} (apt-get install -y chromium)"
)

# Pixels of the trunk's gold (MJCF rgba 0.8 0.6 0.1, shaded): red well above blue.
COUNT_TRUNK_PIXELS = """c => {
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let n = 0;
  for (let i = 0; i < d.length; i += 4) if (d[i] - d[i + 2] > 90 && d[i + 1] - d[i + 2] > 50) n++;
  return n;
}"""
COUNT_DARK_PIXELS = """c => {
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let n = 0;
  for (let i = 0; i < d.length; i += 4) if (d[i] < 70 && d[i + 1] < 70 && d[i + 3] > 200) n++;
  return n;
}"""


@pytest.fixture
def offline_page(server: RunningServer) -> Iterator[tuple[Any, list[str], list[str]]]:
    """A page that may reach the server and nothing else; yields (page, refused URLs, errors)."""
    refused: list[str] = []
    errors: list[str] = []

    def gate(route: Any) -> None:
        if route.request.url.startswith(server.http_url):
            route.continue_()
        else:
            refused.append(route.request.url)
            route.abort()

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 1100})
            page.route("**/*", gate)
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            # Both pages must work under the server's CSP: a violation is a console error.
            page.on(
                "console",
                lambda msg: (
                    errors.append(msg.text) if "Content Security Policy" in msg.text else None
                ),
            )
            yield page, refused, errors
        finally:
            browser.close()


@pytest.fixture
def server(server_factory: Callable[..., RunningServer], tmp_path: Path) -> RunningServer:
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    for name in SHIPPED:
        shutil.copyfile(REPO / "checkpoints" / name, shipped / name)
    return server_factory(ckpt_dir=shipped, checkpoint=SHIPPED[0])


@pytest.fixture
def walking_robot(server: RunningServer, zenoh_endpoint: str) -> Iterator[subprocess.Popen]:
    """`diffuseloco robot` in real time against the server, told to walk at 0.5 m/s."""
    cmd = [sys.executable, "-m", "diffuseloco_cli.main", "--log-level", "ERROR", "robot"]
    cmd += ["--robot-id", "go1", "--zenoh-connect", zenoh_endpoint, "--history", "8"]
    cmd += ["--duration", "0", "--startup-wait", "20"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        with httpx.Client(base_url=server.http_url, headers=auth(), timeout=5.0) as http:
            goal = {"vx": 0.5, "yaw_rate": 0.0, "height": 0.27}
            assert http.put("/robots/go1/goal", json=goal).status_code == 200
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _wait_for(page: Any, selector: str, predicate: str, timeout_s: float) -> None:
    """Poll a JS predicate on an element from Python: the page's CSP (no 'unsafe-eval') forbids
    the string evaluation that playwright's wait_for_function runs inside the page."""
    deadline = time.monotonic() + timeout_s
    while not page.eval_on_selector(selector, predicate):
        assert time.monotonic() < deadline, f"timed out waiting for {predicate} on {selector}"
        page.wait_for_timeout(100)


def _attr(page: Any, selector: str, name: str) -> int:
    value = page.eval_on_selector(selector, f"c => c.dataset.{name} || '0'")
    return int(value) if value.isdigit() else 0


def test_3d_view_and_plots_follow_a_walking_robot_and_a_swap(
    server: RunningServer, walking_robot: subprocess.Popen, offline_page: Any
) -> None:
    page, refused, errors = offline_page
    page.goto(server.http_url + "/")
    page.wait_for_selector("body[data-events=connected]", timeout=15_000)
    view, plots = ".robot[data-robot=go1] canvas.view3d", ".robot[data-robot=go1] canvas.plots"
    page.wait_for_selector(view, timeout=30_000)
    # walking: the robot drawn, and drawn differently a second later
    _wait_for(page, view, "c => Number(c.dataset.frames || 0) > 40", 60)
    assert walking_robot.poll() is None, walking_robot.stderr.read().decode()[-2000:]
    first = page.eval_on_selector(view, "c => c.toDataURL()")
    assert page.eval_on_selector(view, COUNT_TRUNK_PIXELS) > 500, "no trunk drawn"
    page.wait_for_timeout(1000)
    assert page.eval_on_selector(view, "c => c.toDataURL()") != first
    # the plots hold several seconds of samples and draw the contact strip
    assert _attr(page, plots, "samples") > 40
    assert page.eval_on_selector(plots, COUNT_DARK_PIXELS) > 500
    # the gait label is empty ("–") until the robot's 1-s contact window is full again, e.g. right
    # after an episode restart, so wait for it rather than read one instant
    gaits = ("stand", "trot", "pace", "bound", "pronk")
    label = ".robot[data-robot=go1] .gait"
    _wait_for(page, label, f"e => {list(gaits)}.includes(e.textContent)", 10)
    gait = page.locator(label).inner_text()
    assert gait in gaits, gait

    # activate the other checkpoint from the page: served, then seen by the robot, without reload
    page.fill("#token", TOKEN)
    page.locator("#checkpoints tbody tr").nth(len(SHIPPED) - 1).wait_for(timeout=10_000)
    assert page.locator("#checkpoints tbody tr").count() == len(SHIPPED)
    assert "ddim" in page.locator("#checkpoints tr[data-name='go1_walk_ddim5.onnx']").inner_text()
    page.click("button.activate[data-name='go1_walk_ddim5.onnx']")
    _wait_for(
        page, "#active-checkpoint", "e => e.textContent.startsWith('go1_walk_ddim5.onnx')", 15
    )
    new_id = wait_until(
        lambda: (
            server.context.registry.active.name == "go1_walk_ddim5.onnx"
            and server.context.registry.active.checkpoint_id
        )
    )
    _wait_for(page, view, f"c => c.dataset.checkpoint === '{new_id}'", 20)
    _wait_for(page, plots, "c => Number(c.dataset.swaps || 0) >= 1", 10)
    assert not refused, refused
    assert not errors, errors


def test_docs_render_with_no_network(server: RunningServer, offline_page: Any) -> None:
    page, refused, errors = offline_page
    page.goto(server.http_url + "/docs")
    page.wait_for_selector(".swagger-ui .opblock", timeout=30_000)
    assert page.locator(".swagger-ui .opblock").count() >= 5
    assert "diffuseloco control surface" in page.locator(".swagger-ui .info").inner_text()
    assert not refused, refused
    assert not errors, errors
