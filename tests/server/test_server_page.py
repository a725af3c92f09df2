"""The operator page in headless Chromium (Debian's, via playwright's Python API): moving a slider
publishes a Goal on Zenoh, and telemetry published on Zenoh shows up on the page."""

from __future__ import annotations

import os
import queue
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from playwright.sync_api import sync_playwright

from protocol import Goal, KeySpace, decode
from server.runner import RunningServer
from tests.support.browser import CHROMIUM, CHROMIUM_ARGS
from tests.support.servers import TOKEN, auth, declare_robot, publish_telemetry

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


def _goals_of_a_present_robot(robot_session: Any) -> tuple[queue.Queue[Goal], Any, Any]:
    """Robot go1 holds its liveliness token; the goals published to it land in the queue."""
    goals: queue.Queue[Goal] = queue.Queue()
    sub = robot_session.declare_subscriber(
        KEYS.goal("go1"), lambda s: goals.put(decode(s.payload.to_bytes(), Goal))
    )
    return goals, sub, declare_robot(robot_session, "go1")


def _robot_card(server: RunningServer, robot_session: Any, page: Any) -> Any:
    """Open the page with the token set; robot go1's card, which appears once its telemetry does."""
    page.goto(server.http_url + "/")
    page.wait_for_selector("body[data-events=connected]", timeout=10_000)
    page.fill("#token", TOKEN)
    card = page.locator(".robot[data-robot=go1]")
    deadline = time.monotonic() + 10
    while card.count() == 0 and time.monotonic() < deadline:
        publish_telemetry(robot_session, "go1", vx=0.25, mode="policy", latency_ms=4.2, tick=1)
        time.sleep(0.1)
    assert card.count() == 1
    return card


def test_slider_publishes_goal_and_telemetry_shows(
    server: RunningServer, robot_session: Any, page: Any
) -> None:
    goals, sub, _present = _goals_of_a_present_robot(robot_session)
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    # The page must work under its Content-Security-Policy: a violation is a console error.
    page.on(
        "console",
        lambda msg: errors.append(msg.text) if "Content Security Policy" in msg.text else None,
    )

    card = _robot_card(server, robot_session, page)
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


def _wait_value(locator: Any, expected: float, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while abs(float(locator.input_value()) - expected) > 1e-6 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert float(locator.input_value()) == pytest.approx(expected, abs=1e-6)


def test_sliders_follow_goals_from_elsewhere_and_never_show_an_unsent_one(
    server: RunningServer, robot_session: Any, page: Any
) -> None:
    goals, sub, _present = _goals_of_a_present_robot(robot_session)
    card = _robot_card(server, robot_session, page)
    vx, yaw = card.locator("input.goal-vx"), card.locator("input.goal-yaw_rate")
    vx.focus()
    page.keyboard.press("ArrowRight")
    first = goals.get(timeout=10)
    # Another operator sets the yaw rate while this page's vx slider keeps the focus: the page
    # shows it, and this page's next vx change carries it instead of undoing it.
    with httpx.Client(base_url=server.http_url, headers=auth(), timeout=5.0) as http:
        goal = {"vx": first.vx, "yaw_rate": 0.3, "height": first.height}
        assert http.put("/robots/go1/goal", json=goal).status_code == 200
    assert goals.get(timeout=10).yaw_rate == pytest.approx(0.3)
    _wait_value(yaw, 0.3)
    page.keyboard.press("ArrowRight")
    second = goals.get(timeout=10)
    assert second.vx > first.vx and second.yaw_rate == pytest.approx(0.3)
    # A refused change (no token) is not left on the slider as if it had been sent.
    page.wait_for_selector("#msg:has-text('sent to go1')", timeout=5_000)
    page.fill("#token", "")
    vx.focus()
    page.keyboard.press("ArrowRight")
    page.wait_for_selector("#msg:has-text('not sent')", timeout=5_000)
    _wait_value(vx, second.vx)
    assert goals.empty()
    # The robot reports the goal it follows; one that is not the last goal sent is flagged.
    publish_telemetry(robot_session, "go1", vx=0.0, goal_vx=0.0, mode="policy", tick=2)
    page.wait_for_selector(".robot[data-robot=go1] .goal-in-force.differs", timeout=5_000)
    sub.undeclare()
