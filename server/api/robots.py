"""Robots seen and their goals. A goal is range-checked against the active checkpoint, then
published as a protocol `Goal` on the robot's goal channel; out of range, nothing is published."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, status

from protocol import ProtocolError, validate_id
from protocol.spaces import GOAL_FIELDS
from server.api.deps import FleetDep, RegistryDep, ServiceDep, TokenDep
from server.api.models import GoalIn, GoalOut
from server.fleet import goal_dict

router = APIRouter(prefix="/robots", tags=["robots"])


def _robot_id(robot_id: str) -> str:
    try:
        return validate_id(robot_id)
    except ProtocolError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, exc.message) from exc


@router.get("")
def list_robots(fleet: FleetDep) -> list[dict[str, Any]]:
    """Every robot present now: holding a liveliness token and heard from in the last 30 s."""
    return fleet.robots()


@router.get("/{robot_id}/goal", responses={404: {"description": "no goal sent to this robot yet"}})
def get_goal(robot_id: str, fleet: FleetDep) -> GoalOut:
    """The last goal this server published for the robot."""
    goal = fleet.goal_of(_robot_id(robot_id))
    if goal is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no goal sent to {robot_id!r} yet")
    return GoalOut(**goal)


@router.put(
    "/{robot_id}/goal",
    responses={
        401: {"description": "missing token"},
        403: {"description": "wrong token"},
        409: {"description": "no active checkpoint"},
        422: {"description": "out of the checkpoint's goal ranges"},
    },
)
def put_goal(
    robot_id: str, body: GoalIn, _: TokenDep, registry: RegistryDep, service: ServiceDep
) -> GoalOut:
    """Validate against the active checkpoint's goal ranges, publish on Zenoh, remember it."""
    robot_id = _robot_id(robot_id)
    active = registry.active
    if active is None:
        raise HTTPException(status.HTTP_409_CONFLICT, "no active checkpoint: goal ranges unknown")
    values = body.model_dump()
    errors = [
        f"`{name}` must be in [{lo}, {hi}]. Got {values[name]}."
        for name in GOAL_FIELDS
        for lo, hi in [active.engine.goal_ranges[name]]
        if not lo <= values[name] <= hi
    ]
    if errors:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            {"errors": errors, "goal_ranges": active.engine.goal_ranges},
        )
    goal = service.publish_goal(robot_id, values["vx"], values["yaw_rate"], values["height"])
    return GoalOut(**goal_dict(goal))
