"""The operator page in headless Chromium (Debian's, via playwright's Python API): moving a slider
publishes a Goal on Zenoh, and telemetry published on Zenoh shows up on the page."""

from __future__ import annotations

import os
import queue
import time
from collections.abc import Iterator
from typing import Any

import pytest
from playwright.sync_api import sync_playwright

from protocol import Goal, KeySpace, decode
from server.runner import RunningServer
from tests.support.browser import CHROMIUM, CHROMIUM_ARGS
from tests.support.servers import TOKEN, declare_robot, publish_telemetry

KEYS = KeySpace()

pytestmark = pytest.mark.skipif(
    not os.path.exists(CHROMIUM), reason=f"no Chromium at {CHROMIUM} (apt-get install -y chromium)"
)


@pytest.fixture
def page() -> Iterator[Any]:
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        try:
            yield browser.new_page()
        finally:
            browser.close()


def test_slider_publishes_goal_and_telemetry_shows(
    server: RunningServer, robot_session: Any, page: Any
) -> None:
    goals: queue.Queue[Goal] = queue.Queue()
    sub = robot_session.declare_subscriber(
        KEYS.goal("go1"), lambda s: goals.put(decode(s.payload.to_bytes(), Goal))
    )
    _present = declare_robot(robot_session, "go1")
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    # The page must work under its Content-Security-Policy: a violation is a console error.
    page.on(
        "console",
        lambda msg: errors.append(msg.text) if "Content Security Policy" in msg.text else None,
    )

    page.goto(server.http_url + "/")
    page.wait_for_selector("body[data-events=connected]", timeout=10_000)
    page.fill("#token", TOKEN)
    # a robot appears on the page once its telemetry arrives
    card = page.locator(".robot[data-robot=go1]")
    deadline = time.monotonic() + 10
    while card.count() == 0 and time.monotonic() < deadline:
        publish_telemetry(robot_session, "go1", vx=0.25, mode="policy", latency_ms=4.2, tick=1)
        time.sleep(0.1)
    assert card.count() == 1
    assert page.locator("#active-checkpoint").inner_text().startswith("a.onnx")

    slider = card.locator("input.goal-vx")
    assert (slider.get_attribute("min"), slider.get_attribute("max")) == ("-0.5", "1")
    slider.focus()
    for _ in range(5):
        page.keyboard.press("ArrowRight")
    goal = goals.get(timeout=10)
    assert goal.robot_id == "go1" and goal.vx > 0.0 and goal.height == pytest.approx(0.27, abs=1e-6)
    # Selector waits, not wait_for_function: the page's CSP (no 'unsafe-eval') forbids the
    # string evaluation that wait_for_function uses.
    page.wait_for_selector("#msg:has-text('sent to go1')", timeout=5_000)

    publish_telemetry(
        robot_session, "go1", vx=0.61, goal_vx=goal.vx, mode="plan_buffer", latency_ms=12.5, tick=2
    )
    page.wait_for_selector(".robot[data-robot=go1] .mode:text-is('plan_buffer')", timeout=5_000)
    assert card.locator(".latency").inner_text() == "12.5"
    assert card.locator(".measured-vx").inner_text() == "0.61"
    assert not errors, errors
    sub.undeclare()
