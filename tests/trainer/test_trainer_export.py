"""ONNX export: parity with DiffusionPolicy.sample, signature, metadata, single-file weights."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from diffuseloco_cli.main import main
from protocol.checkpoint_metadata import CHECKPOINT_METADATA_KEYS
from protocol.spaces import ONNX_INPUTS, ONNX_METADATA_KEY, ONNX_OUTPUTS
from trainer.config import get_config
from trainer.export import export_random_checkpoint, export_run, random_policy, read_metadata
from trainer.train import train

CASES = [("tiny", "ddpm", 10), ("tiny", "ddim", 5), ("tiny/tf-rhc", None, 1)]


def _feed(batch: int, steps: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    home = np.tile([0.0, 0.9, -1.8], 4)
    state = np.concatenate(
        [home + 0.2 * rng.normal(size=(batch, 8, 12)), rng.normal(size=(batch, 8, 18))], axis=-1
    )
    return {
        "state_history": state.astype(np.float32),
        "action_history": (home + 0.2 * rng.normal(size=(batch, 8, 12))).astype(np.float32),
        "goal_history": np.tile([0.4, 0.1, 0.26], (batch, 8, 1)).astype(np.float32),
        "noise": rng.normal(size=(batch, steps, 4, 12)).astype(np.float32),
    }


@pytest.mark.parametrize(("config", "sampler", "steps"), CASES)
def test_onnx_matches_policy_sample(tmp_path, config: str, sampler: str | None, steps: int) -> None:
    path = export_random_checkpoint(tmp_path / "m.onnx", config, sampler=sampler, seed=1)
    policy = random_policy(config, seed=1)
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == list(ONNX_INPUTS)
    assert [o.name for o in sess.get_outputs()] == list(ONNX_OUTPUTS)
    for batch in (1, 5):  # the batch axis is dynamic
        feed = _feed(batch, steps, seed=batch)
        (out,) = sess.run(None, feed)
        with torch.no_grad():
            ref = policy.sample(*(torch.from_numpy(feed[k]) for k in ONNX_INPUTS), sampler=sampler)
        assert out.shape == (batch, 4, 12)
        np.testing.assert_allclose(out, ref.numpy(), atol=1e-4, rtol=0)
    assert read_metadata(path)["sampling_steps"] == steps


def test_noise_changes_ddpm_but_not_regression(tmp_path) -> None:
    for config, sampler, steps in (CASES[0], CASES[2]):
        sess = ort.InferenceSession(
            str(export_random_checkpoint(tmp_path / "m.onnx", config, sampler=sampler)),
            providers=["CPUExecutionProvider"],
        )
        feed = _feed(2, steps)
        a = sess.run(None, feed)[0]
        b = sess.run(None, {**feed, "noise": feed["noise"] + 1.0})[0]
        assert np.allclose(a, b) == (sampler is None)


def test_metadata_complete_and_weights_in_one_file(tmp_path) -> None:
    path = export_random_checkpoint(tmp_path / "m.onnx", "tiny")
    assert [p.name for p in tmp_path.iterdir()] == ["m.onnx"]
    model = onnx.load(str(path))
    onnx.checker.check_model(model)
    assert max(o.version for o in model.opset_import if o.domain in ("", "ai.onnx")) >= 17
    meta = json.loads({p.key: p.value for p in model.metadata_props}[ONNX_METADATA_KEY])
    assert set(CHECKPOINT_METADATA_KEYS) <= set(meta)
    assert meta["format_version"] == 1 and meta["action_mode"] == "absolute"
    assert (meta["history"], meta["horizon"], meta["train_steps"], meta["sampler"]) == (
        8,
        4,
        10,
        "ddpm",
    )
    assert set(meta["goal_ranges"]) == {"vx", "yaw_rate", "height"}
    assert len(meta["stand_action"]) == 12 and meta["name"] == "m"


@pytest.mark.parametrize("graph", ["traced", "fused"])
def test_exported_layers_are_not_merged(tmp_path, graph: str) -> None:
    # Identical layers would be deduplicated into shared initializers by the exporter. The fused
    # graph precomputes the timestep MLP into per-step constants, so its weights are not carried.
    path = export_random_checkpoint(tmp_path / "m.onnx", "tiny", graph=graph)
    network = random_policy("tiny").network
    n_params = sum(p.numel() for p in network.parameters())
    if graph == "fused":
        n_params -= sum(p.numel() for p in network.time_encoder.parameters())
    n_init = sum(int(np.prod(t.dims)) for t in onnx.load(str(path)).graph.initializer)
    assert n_init >= 0.9 * n_params


def test_export_run_from_a_training_run(synthetic_zarr, tmp_path) -> None:
    cfg = get_config("tiny")
    cfg.train = dataclasses.replace(cfg.train, samples=64, batch_size=32, val_fraction=0.25)
    train(synthetic_zarr, cfg, tmp_path / "run", progress=False)
    path = export_run(tmp_path / "run", tmp_path / "ck" / "tiny.onnx", sampler="ddim", steps=5)
    meta = read_metadata(path)
    assert meta["dataset_fingerprint"] == "synthetic-test" and meta["sampler"] == "ddim"
    assert meta["pd_gains"] == {"kp": 40.0, "kd": 1.0}
    assert meta["train_config"]["name"] == "tiny"
    assert meta["trained_gaits"] == ["toy-trot"]  # the dataset's experts, for the control page


def test_int8_weights_quantize_only_the_per_step_matrices(tmp_path) -> None:
    from trainer.onnx_quantize import ONCE_PER_CALL_WEIGHTS

    fp32 = onnx.load(str(export_random_checkpoint(tmp_path / "f.onnx", "tiny", seed=1)))
    path = export_random_checkpoint(tmp_path / "q.onnx", "tiny", seed=1, weights="int8")
    model = onnx.load(str(path))
    ops = [n.op_type for n in model.graph.node]
    assert ops.count("MatMulNBits") > 0 and "Gemm" not in ops
    # Every per-step matrix is 8-bit; the run-once encoders and memory K/V stay fp32.
    run_once = [n for n in model.graph.node if n.op_type == "MatMul" and len(n.input) == 2]
    assert run_once and all(n.input[1].startswith(ONCE_PER_CALL_WEIGHTS) for n in run_once)
    assert len(model.SerializeToString()) < len(fp32.SerializeToString())
    meta = read_metadata(path)
    assert meta["weights"] == "int8" and 0 < meta["weights_parity_max_abs"] < 0.25
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    _assert_lossy_but_close(sess)


def _assert_lossy_but_close(sess) -> None:
    """The 8-bit graph's plan differs from the fp32 policy's on the same inputs, but by < 0.1."""
    policy = random_policy("tiny", seed=1)
    feed = _feed(3, 10)
    (out,) = sess.run(None, feed)
    with torch.no_grad():
        ref = policy.sample(*(torch.from_numpy(feed[k]) for k in ONNX_INPUTS))
    assert 0 < np.abs(out - ref.numpy()).max() < 0.1


def test_int8dyn_quantizes_activations_and_weights_of_the_per_step_matrices(tmp_path) -> None:
    from trainer.onnx_quantize import ONCE_PER_CALL_WEIGHTS

    path = export_random_checkpoint(tmp_path / "q.onnx", "tiny", seed=1, weights="int8dyn")
    model = onnx.load(str(path))
    ops = [n.op_type for n in model.graph.node]
    assert "Gemm" not in ops and "MatMulNBits" not in ops
    assert ops.count("MatMulInteger") == ops.count("DynamicQuantizeLinear") > 0
    run_once = [n for n in model.graph.node if n.op_type == "MatMul" and len(n.input) == 2]
    assert run_once and all(n.input[1].startswith(ONCE_PER_CALL_WEIGHTS) for n in run_once)
    # Per-channel s8 weights: one scale per output column, zero points 0.
    inits = {t.name: onnx.numpy_helper.to_array(t) for t in model.graph.initializer}
    for node in (n for n in model.graph.node if n.op_type == "MatMulInteger"):
        weight, zero = inits[node.input[1]], inits[node.input[3]]
        assert weight.dtype == np.int8 and zero.shape == (weight.shape[1],) and not zero.any()
    meta = read_metadata(path)
    assert meta["weights"] == "int8dyn" and 0 < meta["weights_parity_max_abs"] < 0.25
    # ONNX Runtime runs each per-step matrix as one fused DynamicQuantizeMatMul (MLAS QGEMM).
    opts = ort.SessionOptions()
    opts.optimized_model_filepath = str(tmp_path / "opt.onnx")
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    fused = [n.op_type for n in onnx.load(str(tmp_path / "opt.onnx")).graph.node]
    assert fused.count("DynamicQuantizeMatMul") == ops.count("MatMulInteger")
    assert "MatMulInteger" not in fused
    _assert_lossy_but_close(sess)


@pytest.mark.parametrize("weights", ["int8", "int8dyn"])
def test_quantizing_a_shipped_file_equals_quantizing_at_export(tmp_path, weights: str) -> None:
    """`export CHECKPOINT.onnx --weights W` (no run) writes the graph `export RUN --weights W`
    writes: the same 8-bit weights, the same plans, the fp32 file's metadata with its own parity."""
    fp32 = export_random_checkpoint(tmp_path / "f.onnx", "tiny", seed=1)
    at_export = export_random_checkpoint(tmp_path / "e.onnx", "tiny", seed=1, weights=weights)
    assert main(["export", str(fp32), "--weights", weights, "--out", str(tmp_path / "q.onnx")]) == 0
    from_file = onnx.load(str(tmp_path / "q.onnx"))
    reference = onnx.load(str(at_export))
    inits = {t.name: onnx.numpy_helper.to_array(t) for t in from_file.graph.initializer}
    expected = {t.name: onnx.numpy_helper.to_array(t) for t in reference.graph.initializer}
    assert inits.keys() == expected.keys()
    assert all(np.array_equal(inits[k], expected[k]) for k in inits)
    feed = _feed(3, 10)
    sessions = [
        ort.InferenceSession(str(p), providers=["CPUExecutionProvider"])
        for p in (tmp_path / "q.onnx", at_export)
    ]
    (a,), (b,) = (sess.run(None, feed) for sess in sessions)
    np.testing.assert_array_equal(a, b)
    meta, source = read_metadata(tmp_path / "q.onnx"), read_metadata(fp32)
    assert meta["weights"] == weights and 0 < meta["weights_parity_max_abs"] < 0.25
    for key in ("train_config", "dataset_fingerprint", "sampler", "sampling_steps", "history"):
        assert meta[key] == source[key], key


def test_quantizing_refuses_what_it_cannot_quantize(tmp_path, capsys) -> None:
    int8 = export_random_checkpoint(tmp_path / "q.onnx", "tiny", seed=1, weights="int8")
    traced = export_random_checkpoint(tmp_path / "t.onnx", "tiny", seed=1, graph="traced")
    fp32 = export_random_checkpoint(tmp_path / "f.onnx", "tiny", seed=1)
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    out = str(tmp_path / "out.onnx")
    cases = [
        ([str(int8), "--weights", "int8"], "only an fp32 fused checkpoint"),
        ([str(traced), "--weights", "int8"], "only an fp32 fused checkpoint"),
        ([str(fp32)], "can only be quantized"),
        ([str(fp32), "--weights", "int8", "--sampler", "ddim"], "can only be quantized"),
        ([str(tmp_path / "junk.onnx"), "--weights", "int8"], "diffuseloco export:"),
        ([str(tmp_path / "missing.onnx"), "--weights", "int8"], "diffuseloco export:"),
    ]
    for argv, message in cases:
        assert main(["export", *argv, "--out", out]) == 2, argv
        assert message in capsys.readouterr().err, argv
    assert not (tmp_path / "out.onnx").exists()


def test_int8_weights_need_the_fused_graph(tmp_path) -> None:
    with pytest.raises(ValueError, match="fused graph"):
        export_random_checkpoint(tmp_path / "q.onnx", "tiny", graph="traced", weights="int8")
    with pytest.raises(ValueError, match="fused graph"):
        export_random_checkpoint(tmp_path / "q.onnx", "tiny", graph="traced", weights="int8dyn")
    with pytest.raises(ValueError, match="weights"):
        export_random_checkpoint(tmp_path / "q.onnx", "tiny", weights="int4")


@pytest.mark.parametrize("sampler", ["ddpm", "ddim"])
def test_sample_prediction_exports_with_parity(tmp_path, sampler: str) -> None:
    """A denoiser that predicts the clean actions (with a wider clip) exports in the fused form
    and matches `policy.sample`."""
    cfg = get_config("tiny")
    cfg.model = dataclasses.replace(cfg.model, prediction="sample", clip_sample=1.5)
    policy = random_policy(cfg, seed=2)
    from trainer.export import export_policy

    steps = 10 if sampler == "ddpm" else 5
    path = export_policy(policy, tmp_path / "x0.onnx", config=cfg, sampler=sampler, steps=steps)
    meta = read_metadata(path)
    assert meta["inference_graph"] == "fused" and meta["fused_parity_max_abs"] < 1e-4
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    feed = _feed(3, steps, seed=4)
    (out,) = sess.run(None, feed)
    with torch.no_grad():
        ref = policy.sample(*(torch.from_numpy(feed[k]) for k in ONNX_INPUTS), sampler=sampler)
    np.testing.assert_allclose(out, ref.numpy(), atol=1e-4, rtol=0)


def test_metadata_the_server_would_refuse_fails_at_export(tmp_path) -> None:
    from protocol.checkpoint_metadata import CheckpointMetadataError
    from trainer.export import export_policy

    too_fast = {"vx": [0.0, 5.0], "yaw_rate": [-0.5, 0.5], "height": [0.25, 0.3]}
    out = tmp_path / "refused.onnx"
    with pytest.raises(CheckpointMetadataError, match=r"goal_ranges.vx.*protocol limits"):
        export_policy(
            random_policy("tiny"),
            out,
            config=get_config("tiny"),
            dataset_info={"goal_ranges": too_fast},
        )
    assert not out.exists()  # nothing written
