"""Gait after the return to POLICY, falls and SAFE ticks, per file of run.sh.

    .venv/bin/python results/eval/fault_reentry/summary.py results/eval/fault_reentry/*.json
"""

import json
import sys
from collections import Counter


def main() -> None:
    for path in sys.argv[1:]:
        with open(path) as f:
            report = json.load(f)
        trials = report["trials"]
        after = Counter(str(t["gait_after"]) for t in trials)
        before = Counter(str(t["gait_before"]) for t in trials)
        safe = [t["mode_ticks"].get("safe", 0) for t in trials]
        print(
            f"{path}: reentry {report['config']['reentry_ticks']}, {len(trials)} trials, "
            f"falls {sum(t['falls'] for t in trials)}, back in POLICY "
            f"{sum(t['back_in_policy'] for t in trials)}, SAFE ticks {min(safe)}-{max(safe)}; "
            f"gait before {dict(before.most_common())}, after {dict(after.most_common())}"
        )
        for vx in sorted({t["vx"] for t in trials}):
            row = Counter(str(t["gait_after"]) for t in trials if t["vx"] == vx)
            print(f"  vx {vx}: after {dict(row.most_common())}")


if __name__ == "__main__":
    main()
