"""The robot client's one typed config, validated where it is built."""

from __future__ import annotations

import math
import socket
from dataclasses import dataclass, field

from pydantic import Field, model_validator

from protocol import go1
from protocol.codec import MAX_HISTORY
from protocol.keys import DEFAULT_PREFIX, validate_id
from protocol.session import ZenohConfig, ZenohSettings
from protocol.spaces import CONTROL_DT, DEFAULT_HISTORY, GOAL_DIM, GOAL_FIELDS
from robot_client.modes import SafetyConfig

# Stand-in-place goal used until the first goal arrives: vx m/s, yaw rate rad/s, height m.
DEFAULT_GOAL: tuple[float, float, float] = tuple(go1.DEFAULT_GOAL[f] for f in GOAL_FIELDS)


@dataclass(frozen=True)
class RobotClientConfig:
    """Everything one simulated robot needs. Defaults: real time, a peer session, nominal dynamics."""

    robot_id: str = "go1"
    zenoh: ZenohConfig = field(default_factory=ZenohConfig)
    prefix: str = DEFAULT_PREFIX
    lockstep: bool = False  # wait for every reply (deterministic) instead of the wall clock
    realtime_factor: float = 1.0  # real-time mode: simulated seconds per wall second
    reply_timeout: float = 5.0  # s, lockstep: longest wait for one reply
    startup_wait: float = 10.0  # s to wait for a reachable policy before tick 0 (then start anyway)
    # h tokens per request until the server names the active checkpoint's h (then that one).
    history: int = DEFAULT_HISTORY
    default_goal: tuple[float, float, float] = DEFAULT_GOAL
    seed: int = 0  # episode e resets the simulator with seed + e
    randomize: bool = False  # draw per-episode dynamics (sim.randomization) instead of nominal
    episode_ticks: int | None = None  # end an episode after this many ticks (None: only on a fall)
    reset_on_fall: bool = True
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    publish: bool = True  # RobotState and Telemetry every tick
    keep_records: bool = True  # per-tick records in the run summary (tests, evaluation)
    video_path: str | None = None  # write an MP4 of the run (offscreen rendering)
    video_fps: int = 25
    rerun: str = ""  # log the run for the Rerun viewer: a .rrd path or a rerun+http:// address
    control_dt: float = CONTROL_DT
    # Server ids whose replies count; empty: any server holding a liveliness token.
    trusted_servers: tuple[str, ...] = ()
    # rad/s per rad: the heading hold between the goal and the policy (sim.heading_hold); 0 = off.
    # On by default: alone, go1_walk turns 20.4-23.6 % off the goal on a second Go1 description;
    # with the hold every goal of 300 trials is within 12.8 %, and with the stand hold too both
    # DDPMs kept 45 of 45 goal schedules up (docs/results.md, "The heading hold"). The evaluation's
    # default stays off: it measures the policy.
    heading_gain: float = 1.0
    # s of unbroken stop goal after which the robot holds its stand itself (sim.stand_hold); 0 = off.
    # On by default: told to stand 20 s or to stop 8 s, the shipped DDPMs alone fell in 8 of 180
    # (go1_walk) and 27 of 90 (go1_multiskill) trials, with the hold after 1 s in 0 and 1 of 90
    # (docs/results.md, "The stand hold"). The evaluation's default stays off: it measures the policy.
    stand_after: float = 1.0

    def __post_init__(self) -> None:
        validate_id(self.robot_id)
        for server_id in self.trusted_servers:
            validate_id(server_id.strip(), "trusted_servers")
        if not self.realtime_factor > 0.0 or not math.isfinite(self.realtime_factor):
            raise ValueError(f"`realtime_factor` must be > 0. Got {self.realtime_factor}.")
        if not self.reply_timeout > 0.0:
            raise ValueError(f"`reply_timeout` must be > 0. Got {self.reply_timeout}.")
        if self.startup_wait < 0.0:
            raise ValueError(f"`startup_wait` must be >= 0. Got {self.startup_wait}.")
        if not 1 <= self.history <= MAX_HISTORY:
            raise ValueError(f"`history` must be in 1..{MAX_HISTORY}. Got {self.history}.")
        if len(self.default_goal) != GOAL_DIM or not all(map(math.isfinite, self.default_goal)):
            raise ValueError(
                f"`default_goal` must be {GOAL_DIM} finite numbers. Got {self.default_goal}."
            )
        if not (math.isfinite(self.heading_gain) and 0.0 <= self.heading_gain <= 5.0):
            raise ValueError(f"`heading_gain` must be in [0, 5]. Got {self.heading_gain}.")
        if not (math.isfinite(self.stand_after) and 0.0 <= self.stand_after <= 60.0):
            raise ValueError(
                f"`stand_after` must be in [0, 60] s (0: off). Got {self.stand_after}."
            )
        if self.episode_ticks is not None and self.episode_ticks < 1:
            raise ValueError(f"`episode_ticks` must be >= 1 or None. Got {self.episode_ticks}.")
        if not 1 <= self.video_fps <= round(1.0 / self.control_dt):
            raise ValueError(
                f"`video_fps` must be in 1..{round(1.0 / self.control_dt)}. Got {self.video_fps}."
            )


_DEFAULT = RobotClientConfig()


class RobotSettings(ZenohSettings):
    """What `diffuseloco robot` can be told (flags, DIFFUSELOCO_* variables, a config file);
    `client_config()` is the RobotClientConfig they describe, checked when the settings are built."""

    robot_id: str = Field(_DEFAULT.robot_id, description="robot id, or `auto` for the host name")
    lockstep: bool = Field(
        False, description="wait for every reply (deterministic) instead of the wall clock"
    )
    realtime_factor: float = Field(
        _DEFAULT.realtime_factor,
        description="simulated seconds per wall second in real-time mode",
    )
    duration: float = Field(0.0, ge=0.0, description="simulated seconds; 0 = until Ctrl-C")
    video: str = Field("", description="write an MP4 of the run here (rendered at the end)")
    rerun: str = Field(
        "",
        description="log the run for the Rerun viewer: FILE.rrd or a rerun+http:// viewer "
        "address (extra: rerun)",
    )
    seed: int = Field(_DEFAULT.seed, description="episode e uses seed+e")
    history: int = Field(
        _DEFAULT.history,
        description="h tokens per request until the server names the active checkpoint's h, "
        "which the robot then follows (also after a checkpoint swap)",
    )
    default_height: float = Field(
        go1.HOME_TRUNK_HEIGHT,
        description="base height (m) of the stand-in-place goal used until a goal arrives",
    )
    reply_timeout: float = Field(_DEFAULT.reply_timeout, description="s, lockstep wait per reply")
    startup_wait: float = Field(
        _DEFAULT.startup_wait,
        description="s to wait for a reachable policy server before tick 0, then start in SAFE",
    )
    randomize: bool = Field(False, description="random dynamics per episode")
    trusted_servers: str = Field(
        "",
        description="comma-separated server ids whose replies count; empty: any server holding "
        "a liveliness token",
    )
    episode_ticks: int = Field(0, ge=0, description="reset every N ticks (0: on falls only)")
    heading_gain: float = Field(
        _DEFAULT.heading_gain,
        description="rad/s per rad: hold the heading the goal's yaw rate asks for (integrated gyro, "
        "sim.heading_hold) (default 1); 0 leaves the goal as set",
    )
    stand_after: float = Field(
        _DEFAULT.stand_after,
        description="s of unbroken stop goal after which the robot holds its stand pose itself "
        "(sim.stand_hold) until a moving goal arrives (default 1); 0 leaves standing to the policy",
    )
    json_out: str = Field(
        "", description="write the run summary JSON here", json_schema_extra={"flag": "--json"}
    )

    @model_validator(mode="after")
    def _valid_client(self) -> RobotSettings:
        self.client_config()  # a bad value fails here, naming its field
        return self

    def client_config(self) -> RobotClientConfig:
        # `auto` names the robot after its host, so `docker compose --scale` gives distinct ids.
        robot_id = socket.gethostname() if self.robot_id == "auto" else self.robot_id
        return RobotClientConfig(
            robot_id=robot_id,
            zenoh=self.zenoh(),
            prefix=self.zenoh_prefix,
            lockstep=self.lockstep,
            realtime_factor=self.realtime_factor,
            reply_timeout=self.reply_timeout,
            startup_wait=self.startup_wait,
            history=self.history,
            default_goal=(0.0, 0.0, self.default_height),
            seed=self.seed,
            randomize=self.randomize,
            episode_ticks=self.episode_ticks or None,
            keep_records=False,
            video_path=self.video or None,
            rerun=self.rerun,
            trusted_servers=tuple(t for t in self.trusted_servers.split(",") if t.strip()),
            heading_gain=self.heading_gain,
            stand_after=self.stand_after,
        )


class RecordSettings(ZenohSettings):
    """What `diffuseloco record` can be told."""

    out: str = Field(description="zarr store to write, e.g. data/recorded.zarr")
    duration: float = Field(0.0, ge=0.0, description="s of wall time; 0 = until Ctrl-C")
