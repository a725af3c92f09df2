"""`scripts/soak.py` end to end, briefly: a real server process, both sender modes, the verdict
fields the README quotes. Timing checks (p99, misses) are the soak's job, not this test's."""

from __future__ import annotations

import json

import pytest

from scripts import soak


@pytest.mark.parametrize("sender", ["one-thread", "per-stream"])
def test_short_soak_loses_nothing(tmp_path, sender: str) -> None:
    out = tmp_path / "soak.json"
    soak.main(
        ["--minutes", "0.1", "--streams", "4", "--window", "2", "--sender", sender]
        + ["--json", str(out)]
    )
    result = json.loads(out.read_text())
    assert result["checks"]["server_alive"]
    assert result["checks"]["nothing_lost_or_twice"], result["total"]
    # 4 streams at 50 Hz for 6 s: about 1,200 requests, each accounted for.
    assert result["total"]["sent"] >= 600
    assert (
        result["total"]["sent"]
        == result["total"]["ok"] + sum(result["errors"].values()) + (result["total"]["no_answer"])
    )
    assert {"after_first_window", "end", "growth"} <= set(result["server_rss_mb"])


def test_stall_summary_counts_errors_in_flight_during_a_stall() -> None:
    origin = 1000.0
    probe = {"policy": "fifo", "started": origin, "late": [[origin + 10.0, 50.0]]}  # 10.00-10.05 s
    rows = [{"error_sent_s": [9.975, 9.99, 10.03, 10.2]}]  # in flight before, during, after
    summary = soak.stall_summary({"fifo": probe}, rows, deadline_ms=20.0, origin=origin)["fifo"]
    assert summary["late_over_5ms"] == 1 and summary["late_over_15ms"] == 1
    assert summary["worst_ms"] == 50.0
    assert summary["error_replies_sampled"] == 4
    assert summary["error_replies_during_a_stall"] == 2  # 9.99 (due 10.01) and 10.03


def test_stall_probe_sees_a_process_that_did_not_run() -> None:
    import sys
    import threading
    import time

    from scripts import stall_probe

    stop, found = [False], []
    probe = threading.Thread(target=lambda: found.extend(stall_probe.probe(5.0, stop)))
    interval = sys.getswitchinterval()
    probe.start()
    try:
        time.sleep(0.05)
        sys.setswitchinterval(0.5)  # hold the GIL: the probe cannot wake up while we spin
        end = time.monotonic() + 0.06
        while time.monotonic() < end:
            pass
    finally:
        sys.setswitchinterval(interval)
    time.sleep(0.05)
    stop[0] = True
    probe.join(2.0)
    assert any(ms > 30.0 for _, ms in found), found
