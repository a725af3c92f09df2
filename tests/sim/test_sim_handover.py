"""Handover starts: a policy drives an episode's first ticks, then its expert takes over; the
policy's ticks are history for the trainer, never targets."""

from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path

import numpy as np
import pytest

from server.engine_policy import EnginePolicy
from sim.collect import TAKEOVERS, CollectConfig, HandoverConfig, collect, generate_shard
from sim.dataset import HISTORY_ONLY_ID, LocomotionDataset

WALK = Path(__file__).resolve().parents[2] / "checkpoints" / "go1_walk.onnx"


def _walk_id() -> str:
    return EnginePolicy.from_path(WALK).checkpoint_id


def _config(out: Path, **handover) -> CollectConfig:
    return CollectConfig(
        out=str(out),
        transitions=900,
        workers=2,
        seed=5,
        experts=("trot", "pace"),
        shard_size=450,
        episode_time=(2.0, 3.0),
        handover=HandoverConfig(
            policy=f"checkpoint:{WALK}", checkpoint_id=_walk_id(), **{"ticks": (4, 9), **handover}
        ),
    )


FACTORY = functools.partial(EnginePolicy.from_path, WALK)  # pickles: workers are spawned


@pytest.fixture(scope="module")
def handed_over(tmp_path_factory) -> tuple[Path, CollectConfig, dict]:
    out = tmp_path_factory.mktemp("handover") / "h.zarr"
    cfg = _config(out, probability=1.0)
    summary = collect(cfg, show_progress=False, policy_factory=FACTORY)
    return out, cfg, summary


def test_every_episode_starts_under_the_policy_then_its_expert_takes_over(handed_over) -> None:
    out, cfg, summary = handed_over
    ds = LocomotionDataset(out)
    eid = ds.array("expert_id")
    policy_rows, handed = 0, 0
    for sl in ds.episode_slices():
        ids = eid[sl]
        led = int(np.argmax(ids != HISTORY_ONLY_ID))  # ticks before the expert's first
        lo, hi = cfg.handover.ticks
        # A shard's last episode, cut to fill it, may be too short to hand over: expert only.
        assert lo <= led <= hi or (led == 0 and len(ids) <= hi)
        assert (ids[:led] == HISTORY_ONLY_ID).all() and (ids[led:] >= 0).all()
        policy_rows, handed = policy_rows + led, handed + (led > 0)
    assert summary["handover"]["transitions"] == policy_rows > 0
    assert summary["handover"]["episodes"] == handed >= ds.n_episodes - 2  # 2 shards
    assert ds.attrs["handover"] == dataclasses.asdict(cfg.handover) | {"ticks": [4, 9]}
    assert json.loads((out.parent / "summary.json").read_text())["handover"]["checkpoint_id"]


def test_the_policy_ticks_are_history_but_never_targets(handed_over) -> None:
    from trainer.dataset import WindowSampler, load_zarr

    data = load_zarr(handed_over[0])
    sampler = WindowSampler(data, np.arange(data.num_episodes), history=16, horizon=4)
    idx = sampler.indices(np.arange(len(sampler)))
    assert (data.expert_ids[idx["action"][:, 0]] != HISTORY_ONLY_ID).all()
    assert (data.expert_ids[idx["state"]] == HISTORY_ONLY_ID).any()
    # One window per expert tick, less the tick 0 of an episode that starts with its expert.
    expert_starts = (data.expert_ids[data.episode_starts] != HISTORY_ONLY_ID).sum()
    assert len(sampler) == int((data.expert_ids != HISTORY_ONLY_ID).sum() - expert_starts)


def test_the_lerobot_export_refuses_handover_ticks(handed_over, tmp_path: Path) -> None:
    from sim.lerobot_export import export_lerobot

    with pytest.raises(ValueError, match="handover ticks"):
        export_lerobot(handed_over[0], tmp_path / "lerobot")


def test_handover_collection_is_deterministic_for_a_seed(handed_over, tmp_path: Path) -> None:
    out, cfg, _ = handed_over
    again = dataclasses.replace(cfg, out=str(tmp_path / "again.zarr"), workers=1)
    collect(again, show_progress=False, policy_factory=FACTORY)
    a, b = LocomotionDataset(out), LocomotionDataset(again.out)
    for key in ("state", "action", "expert_id"):
        np.testing.assert_array_equal(a.array(key), b.array(key))


def test_the_fingerprint_names_the_handover_and_its_takeover_and_old_configs_keep_theirs(
    tmp_path: Path,
) -> None:
    cfg = _config(tmp_path / "x.zarr", probability=0.5)
    plain = dataclasses.replace(cfg, handover=None)
    assert cfg.fingerprint() != plain.fingerprint()
    other = dataclasses.replace(
        cfg, handover=dataclasses.replace(cfg.handover, checkpoint_id="0" * 16)
    )
    assert other.fingerprint() != cfg.fingerprint()
    # go1_walk_v6n's recipe (docs/results.md, Dataset) still hashes to the fingerprint its store carries.
    from sim.randomization import DynamicsRanges

    walk_data = CollectConfig(
        out="data/go1_walk_v6n.zarr",
        transitions=1_000_000,
        experts=("trot", "pace"),
        episode_time=(5.0, 15.0),
        ranges=DynamicsRanges(action_noise_probability=0.5),
    )
    assert walk_data.fingerprint() == "822ff7b405d94e35"
    # The handover recipes of questions 6 and 7 (docs/results.md) with the takeover each dataset was
    # collected with hash to their stores' fingerprints; the default takeover is other data.
    handover = HandoverConfig(
        policy="checkpoint:results/eval/history/walk_h16_12m_startpace90_s1.onnx",
        checkpoint_id="f0a1fc614101eecf",
        probability=0.33,
        ticks=(5, 90),
    )
    walk_handover = dataclasses.replace(walk_data, transitions=1_500_000, handover=handover)
    fingerprints = {
        takeover: dataclasses.replace(
            walk_handover, handover=dataclasses.replace(handover, takeover=takeover)
        ).fingerprint()
        for takeover in TAKEOVERS
    }
    assert fingerprints["reset"] == "ee51dc36b7100f9d"  # go1_walk_handover
    assert fingerprints["at_speed"] == "061911df66270151"  # go1_walk_takeover
    assert walk_handover.fingerprint() == fingerprints["at_speed_in_stride"]
    assert len({*fingerprints.values(), walk_data.fingerprint()}) == 4
    with pytest.raises(ValueError, match="takeover"):
        dataclasses.replace(handover, takeover="brake")


def test_a_policy_that_always_falls_stops_the_shard_instead_of_spinning(tmp_path: Path) -> None:
    class Collapse:  # legs to the joint limits at once: down within a few ticks
        history, horizon, checkpoint_id = 1, 1, _walk_id()

        def reset(self, seed: int | None = None) -> None: ...

        def __call__(self, states, prev_actions, goals) -> np.ndarray:
            return np.tile(np.array([0.0, 2.5, -0.9]), 4)[None]

    cfg = _config(tmp_path / "x.zarr", probability=1.0, ticks=(90, 99))
    cfg = dataclasses.replace(cfg, episode_time=(4.0, 5.0), goal_interval=(2.5, 3.0))
    with pytest.raises(RuntimeError, match="in a row"):
        generate_shard(cfg, 0, 400, policy_factory=Collapse)


def test_bad_handover_settings_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="probability"):
        _config(tmp_path / "x.zarr", probability=0.0)
    with pytest.raises(ValueError, match="ticks"):
        _config(tmp_path / "x.zarr", ticks=(0, 5))
    with pytest.raises(ValueError, match="first goal change"):
        _config(tmp_path / "x.zarr", ticks=(5, 200))  # 4 s > the first goal's 2 s at least
    stale = dataclasses.replace(
        _config(tmp_path / "x.zarr"), handover=HandoverConfig(f"checkpoint:{WALK}", "0" * 16)
    )
    with pytest.raises(ValueError, match="not the 0000"):
        generate_shard(stale, 0, 100, policy_factory=FACTORY)
    with pytest.raises(ValueError, match="policy_factory"):
        generate_shard(_config(tmp_path / "x.zarr"), 0, 100)


def test_collect_settings_name_the_handover_weights_and_refuse_bad_ones(tmp_path: Path) -> None:
    from diffuseloco_cli.wiring import register_components
    from sim.cli import CollectSettings

    register_components()
    spec = f"checkpoint:{WALK}"
    cfg = CollectSettings(
        out="x.zarr", handover_policy=spec, handover_probability=0.3, handover_ticks="2,20"
    ).collect_config()
    assert cfg.handover == HandoverConfig(spec, _walk_id(), 0.3, (2, 20), "at_speed_in_stride")
    older = CollectSettings(out="x.zarr", handover_policy=spec, handover_takeover="at_speed")
    assert older.collect_config().handover.takeover == "at_speed"
    assert CollectSettings(out="x.zarr").collect_config().handover is None
    corrupt = tmp_path / "corrupt.onnx"
    corrupt.write_bytes(b"not a model")
    for bad, match in [
        ({"handover_policy": "expert:trot"}, "learned policy"),
        ({"handover_policy": f"checkpoint:{corrupt}"}, "corrupt.onnx"),
        ({"handover_policy": spec, "handover_ticks": "5"}, "lo,hi"),
        ({"handover_policy": spec, "handover_probability": 1.5}, "probability"),
        ({"handover_policy": spec, "handover_takeover": "brake"}, "takeover"),
    ]:
        with pytest.raises(ValueError, match=match):
            CollectSettings(out="x.zarr", **bad)


def test_hand_over_takes_over_the_way_each_takeover_names() -> None:
    """Only the newest takeover sets the clock from the feet; the older two restart it at the
    gait's start phase, as the datasets collected with them did."""
    from sim.collect import hand_over
    from sim.env import Go1Env
    from sim.experts import EXPERTS

    env = Go1Env()
    env.reset(seed=0)
    walking = EXPERTS["trot"]()
    walking.reset(env.truth())
    for _ in range(107):  # mid-stride, far from the start phase
        env.step(walking.act(env.truth(), np.array([0.5, 0.0, 0.27])))
    phases = {}
    for takeover in TAKEOVERS:
        expert = EXPERTS["trot"]()
        hand_over(expert, env.truth(), takeover)
        phases[takeover] = expert.clock.phase
    start = EXPERTS["trot"]().gait.start_phase
    assert phases["at_speed"] == phases["reset"] == start
    gap = abs(phases["at_speed_in_stride"] - walking.clock.phase)
    assert min(gap, 1.0 - gap) < 0.1 < abs(walking.clock.phase - start)
    with pytest.raises(ValueError, match="takeover"):
        hand_over(EXPERTS["trot"](), env.truth(), "brake")


def test_an_episode_that_begins_standing_is_never_handed_over(tmp_path) -> None:
    cfg = dataclasses.replace(
        _config(tmp_path / "s.zarr", probability=1.0), first_stop_probability=0.5
    )
    collect(cfg, show_progress=False, policy_factory=FACTORY)
    ds = LocomotionDataset(tmp_path / "s.zarr")
    eid, goals = ds.array("expert_id"), ds.array("goal")
    kinds = set()
    for sl in ds.episode_slices():
        standing = goals[sl][0, 0] == 0.0 and goals[sl][0, 1] == 0.0
        handed = bool((eid[sl] == HISTORY_ONLY_ID).any())
        assert not (standing and handed)
        kinds.add((standing, handed))
    assert (True, False) in kinds and (False, True) in kinds
