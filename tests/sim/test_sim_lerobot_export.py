"""`diffuseloco dataset export DATA.zarr --format lerobot --out DIR` on a freshly collected dataset:
the LeRobot v3.0 files hold the same frames, and LeRobot's own LeRobotDataset loads them (only
where the optional `lerobot` extra is installed; it needs its own environment, see the README)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from sim.dataset import LocomotionDataset


@pytest.fixture(scope="module")
def collected(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from sim.collect import CollectConfig, collect

    out = tmp_path_factory.mktemp("collect") / "go1.zarr"
    config = CollectConfig(
        out=str(out), transitions=400, workers=1, experts=("trot", "pace"), episode_time=(2.0, 3.0)
    )
    collect(config, show_progress=False)
    return out


@pytest.fixture(scope="module")
def exported(collected: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("lerobot") / "go1"
    cmd = [sys.executable, "-m", "diffuseloco_cli.main", "dataset", "export", str(collected)]
    cmd += ["--format", "lerobot", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "LeRobot v3.0" in done.stdout
    return out


def test_layout_holds_the_collected_frames(collected: Path, exported: Path) -> None:
    ds = LocomotionDataset(collected)
    info = json.loads((exported / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 50
    assert (info["total_episodes"], info["total_frames"]) == (ds.n_episodes, ds.n_transitions)
    assert info["features"]["observation.state"]["shape"] == [30]
    assert info["features"]["action"]["names"][0] == "FR_hip"
    frames = pq.read_table(exported / "data" / "chunk-000" / "file-000.parquet")
    assert frames.num_rows == ds.n_transitions
    np.testing.assert_array_equal(
        np.array(frames.column("observation.state").to_pylist(), np.float32), ds.array("state")
    )
    np.testing.assert_array_equal(
        np.array(frames.column("action").to_pylist(), np.float32), ds.array("action")
    )
    np.testing.assert_array_equal(
        np.array(frames.column("observation.goal").to_pylist(), np.float32), ds.array("goal")
    )
    episode = np.array(frames.column("episode_index").to_pylist())
    frame = np.array(frames.column("frame_index").to_pylist())
    for e, sl in enumerate(ds.episode_slices()):
        assert (episode[sl] == e).all() and (frame[sl] == np.arange(sl.stop - sl.start)).all()
    np.testing.assert_allclose(frames.column("timestamp").to_numpy(), frame / 50, atol=1e-6)
    episodes = pq.read_table(exported / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    assert episodes.column("dataset_to_index").to_pylist() == ds.episode_ends.tolist()
    stats = json.loads((exported / "meta" / "stats.json").read_text())
    np.testing.assert_allclose(stats["action"]["mean"], ds.array("action").mean(axis=0), rtol=1e-5)
    tasks = pq.read_table(exported / "meta" / "tasks.parquet").column("__index_level_0__")
    assert set(tasks.to_pylist()) <= {"trot gait", "pace gait"}


def test_lerobot_loads_the_export(collected: Path, exported: Path) -> None:
    lerobot_dataset = pytest.importorskip("lerobot.datasets.lerobot_dataset")  # optional extra
    ds = LocomotionDataset(collected)
    loaded = lerobot_dataset.LeRobotDataset("local/go1", root=exported)
    assert len(loaded) == ds.n_transitions and loaded.num_episodes == ds.n_episodes
    assert loaded.fps == 50
    k = ds.episode_slices()[1].start + 3
    item = loaded[k]
    np.testing.assert_array_equal(item["observation.state"].numpy(), ds.array("state")[k])
    np.testing.assert_array_equal(item["action"].numpy(), ds.array("action")[k])
    np.testing.assert_array_equal(item["observation.goal"].numpy(), ds.array("goal")[k])
    assert int(item["episode_index"]) == 1 and int(item["frame_index"]) == 3
    assert item["task"] in ("trot gait", "pace gait")
    # a horizon of future actions, as a diffusion policy trains on: timestamps agree with fps
    chunked = lerobot_dataset.LeRobotDataset(
        "local/go1", root=exported, delta_timestamps={"action": [0.0, 0.02, 0.04, 0.06]}
    )
    np.testing.assert_array_equal(chunked[k]["action"].numpy(), ds.array("action")[k : k + 4])


def test_export_refuses_a_missing_store(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "diffuseloco_cli.main", "dataset", "export"]
    cmd += [str(tmp_path / "none.zarr"), "--format", "lerobot", "--out", str(tmp_path / "o")]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "dataset export" in done.stderr


def test_export_never_deletes_the_dataset_or_a_foreign_folder(collected: Path, tmp_path) -> None:
    from sim.lerobot_export import export_lerobot

    # --out the dataset itself, or a folder that holds it: refused before anything is touched.
    for out in (collected, collected.parent):
        with pytest.raises(ValueError, match="holds or lies inside"):
            export_lerobot(collected, out)
    with pytest.raises(ValueError, match="holds or lies inside"):
        export_lerobot(collected, collected / "lerobot")
    assert LocomotionDataset(collected).n_episodes > 0
    # A folder of other files is not replaced.
    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "keep.txt").write_text("mine")
    with pytest.raises(ValueError, match="not a LeRobot export"):
        export_lerobot(collected, foreign)
    assert (foreign / "keep.txt").read_text() == "mine"


def test_a_failed_export_leaves_the_earlier_one_whole(collected: Path, tmp_path) -> None:
    from sim.lerobot_export import export_lerobot

    out = tmp_path / "go1"
    info = export_lerobot(collected, out)
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    broken = tmp_path / "broken.zarr"
    subprocess.run(["cp", "-r", str(collected), str(broken)], check=True)
    for chunk in (broken / "data" / "action").rglob("*"):
        if chunk.is_file() and not chunk.name.startswith(".") and chunk.name != "zarr.json":
            chunk.write_bytes(b"not a chunk")
    with pytest.raises(Exception):  # noqa: B017 - whatever the codec raises on a corrupt chunk
        export_lerobot(broken, out)
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before
    assert json.loads((out / "meta" / "info.json").read_text()) == info
    assert not (tmp_path / ".go1.partial").exists()


def test_export_refuses_a_recording_joined_after_tick_0(tmp_path) -> None:
    from protocol.messages import RobotState
    from protocol.spaces import ACTION_DIM, STATE_DIM
    from robot_client.recorder import EpisodeRecorder
    from sim.lerobot_export import export_lerobot

    recorder = EpisodeRecorder()
    for t in range(100, 200):  # the recorder joined a running robot: its first rows are history
        zeros = np.zeros(STATE_DIM, np.float32)
        goal = np.array([0.5, 0.0, 0.27], np.float32)
        recorder.add_state(RobotState("go1", 3, t, t / 50, zeros, np.zeros(ACTION_DIM), goal))
    recorder.write(tmp_path / "rec.zarr")
    with pytest.raises(ValueError, match="history-only rows"):
        export_lerobot(tmp_path / "rec.zarr", tmp_path / "lerobot")
    assert not (tmp_path / "lerobot").exists()
