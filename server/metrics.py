"""Prometheus metrics, one `CollectorRegistry` per service instance (no global state), so two
servers in one process (the replica tests) keep separate counts."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest

_LATENCY_BUCKETS = (0.0002, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
_BATCH_BUCKETS = (1, 2, 4, 8, 16, 32, 64, 128)


class ServerMetrics:
    """Every metric the server exports under `/metrics`."""

    def __init__(self) -> None:
        self.registry = CollectorRegistry(auto_describe=True)
        r = self.registry
        self.requests = Counter(
            "diffuseloco_infer_requests", "Inference queries received", registry=r
        )
        self.replies = Counter(
            "diffuseloco_infer_replies", "Inference replies with actions", registry=r
        )
        self.errors = Counter(
            "diffuseloco_infer_errors", "Inference error replies by code", ["code"], registry=r
        )
        self.batch_size = Histogram(
            "diffuseloco_batch_size", "Requests per ORT call", buckets=_BATCH_BUCKETS, registry=r
        )
        self.infer_seconds = Histogram(
            "diffuseloco_infer_seconds", "ORT call latency", buckets=_LATENCY_BUCKETS, registry=r
        )
        self.queue_seconds = Histogram(
            "diffuseloco_queue_seconds",
            "Time from arrival to batch start",
            buckets=_LATENCY_BUCKETS,
            registry=r,
        )
        self.queue_depth = Gauge("diffuseloco_queue_depth", "Queries waiting", registry=r)
        self.swaps = Counter(
            "diffuseloco_checkpoint_activations", "Checkpoint activations", registry=r
        )
        self.telemetry = Counter(
            "diffuseloco_telemetry_messages", "Telemetry samples received", registry=r
        )
        self.goals = Counter("diffuseloco_goals_published", "Goals published", registry=r)
        self.robots_seen = Gauge("diffuseloco_robots_seen", "Robots heard from", registry=r)

    def render(self) -> bytes:
        return generate_latest(self.registry)
