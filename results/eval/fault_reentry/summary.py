"""Falls (seed, s since the run began), SAFE ticks and the gait after the return to POLICY, per
file of this folder's scripts. Files written before fault_walk.py recorded fall times give none
(their ticks are in logs/: "fell at episode 0 tick T", T x 0.02 s).

    .venv/bin/python results/eval/fault_reentry/summary.py results/eval/fault_reentry/*.json
"""

import json
import sys
from collections import Counter


def main() -> None:
    by_speed: Counter[float] = Counter()
    falls_by_speed: Counter[float] = Counter()
    for path in sys.argv[1:]:
        with open(path) as f:
            report = json.load(f)
        trials = report["trials"]
        after = Counter(str(t["gait_after"]) for t in trials)
        before = Counter(str(t["gait_before"]) for t in trials)
        safe = [t["mode_ticks"].get("safe", 0) for t in trials]
        falls = [(t["seed"], t["vx"], t.get("fall_s")) for t in trials if t["falls"]]
        print(
            f"{path}: reentry {report['config']['reentry_ticks']}, stand blend "
            f"{report['config'].get('stand_blend_ticks', 25)}, {len(trials)} trials, "
            f"falls {sum(t['falls'] for t in trials)} (seed, vx, s: {falls}), back in POLICY "
            f"{sum(t['back_in_policy'] for t in trials)}, SAFE ticks {min(safe)}-{max(safe)}; "
            f"gait before {dict(before.most_common())}, after {dict(after.most_common())}"
        )
        for t in trials:
            by_speed[t["vx"]] += 1
            falls_by_speed[t["vx"]] += t["falls"]
        for vx in sorted({t["vx"] for t in trials}):
            row = Counter(str(t["gait_after"]) for t in trials if t["vx"] == vx)
            print(f"  vx {vx}: after {dict(row.most_common())}")

    for vx in sorted(by_speed):
        print(f"all files, vx {vx}: {falls_by_speed[vx]} falls in {by_speed[vx]} kills")


if __name__ == "__main__":
    main()
