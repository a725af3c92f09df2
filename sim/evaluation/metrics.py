"""Evaluation metrics (pure functions on arrays).

E_v (paper "Evaluation"): |mean measured − commanded| / |commanded| × 100 over the steady part of a
trial (after `steady_after` s), on body-frame forward velocity for forward goals and on yaw rate for
turn goals. The mean is used because yaw rate swings within each stride.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

GAIT_NAMES: tuple[str, ...] = ("trot", "pace", "bound", "pronk")
# In-phase leg groups per gait, legs indexed FR 0, FL 1, RR 2, RL 3.
GAIT_GROUPS: dict[str, tuple[tuple[int, ...], ...]] = {
    "trot": ((0, 3), (1, 2)),
    "pace": ((0, 2), (1, 3)),
    "bound": ((0, 1), (2, 3)),
    "pronk": ((0, 1, 2, 3),),
}
_PAIRS = [(i, j) for i in range(4) for j in range(i + 1, 4)]


def finite_or_none(x: float) -> float | None:
    """NaN (an undefined metric) becomes None so that the JSON stays strict."""
    return float(x) if np.isfinite(x) else None


def tracked_quantity(goal: np.ndarray) -> str:
    """'yaw_rate' for a turn goal (non-zero yaw rate), else 'vx'."""
    return "yaw_rate" if abs(float(goal[1])) > 1e-9 else "vx"


def velocity_error_pct(
    time: np.ndarray, measured: np.ndarray, commanded: float, steady_after: float = 3.0
) -> float:
    """E_v in percent; NaN when the steady part is empty or the command is zero."""
    steady = np.asarray(measured)[np.asarray(time) > steady_after]
    if steady.size == 0 or abs(commanded) < 1e-9:
        return float("nan")
    return float(abs(steady.mean() - commanded) / abs(commanded) * 100.0)


def rms_error(
    time: np.ndarray, measured: np.ndarray, commanded: float, steady_after: float = 3.0
) -> float:
    """Per-step RMS of (measured − commanded) over the steady part, in the quantity's unit."""
    steady = np.asarray(measured)[np.asarray(time) > steady_after]
    if steady.size == 0:
        return float("nan")
    return float(np.sqrt(np.mean((steady - commanded) ** 2)))


def stability_pct(fell: Sequence[bool]) -> float:
    """Share of trials without a fall, in percent."""
    fell = list(fell)
    return float(100.0 * (1.0 - np.mean(fell))) if fell else float("nan")


def _lagged_corr(a: np.ndarray, b: np.ndarray, lag: int) -> float:
    """Correlation of a[t] with b[t + lag] over the overlap."""
    if lag > 0:
        a, b = a[:-lag], b[lag:]
    elif lag < 0:
        a, b = a[-lag:], b[:lag]
    sa, sb = a.std(), b.std()
    if len(a) < 2 or sa < 1e-9 or sb < 1e-9:
        return 0.0
    return float(np.mean((a - a.mean()) * (b - b.mean())) / (sa * sb))


def _lagged_autocorr(legs: np.ndarray, lag: int) -> np.ndarray:
    """`_lagged_corr(x, x, lag)` for every row x of `legs` (legs, T) at once, lag > 0: the same
    reductions along each contiguous row, so the same values, without a Python call per leg."""
    a, b = legs[:, :-lag], legs[:, lag:]
    sa, sb = a.std(axis=1), b.std(axis=1)
    cov = np.mean((a - a.mean(axis=1, keepdims=True)) * (b - b.mean(axis=1, keepdims=True)), axis=1)
    ok = (sa >= 1e-9) & (sb >= 1e-9) & (a.shape[1] >= 2)
    return np.where(ok, cov / np.where(ok, sa * sb, 1.0), 0.0)


def stride_period(contacts: np.ndarray, lags: tuple[int, int] = (5, 30)) -> int:
    """Dominant stride period in ticks: the lag maximizing the feet's mean autocorrelation."""
    legs = np.ascontiguousarray(np.asarray(contacts, dtype=np.float64).T)  # (4, T): rows contiguous
    candidates = range(lags[0], min(lags[1], legs.shape[1] // 2) + 1)
    if not candidates:
        return lags[0]
    auto = [np.mean(_lagged_autocorr(legs, lag)) for lag in candidates]
    return int(list(candidates)[int(np.argmax(auto))])


def gait_scores(contacts: np.ndarray) -> dict[str, float]:
    """Score each gait from a contact window (T, 4).

    Per leg pair, in-phase evidence r = corr(lag 0) − corr(lag ½ stride), which does not depend on the
    duty factor; a gait's score is the mean over the six pairs of (+r for pairs it moves in phase,
    −r otherwise).
    """
    c = np.asarray(contacts, dtype=np.float64)
    half = max(1, round(stride_period(c) / 2))
    rel = {}
    for i, j in _PAIRS:
        shifted = 0.5 * (
            _lagged_corr(c[:, i], c[:, j], half) + _lagged_corr(c[:, i], c[:, j], -half)
        )
        rel[i, j] = _lagged_corr(c[:, i], c[:, j], 0) - shifted
    scores = {}
    for gait, groups in GAIT_GROUPS.items():
        same = {(i, j) for g in groups for i in g for j in g if i < j}
        scores[gait] = float(np.mean([rel[p] if p in same else -rel[p] for p in _PAIRS]))
    return scores


def classify_gait(contacts: np.ndarray, min_swing_share: float = 0.05) -> str:
    """'trot' | 'pace' | 'bound' | 'pronk' from a contact window (T, 4); 'stand' if feet barely lift."""
    c = np.asarray(contacts, dtype=bool)
    if c.size == 0 or (~c).mean() < min_swing_share:
        return "stand"
    scores = gait_scores(c)
    return max(scores, key=scores.get)


def window_gaits(
    time: np.ndarray, contacts: np.ndarray, window: float = 1.0, hop: float | None = None
) -> list[str]:
    """The gait of each whole `window`-second window from the first sample on, one starting every
    `hop` seconds (default `window`: back to back); [] when the record is shorter than a window."""
    time, contacts = np.asarray(time), np.asarray(contacts)
    labels: list[str] = []
    if len(time) == 0:
        return labels
    start = float(time[0])
    while start + window <= float(time[-1]) + 1e-9:
        sel = (time >= start) & (time < start + window)
        labels.append(classify_gait(contacts[sel]))
        start += window if hop is None else hop
    return labels


def dominant_gait(shares: dict[str, float]) -> str:
    """The gait with the largest share (`gait_share`'s output); 'none' when nothing was classified
    (a trial that fell before its steady part). A tie goes to the first name in the shares' order,
    which is alphabetical (bound, pace, pronk, stand, trot): a small bias, kept so the counts
    committed from these files reproduce (75 of the 22,115 committed trials tie, 6 of them pace
    and trot, all read as pace)."""
    return max(shares, key=shares.get) if shares else "none"


def gait_share(
    time: np.ndarray, contacts: np.ndarray, window: float = 1.0, steady_after: float = 3.0
) -> dict[str, float]:
    """Share of `window`-second windows of the steady part classified as each gait."""
    time = np.asarray(time)
    mask = time > steady_after
    t, c = time[mask], np.asarray(contacts)[mask]
    if len(t) == 0:
        return {}
    labels = window_gaits(t, c, window) or [classify_gait(c)]
    names, counts = np.unique(labels, return_counts=True)
    return {str(n): float(k / len(labels)) for n, k in zip(names, counts, strict=True)}
