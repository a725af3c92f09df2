"""Hostile checkpoints (issue 18): each is refused and the model that was active keeps serving.

The attacks: external data that reads a file from the server's working directory, a tiny graph
that allocates gigabytes from its input, a graph over the latency budget, operators and
subgraphs off the allow-list, names that only look valid, two uploads racing for one name, and
an ACTIVE record that no longer matches its file.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from server.checkpoint_probe import ProbeConfig, probe_checkpoint
from server.checkpoints import ACTIVE_FILE, CheckpointRegistry
from server.engine import EngineConfig
from server.errors import BadCheckpointName, CheckpointError, CheckpointExists
from server.onnx_guard import check_model_bytes
from tests.support.onnx_models import build_checkpoint

FAST = EngineConfig(warmup_runs=0)


def _active_registry(ckpt_dir: Path, **kwargs: object) -> CheckpointRegistry:
    registry = CheckpointRegistry(ckpt_dir, FAST, **kwargs)  # type: ignore[arg-type]
    registry.activate("a.onnx")
    return registry


def _refused(registry: CheckpointRegistry, name: str, match: str) -> None:
    old = registry.active
    with pytest.raises(CheckpointError, match=match):
        registry.activate(name)
    assert registry.active is old
    assert json.loads((registry.directory / ACTIVE_FILE).read_text())["name"] == "a.onnx"


def _rewrite(path: Path, edit) -> Path:  # type: ignore[no-untyped-def]
    model = onnx.load(str(path))
    edit(model)
    onnx.save(model, str(path))
    return path


def test_external_data_initializer_cannot_read_the_working_directory(
    ckpt_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The attack: W_s (30x12 float32) stored "outside the file" at a secret in the server's cwd,
    # so the graph would multiply the secret's bytes into `actions`.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "secret.env").write_bytes(b"TOKEN=hunter2!" * 103 + b"xx")  # 1444 bytes

    def external(model: onnx.ModelProto) -> None:
        init = next(t for t in model.graph.initializer if t.name == "W_s")
        init.ClearField("raw_data")
        init.ClearField("float_data")
        init.data_location = TensorProto.EXTERNAL
        for key, value in (("location", "secret.env"), ("offset", "0"), ("length", "1440")):
            entry = init.external_data.add()
            entry.key, entry.value = key, value

    model = onnx.load(str(build_checkpoint(ckpt_dir / "leak.onnx", seed=3)))
    external(model)
    (ckpt_dir / "leak.onnx").write_bytes(model.SerializeToString())
    registry = _active_registry(ckpt_dir)
    _refused(registry, "leak.onnx", "external data")


def test_external_data_in_an_attribute_tensor_is_refused(ckpt_dir: Path) -> None:
    tensor = numpy_helper.from_array(np.zeros(3, np.float32), "c")
    tensor.ClearField("raw_data")
    tensor.data_location = TensorProto.EXTERNAL
    entry = tensor.external_data.add()
    entry.key, entry.value = "location", "/etc/passwd"

    def add_constant(model: onnx.ModelProto) -> None:
        model.graph.node.insert(0, helper.make_node("Constant", [], ["unused"], value=tensor))

    _rewrite(build_checkpoint(ckpt_dir / "attr.onnx", seed=4), add_constant)
    _refused(_active_registry(ckpt_dir), "attr.onnx", "external data")


def _bomb(path: Path, gib: float = 2.0) -> Path:
    """A valid checkpoint plus a ConstantOfShape of `gib` GiB whose size comes from an input."""

    def add_bomb(model: onnx.ModelProto) -> None:
        count = int(gib * 2**30 / 4)
        model.graph.initializer.extend(
            [
                numpy_helper.from_array(np.array([count], np.int64), "bomb_n"),
                numpy_helper.from_array(np.array([0], np.int64), "bomb_axes"),
            ]
        )
        model.graph.node.extend(
            [
                helper.make_node("Shape", ["state_history"], ["bomb_shape"], start=0, end=1),
                helper.make_node("Mul", ["bomb_shape", "bomb_n"], ["bomb_size"]),  # B x count
                helper.make_node("ConstantOfShape", ["bomb_size"], ["bomb"]),
                helper.make_node("ReduceSum", ["bomb", "bomb_axes"], ["bomb_sum"], keepdims=0),
            ]
        )
        final = next(n for n in model.graph.node if "actions" in n.output)
        final.output[0] = "actions_pre"
        model.graph.node.append(helper.make_node("Add", ["actions_pre", "bomb_sum"], ["actions"]))

    return _rewrite(build_checkpoint(path, seed=5), add_bomb)


def test_memory_bomb_is_refused_in_the_trial_run(ckpt_dir: Path) -> None:
    _bomb(ckpt_dir / "bomb.onnx")
    _refused(_active_registry(ckpt_dir), "bomb.onnx", "trial run|memory|smoke inference")


def test_slow_checkpoint_is_refused_by_the_latency_budget(ckpt_dir: Path) -> None:
    registry = CheckpointRegistry(ckpt_dir, FAST)
    registry.activate("a.onnx")
    registry.probe_config = ProbeConfig(max_latency_ms=1e-6)
    _refused(registry, "b.onnx", "budget")


def test_trial_run_reports_what_it_measured(ckpt_dir: Path) -> None:
    result = probe_checkpoint((ckpt_dir / "a.onnx").read_bytes(), ProbeConfig())
    assert 0 < result.max_latency_ms < ProbeConfig().max_latency_ms
    assert 0 < result.peak_rss_mb < ProbeConfig().max_memory_mb


def test_operators_off_the_allow_list_and_subgraphs_are_refused(ckpt_dir: Path) -> None:
    def custom_op(model: onnx.ModelProto) -> None:
        model.graph.node.insert(0, helper.make_node("Exec", ["noise"], ["x"], domain="evil.ops"))
        model.opset_import.append(helper.make_opsetid("evil.ops", 1))

    def with_if(model: onnx.ModelProto) -> None:
        branch = helper.make_graph(
            [helper.make_node("Constant", [], ["y"], value_float=1.0)],
            "branch",
            [],
            [helper.make_tensor_value_info("y", TensorProto.FLOAT, [])],
        )
        model.graph.node.insert(
            0, helper.make_node("If", ["cond"], ["z"], then_branch=branch, else_branch=branch)
        )

    for name, edit, match in (
        ("custom.onnx", custom_op, "allow-list"),
        ("if.onnx", with_if, "subgraph"),
    ):
        data = _rewrite(build_checkpoint(ckpt_dir / name, seed=6), edit).read_bytes()
        with pytest.raises(CheckpointError, match=match):
            check_model_bytes(data)
    registry = _active_registry(ckpt_dir)
    _refused(registry, "custom.onnx", "allow-list")


def test_shipped_kinds_of_graph_pass_the_static_checks(ckpt_dir: Path) -> None:
    ops = check_model_bytes((ckpt_dir / "a.onnx").read_bytes())
    assert {"MatMul", "ReduceMean", "Tanh"} <= ops


@pytest.mark.parametrize("weights", ["fp32", "int8", "int8dyn"])
def test_every_export_weight_form_passes_the_static_checks(tmp_path: Path, weights: str) -> None:
    from trainer.export import export_random_checkpoint

    path = export_random_checkpoint(tmp_path / f"{weights}.onnx", "tiny", weights=weights)
    ops = check_model_bytes(path.read_bytes())
    quantized = {"fp32": "Gemm", "int8": "MatMulNBits", "int8dyn": "MatMulInteger"}[weights]
    assert quantized in ops


def test_a_name_with_a_trailing_newline_is_not_a_name(ckpt_dir: Path) -> None:
    registry = CheckpointRegistry(ckpt_dir, FAST)
    data = (ckpt_dir / "b.onnx").read_bytes()
    for name in ("a.onnx\n", "a.onnx\n.onnx", "c.onnx\r"):
        with pytest.raises(BadCheckpointName):
            registry.upload(name, [data])
    assert sorted(p.name for p in ckpt_dir.glob("*.onnx*")) == ["a.onnx", "b.onnx"]


def test_two_uploads_of_one_new_name_cannot_both_win(ckpt_dir: Path) -> None:
    registry = CheckpointRegistry(ckpt_dir, FAST)
    first, second = (ckpt_dir / "a.onnx").read_bytes(), (ckpt_dir / "b.onnx").read_bytes()
    outcome: list[BaseException | None] = []

    def slow_first() -> Iterator[bytes]:
        yield first[:100]
        # The other upload of the same name starts and finishes while this one is mid-stream.
        thread = threading.Thread(target=lambda: registry.upload("c.onnx", [second]))
        thread.start()
        thread.join()
        yield first[100:]

    try:
        registry.upload("c.onnx", slow_first())
        outcome.append(None)
    except CheckpointExists as exc:
        outcome.append(exc)
    assert isinstance(outcome[0], CheckpointExists)
    assert (ckpt_dir / "c.onnx").read_bytes() == second
    assert not list(ckpt_dir.glob(".c.onnx.*"))  # no temp file left behind


def test_active_record_is_restored_only_while_the_file_has_its_id(ckpt_dir: Path) -> None:
    CheckpointRegistry(ckpt_dir, FAST).activate("a.onnx")
    # Someone swaps the file's contents behind the server's back.
    (ckpt_dir / "a.onnx").write_bytes((ckpt_dir / "b.onnx").read_bytes())
    again = CheckpointRegistry(ckpt_dir, FAST)
    assert again.restore() is None
    assert again.restore("b.onnx") is not None and again.active.name == "b.onnx"
