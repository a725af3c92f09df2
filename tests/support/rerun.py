"""Reading a Rerun .rrd file back with Rerun's own reader (the optional `rerun` extra)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def read_rrd(path: Path) -> dict[str, list]:
    """entity path -> its chunks' record batches."""
    import rerun.chunk

    out: dict[str, list] = {}
    for chunk in rerun.chunk.RrdReader(str(path)).stream():
        out.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return out


def scalars(batches: list) -> np.ndarray:
    """(ticks, series) of a Scalars entity."""
    column = "Scalars:scalars"  # the entity's static series names live in other chunks
    rows = [r for b in batches if column in b.schema.names for r in b.column(column).to_pylist()]
    return np.array(rows)
