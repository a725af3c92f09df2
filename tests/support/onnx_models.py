"""Small signature-correct ONNX checkpoints built with `onnx.helper`, for server tests.

`build_checkpoint` gives a deterministic graph whose output depends on each batch row alone (so
batched and unbatched runs can be compared) and on the noise input; keyword arguments break one
thing at a time for the validation tests. Real exported checkpoints come from
`trainer.export.export_random_checkpoint`, used where it exists.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from protocol import spaces
from protocol.version import PROTOCOL_VERSION

HISTORY = 4  # h of the fake checkpoints unless a test says otherwise (requests must match it)


def default_metadata(
    history: int = HISTORY, horizon: int = 4, sampling_steps: int = 3
) -> dict[str, Any]:
    return {
        "format_version": 1,
        "protocol_version": PROTOCOL_VERSION,
        "state_dim": spaces.STATE_DIM,
        "action_dim": spaces.ACTION_DIM,
        "goal_dim": spaces.GOAL_DIM,
        "history": history,
        "horizon": horizon,
        "sampler": "ddpm",
        "sampling_steps": sampling_steps,
        "train_steps": sampling_steps,
        "goal_ranges": {"vx": [-0.5, 1.0], "yaw_rate": [-1.0, 1.0], "height": [0.2, 0.32]},
        "action_mode": "absolute",
        "pd_gains": {"kp": 40.0, "kd": 1.0},
        "default_goal": {"vx": 0.0, "yaw_rate": 0.0, "height": 0.27},
        "train_config": {"fake": True},
        "dataset_fingerprint": "test",
    }


def build_checkpoint(
    path: str | Path,
    *,
    seed: int = 0,
    history: int = HISTORY,
    horizon: int = 4,
    sampling_steps: int = 3,
    metadata: dict[str, Any] | None = None,
    graph_history: int | None = None,
    state_dim: int = spaces.STATE_DIM,
    output_nan: bool = False,
    input_names: tuple[str, ...] = spaces.ONNX_INPUTS,
) -> Path:
    """Write a checkpoint to `path`; `graph_history` lets the graph disagree with the metadata."""
    rng = np.random.default_rng(seed)
    gh = history if graph_history is None else graph_history
    n, s, ad = horizon, sampling_steps, spaces.ACTION_DIM
    names = dict(zip(spaces.ONNX_INPUTS, input_names, strict=True))
    inputs = [
        helper.make_tensor_value_info(
            names["state_history"], TensorProto.FLOAT, ["B", gh, state_dim]
        ),
        helper.make_tensor_value_info(names["action_history"], TensorProto.FLOAT, ["B", gh, ad]),
        helper.make_tensor_value_info(
            names["goal_history"], TensorProto.FLOAT, ["B", gh, spaces.GOAL_DIM]
        ),
        helper.make_tensor_value_info(names["noise"], TensorProto.FLOAT, ["B", s, n, ad]),
    ]
    output = helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["B", n, ad])
    inits = [
        numpy_helper.from_array(rng.normal(0, 0.1, (state_dim, ad)).astype(np.float32), "W_s"),
        numpy_helper.from_array(
            rng.normal(0, 0.1, (spaces.GOAL_DIM, ad)).astype(np.float32), "W_g"
        ),
        numpy_helper.from_array(np.array([1], np.int64), "axis1"),
        numpy_helper.from_array(np.array([0.1 if not output_nan else np.nan], np.float32), "scale"),
    ]
    nodes = [
        helper.make_node("ReduceMean", [names["state_history"], "axis1"], ["s_mean"], keepdims=0),
        helper.make_node("ReduceMean", [names["goal_history"], "axis1"], ["g_mean"], keepdims=0),
        helper.make_node("ReduceMean", [names["action_history"], "axis1"], ["a_mean"], keepdims=1),
        helper.make_node("MatMul", ["s_mean", "W_s"], ["s_proj"]),
        helper.make_node("MatMul", ["g_mean", "W_g"], ["g_proj"]),
        helper.make_node("Add", ["s_proj", "g_proj"], ["sg"]),
        helper.make_node("Tanh", ["sg"], ["sg_t"]),
        helper.make_node("Unsqueeze", ["sg_t", "axis1"], ["base"]),  # (B,1,12)
        helper.make_node("Add", ["base", "a_mean"], ["base2"]),
        helper.make_node(
            "ReduceSum", [names["noise"], "axis1"], ["noise_sum"], keepdims=0
        ),  # (B,n,12)
        helper.make_node("Mul", ["noise_sum", "scale"], ["noise_term"]),
        helper.make_node("Add", ["base2", "noise_term"], ["actions"]),
    ]
    graph = helper.make_graph(nodes, "fake_denoiser", inputs, [output], initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])
    model.ir_version = 9
    meta = metadata if metadata is not None else default_metadata(history, horizon, sampling_steps)
    helper.set_model_props(model, {spaces.ONNX_METADATA_KEY: json.dumps(meta)})
    path = Path(path)
    onnx.save(model, str(path))
    return path
