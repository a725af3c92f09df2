"""The gait each restart resumed in, per restart_probe.py JSON (one stop length per file).

.venv/bin/python results/eval/stand_hold/restarts/summary.py results/eval/stand_hold/restarts/*.json
"""

import argparse
import json
from collections import Counter


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+")
    for path in parser.parse_args().files:
        with open(path) as f:
            report = json.load(f)
        for stop, rows in report["trials"].items():
            resumed = Counter(str(r["gait_after"]) for r in rows)
            falls = [
                r["fell_after_restart_s"] for r in rows if r["fell_after_restart_s"] is not None
            ]
            kept = sum(r["gait_after"] == r["gait_before"] for r in rows)
            print(
                f"{path.rsplit('/', 1)[-1]} stop {stop} s: resumed {dict(resumed)}, "
                f"falls after the restart {len(falls)} {[round(t, 2) for t in falls]}, "
                f"same gait as before the stop {kept} of {len(rows)}"
            )


if __name__ == "__main__":
    main()
