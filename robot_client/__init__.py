"""The robot side: a simulated Go1 driven by the remote diffusion policy over Zenoh (docs/architecture.md §4).

    from robot_client import RobotClient, RobotClientConfig
    with RobotClient(RobotClientConfig(robot_id="go1", lockstep=True)) as client:
        summary = client.run(duration=10.0)     # RunSummary, with one TickRecord per tick

Modules: `loop` (the tick), `plan_buffer` (plans by start tick), `modes` (POLICY / PLAN_BUFFER /
SAFE), `clock` (real time vs lockstep), `inference_client` (the one inference query: send it,
classify each answer), `transport` (Zenoh), `remote_policy` (a served checkpoint for evaluation),
`request_stream` (a load generator), `recorder` (`diffuseloco record`), `demo` (`diffuseloco
demo`), `cli`. Heavy dependencies (mujoco, zenoh, zarr) load on first use.
"""

from robot_client.config import DEFAULT_GOAL, RobotClientConfig
from robot_client.loop import RobotClient
from robot_client.modes import SafetyConfig
from robot_client.records import RunSummary, TickRecord

__all__ = [
    "DEFAULT_GOAL",
    "RobotClient",
    "RobotClientConfig",
    "RunSummary",
    "SafetyConfig",
    "TickRecord",
]
