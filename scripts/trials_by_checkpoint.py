"""How many closed-loop trials the committed eval JSONs hold for one checkpoint file, and how many fell.

    .venv/bin/python scripts/trials_by_checkpoint.py checkpoints/go1_walk.onnx

Counts every `diffuseloco eval` JSON under results/ whose `checkpoint_id` is the file's (the id the
server reports), so a README's "N of N trials stable" is a count, not a sum kept by hand. A run
repeated under another file name (the same suite, goals, seed, description, holds, transport and
drawn dynamics: in process, the same trials) is counted once. Files older than `checkpoint_id`
are not counted.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from server.engine import checkpoint_id_of
from sim.randomization import DESCRIPTION_OWNED

# The stand hold as every file with `stand_after` but no `stand_hold` record ran it: until
# 2026-12-24 20:00 it blended its target into the policy's first actions over 5 ticks.
_HOLD_BEFORE_ITS_RECORD = {"blend_ticks": 25, "extra_damping": 1.0, "reentry_ticks": 5}


def _stand_hold(run: dict) -> dict | None:
    """The stand hold a run's trials ran under (None: off)."""
    if "stand_hold" in run:
        return run["stand_hold"]
    after = run.get("stand_after") or 0.0
    return {"after": after, **_HOLD_BEFORE_ITS_RECORD} if after else None


def _as_applied(dynamics: dict | None, model: str | None) -> dict | None:
    """A trial's dynamics as the env applied them: files written before 2026-12-23 recorded the
    draw on another description too, whose own joint and contact values the env kept."""
    if dynamics is None or model is None:
        return dynamics
    return {**dynamics, **{k: 1.0 for k in DESCRIPTION_OWNED if k in dynamics}}


def tally(checkpoint_id: str, root: Path) -> tuple[Counter[str], Counter[str]]:
    """(trials, falls) per results folder for the eval JSONs that name `checkpoint_id`."""
    trials: Counter[str] = Counter()
    falls: Counter[str] = Counter()
    seen: set[tuple] = set()
    for path in sorted(root.rglob("*.json")):
        try:
            run = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            continue
        if not isinstance(run, dict) or run.get("checkpoint_id") != checkpoint_id:
            continue
        results = run.get("results", [])
        key = (
            run.get("via"),
            run.get("suite"),
            run.get("seed"),
            run.get("model"),
            run.get("heading_gain"),
            json.dumps(_stand_hold(run), sort_keys=True),  # None: no hold (also before it existed)
            # Each trial's drawn dynamics tell apart runs on one seed (a --push run draws kicks, a
            # --friction run its friction), also in files older than the "dynamics" record.
            json.dumps(
                [
                    [r.get("name"), r.get("goal")]
                    + [
                        _as_applied(t.get("dynamics"), run.get("model"))
                        for t in r.get("per_trial", [])
                    ]
                    for r in results
                ],
                sort_keys=True,
            ),
        )
        if key in seen:
            continue
        seen.add(key)
        folder = str(path.parent.relative_to(root))
        for result in results:
            for trial in result.get("per_trial", []):
                trials[folder] += 1
                falls[folder] += bool(trial.get("fell"))
    return trials, falls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--root", type=Path, default=Path("results"))
    args = parser.parse_args()
    checkpoint_id = checkpoint_id_of(args.checkpoint.read_bytes())
    trials, falls = tally(checkpoint_id, args.root)
    for folder in sorted(trials):
        print(f"{folder}: {trials[folder] - falls[folder]} of {trials[folder]} stable")
    total, fell = sum(trials.values()), sum(falls.values())
    print(f"{args.checkpoint} ({checkpoint_id}): {total - fell} of {total} trials stable")


if __name__ == "__main__":
    main()
