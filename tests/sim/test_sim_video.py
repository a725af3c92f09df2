"""`diffuseloco eval --video` from a fresh process with no GL variables set, as a new user runs it:
the command must choose the headless backend before mujoco is imported, and the frames must move."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np


def test_eval_video_renders_a_walking_trial(tmp_path: Path) -> None:
    import imageio.v2 as imageio

    video = tmp_path / "trial.mp4"
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    cmd = [
        sys.executable,
        "-m",
        "diffuseloco_cli.main",
        "eval",
        "--policy",
        "expert:trot",
        "--goal",
        "0.5,0,0.27",
        "--trials",
        "1",
        "--duration",
        "1",
        "--nominal",
        "--video",
        str(video),
    ]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    frames = np.stack(imageio.mimread(video))  # (T, H, W, 3) uint8
    assert frames.shape[0] >= 20 and frames.shape[-1] == 3
    assert frames.std() > 5.0, "frames are blank"
    # the robot walks, so consecutive frames differ well beyond codec noise
    diffs = np.abs(np.diff(frames.astype(np.int16), axis=0)).mean(axis=(1, 2, 3))
    assert (diffs > 0.5).mean() > 0.5, diffs
