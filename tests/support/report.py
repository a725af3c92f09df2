"""The reliability suite's results sink (the README's numbers, written as JSON at the end of the
session) and a reader for one sample of the server's Prometheus metrics."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path
from typing import Any

REPORT_ENV = "DIFFUSELOCO_RELIABILITY_REPORT"
DEFAULT_REPORT = Path("runs/reliability/report.json")


def metric_value(metrics_text: str, name: str, **labels: str) -> float:
    """One sample from a Prometheus exposition (0 when absent)."""
    want = ",".join(f'{k}="{v}"' for k, v in sorted(labels.items()))
    for line in metrics_text.splitlines():
        if line.startswith("#"):
            continue
        head, _, value = line.rpartition(" ")
        metric, _, rest = head.partition("{")
        if metric == name and rest.rstrip("}") == want:
            return float(value)
    return 0.0


class Report:
    """Numbers the suite gathers for the README table; written as JSON at the end of the session."""

    def __init__(self) -> None:
        self.sections: dict[str, dict[str, Any]] = {}
        self._lock = threading.Lock()

    def add(self, section: str, **values: Any) -> None:
        with self._lock:
            self.sections.setdefault(section, {}).update(values)

    def count(self, section: str, key: str, n: int = 1) -> None:
        with self._lock:
            bucket = self.sections.setdefault(section, {})
            bucket[key] = bucket.get(key, 0) + n

    def write(self) -> Path | None:
        if not self.sections:
            return None
        path = Path(os.environ.get(REPORT_ENV, DEFAULT_REPORT))
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(self.sections, indent=2, sort_keys=True, default=str))
        except OSError:
            return None
        return path
