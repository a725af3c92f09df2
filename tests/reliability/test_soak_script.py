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
