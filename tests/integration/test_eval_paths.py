"""The in-process and the served (Zenoh) evaluation paths run the same harness and see the same noise."""

from __future__ import annotations

import json

import numpy as np

from diffuseloco_cli.main import main
from server.engine import checkpoint_id_of
from trainer.export import export_random_checkpoint


def _eval(tmp_path, ckpt, via: str) -> dict:
    out = tmp_path / f"{via}.json"
    argv = ["eval", "--policy", f"checkpoint:{ckpt}", "--goal", "0.3,0,0.27", "--trials", "2"]
    argv += ["--duration", "1.0", "--via", via, "--json", str(out)]
    assert main(argv) == 0
    return json.loads(out.read_text())


def test_served_and_in_process_trajectories_are_identical(tmp_path) -> None:
    ckpt = export_random_checkpoint(tmp_path / "tiny.onnx", config="tiny")
    local = _eval(tmp_path, ckpt, "inprocess")
    served = _eval(tmp_path, ckpt, "zenoh")
    # Two trials: the second runs under its own trial robot id and noise stream on both paths.
    for a, b in zip(
        local["results"][0]["per_trial"], served["results"][0]["per_trial"], strict=True
    ):
        assert a["fell"] == b["fell"]
        np.testing.assert_allclose(a["distance_m"], b["distance_m"], rtol=1e-6)
    assert served["via"] == "zenoh" and served["served"]["requests"] > 10
    assert served["served"]["checkpoint_ids"] == [local["checkpoint_id"]]
    assert local["checkpoint_id"] == checkpoint_id_of(ckpt.read_bytes())
    # The file records the conditions its dynamics were drawn under (no --push etc. here).
    assert local["dynamics"] == {"nominal": False, "friction": None, "payload": None, "push": False}
