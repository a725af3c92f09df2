"""Generate the Zenoh router's access control with one user per robot, and every client config.

    python deploy/zenoh/make_acl.py --robots go1-0,go1-1            # -> deploy/zenoh/generated/
    python deploy/zenoh/make_acl.py --robots go1-0 --out DIR --connect tcp/127.0.0.1:7447

Writes, non-interactively (passwords from `secrets`; existing ones are kept, so a re-run with
one more robot changes nothing for the others):

    credentials.txt                  user:password per line (router's usrpwd dictionary), 0600
    router-acl.json5                 the router: usrpwd + access_control, default deny
    client-server.json5              for `diffuseloco serve`     (user `server`)
    client-<robot id>.json5          for `diffuseloco robot`     (user = the robot id)
    client-observer.json5            for recorders / dashboards  (user `observer`)
    client-fleet.json5               with --fleet only: one user for robots of any id (weaker)

What each may do (seen from the router; `ingress` = into the router, `egress` = out of it):

    server    declare the inference and checkpoint queryables and reply on them; put goals on
              `robot/*/goal`; watch every robot's state/telemetry and liveliness; hold
              `alive/server/*`.
    <robot>   query only `policy/infer/<robot>` and `policy/checkpoint`; put only its own
              `robot/<robot>/state|telemetry`; receive only `robot/<robot>/goal` (no put there);
              hold only `alive/robot/<robot>`; watch `alive/server/*` (whom to trust).
    observer  watch state, telemetry and liveliness.

So a robot cannot answer inference, set any goal, or speak for another robot. Stdlib only: it
runs on a deployment host without the project installed. The JSON5 written is plain JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import secrets
import sys
from pathlib import Path
from typing import Any

ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,63}$")  # protocol.keys.ID_PATTERN
RESERVED = ("server", "observer", "fleet")
DEFAULT_OUT = Path(__file__).resolve().parent / "generated"
# Inside compose the router file is mounted at /etc/zenoh; the credentials sit beside it.
DEFAULT_DICTIONARY = "/etc/zenoh/generated/credentials.txt"


def _rule(rule_id: str, flows: list[str], messages: list[str], keys: list[str]) -> dict[str, Any]:
    return {
        "id": rule_id,
        "permission": "allow",
        "flows": flows,
        "messages": messages,
        "key_exprs": keys,
    }


def server_rules(p: str) -> list[dict[str, Any]]:
    policy = [f"{p}/policy/infer/*", f"{p}/policy/checkpoint"]
    watch = [f"{p}/robot/*/state", f"{p}/robot/*/telemetry"]
    return [
        _rule("server-answer-in", ["ingress"], ["declare_queryable", "reply"], policy),
        _rule("server-answer-out", ["egress"], ["query"], policy),
        _rule("server-goal", ["ingress"], ["put", "delete"], [f"{p}/robot/*/goal"]),
        _rule("server-goal-seen", ["egress"], ["declare_subscriber"], [f"{p}/robot/*/goal"]),
        _rule("server-watch-in", ["ingress"], ["declare_subscriber"], watch),
        _rule("server-watch-out", ["egress"], ["put"], watch),
        _rule(
            "server-alive-own",
            ["ingress", "egress"],
            ["liveliness_token"],
            [f"{p}/alive/server/*"],
        ),
        _rule(
            "server-alive-robots-in",
            ["ingress"],
            ["declare_liveliness_subscriber", "liveliness_query"],
            [f"{p}/alive/robot/*"],
        ),
        _rule(
            "server-alive-robots-out",
            ["egress"],
            ["liveliness_token", "reply"],
            [f"{p}/alive/robot/*"],
        ),
    ]


def robot_rules(p: str, robot: str, label: str | None = None) -> list[dict[str, Any]]:
    """One robot's rules; `robot="*"` is the shared `fleet` user (any robot id: weaker)."""
    asks = [f"{p}/policy/infer/{robot}", f"{p}/policy/checkpoint"]
    own = [f"{p}/robot/{robot}/state", f"{p}/robot/{robot}/telemetry"]
    goal = [f"{p}/robot/{robot}/goal"]
    r = label or f"robot-{robot}"
    # Declarations are matched by their own key expression: the server declares its queryable
    # on `policy/infer/*` and subscribes to `robot/*/...`, so that is what a robot must be
    # allowed to *see* declared (its querier and publishers wait for a match), while what it
    # may send stays its own keys.
    served = [f"{p}/policy/infer/*", f"{p}/policy/checkpoint"]
    watched = [f"{p}/robot/*/state", f"{p}/robot/*/telemetry"]
    return [
        _rule(f"{r}-ask", ["ingress"], ["query"], asks),
        _rule(f"{r}-answers", ["egress"], ["reply"], asks),
        _rule(f"{r}-server-seen", ["egress"], ["declare_queryable"], served),
        _rule(f"{r}-goal-in", ["ingress"], ["declare_subscriber"], goal),
        _rule(f"{r}-goal-out", ["egress"], ["put", "delete"], goal),
        _rule(f"{r}-publish", ["ingress"], ["put"], own),
        _rule(f"{r}-publish-seen", ["egress"], ["declare_subscriber"], watched),
        # Its own token, and asking whether it is there (the compose healthcheck does).
        _rule(
            f"{r}-alive-own-in",
            ["ingress"],
            ["liveliness_token", "liveliness_query"],
            [f"{p}/alive/robot/{robot}"],
        ),
        _rule(
            f"{r}-alive-own-out",
            ["egress"],
            ["liveliness_token", "reply"],
            [f"{p}/alive/robot/{robot}"],
        ),
        _rule(
            f"{r}-servers-in",
            ["ingress"],
            ["declare_liveliness_subscriber", "liveliness_query"],
            [f"{p}/alive/server/*"],
        ),
        _rule(
            f"{r}-servers-out", ["egress"], ["liveliness_token", "reply"], [f"{p}/alive/server/*"]
        ),
    ]


def observer_rules(p: str) -> list[dict[str, Any]]:
    watch = [f"{p}/robot/*/state", f"{p}/robot/*/telemetry"]
    alive = [f"{p}/alive/**"]
    return [
        _rule("observer-watch-in", ["ingress"], ["declare_subscriber"], watch),
        _rule("observer-watch-out", ["egress"], ["put"], watch),
        _rule(
            "observer-alive-in",
            ["ingress"],
            ["declare_liveliness_subscriber", "liveliness_query"],
            alive,
        ),
        _rule("observer-alive-out", ["egress"], ["liveliness_token", "reply"], alive),
    ]


def router_config(
    prefix: str, robots: list[str], dictionary_file: str, listen: str, fleet: bool = False
) -> dict[str, Any]:
    """The router's whole configuration."""
    groups: list[tuple[str, list[dict[str, Any]]]] = [
        ("server", server_rules(prefix)),
        ("observer", observer_rules(prefix)),
        *((robot, robot_rules(prefix, robot)) for robot in robots),
    ]
    if fleet:
        groups.append(("fleet", robot_rules(prefix, "*", label="fleet")))
    return {
        "mode": "router",
        "listen": {"endpoints": [listen]},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": True}},
        "transport": {"auth": {"usrpwd": {"dictionary_file": dictionary_file}}},
        "access_control": {
            "enabled": True,
            "default_permission": "deny",
            "rules": [rule for _, rules in groups for rule in rules],
            "subjects": [{"id": f"user-{user}", "usernames": [user]} for user, _ in groups],
            "policies": [
                {
                    "id": f"policy-{user}",
                    "subjects": [f"user-{user}"],
                    "rules": [rule["id"] for rule in rules],
                }
                for user, rules in groups
            ],
        },
    }


def client_config(user: str, password: str, connect: str) -> dict[str, Any]:
    return {
        "mode": "client",
        "connect": {"endpoints": [connect]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"auth": {"usrpwd": {"user": user, "password": password}}},
    }


def read_credentials(path: Path) -> dict[str, str]:
    if not path.is_file():
        return {}
    pairs = (line.split(":", 1) for line in path.read_text().splitlines() if ":" in line)
    return {user: password for user, password in pairs}


def _write_private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.chmod(path, 0o600)


def generate(
    out: Path,
    robots: list[str],
    *,
    prefix: str = "diffuseloco",
    connect: str = "tcp/router:7447",
    listen: str = "tcp/[::]:7447",
    dictionary_file: str | None = None,
    fleet: bool = False,
    owner: tuple[int, int] | None = None,
) -> dict[str, str]:
    """Write every file into `out`; returns user -> password."""
    for robot in robots:
        if not ID_PATTERN.fullmatch(robot) or robot in RESERVED:
            raise ValueError(f"robot id {robot!r} is not a valid id or is reserved ({RESERVED})")
    if len(set(robots)) != len(robots):
        raise ValueError(f"robot ids repeat: {robots}")
    out.mkdir(parents=True, exist_ok=True)
    known = read_credentials(out / "credentials.txt")
    users = ["server", "observer", *robots, *(["fleet"] if fleet else [])]
    passwords = {u: known.get(u) or secrets.token_urlsafe(24) for u in users}
    _write_private(out / "credentials.txt", "".join(f"{u}:{passwords[u]}\n" for u in users))
    dictionary = dictionary_file or str(out / "credentials.txt")
    router = router_config(prefix, robots, dictionary, listen, fleet)
    header = (
        f"// Generated by deploy/zenoh/make_acl.py for robots {robots}: edit by re-running it.\n"
    )
    (out / "router-acl.json5").write_text(header + json.dumps(router, indent=2) + "\n")
    for user in users:
        client = client_config(user, passwords[user], connect)
        path = out / f"client-{user}.json5"
        _write_private(path, json.dumps(client, indent=2) + "\n")
        if owner is not None:  # the containers' user must read its own file (0600)
            os.chown(path, *owner)
    return passwords


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", required=True, help="comma-separated robot ids")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument(
        "--prefix", default=os.environ.get("DIFFUSELOCO_ZENOH_PREFIX", "diffuseloco")
    )
    parser.add_argument("--connect", default="tcp/router:7447", help="clients' router endpoint")
    parser.add_argument("--listen", default="tcp/[::]:7447", help="the router's listen endpoint")
    parser.add_argument(
        "--dictionary-file",
        default=DEFAULT_DICTIONARY,
        help="credentials path as the router sees it (compose mounts deploy/zenoh at /etc/zenoh)",
    )
    parser.add_argument(
        "--fleet",
        action="store_true",
        help="also a shared user `fleet` that may act as ANY robot id (compose profile `fleet`, "
        "whose robots are named after their container hostnames); weaker than one user per robot",
    )
    parser.add_argument(
        "--chown",
        default="",
        metavar="UID:GID",
        help="give the client files to this owner (compose: the image's APP_UID:APP_GID, "
        "default 10001:10001; needs root)",
    )
    args = parser.parse_args(argv)
    robots = [r.strip() for r in args.robots.split(",") if r.strip()]
    try:
        owner = tuple(int(x) for x in args.chown.split(":")) if args.chown else None
        if owner is not None and len(owner) != 2:
            raise ValueError(f"--chown must be UID:GID. Got {args.chown!r}.")
        generate(
            args.out,
            robots,
            prefix=args.prefix,
            connect=args.connect,
            listen=args.listen,
            dictionary_file=args.dictionary_file,
            fleet=args.fleet,
            owner=owner,  # type: ignore[arg-type]
        )
    except ValueError as exc:
        print(f"make_acl: {exc}", file=sys.stderr)
        return 2
    print(f"wrote the ACL for server, observer and {len(robots)} robot(s) to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
