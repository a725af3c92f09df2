# diffuseloco: Zenoh router + inference server (control surface on :8000) + one simulated Go1.
#
#   cp .env.example .env            # then set DIFFUSELOCO_API_TOKEN in .env
#   python3 deploy/zenoh/make_acl.py --robots go1-0 --chown 10001:10001   # zenoh users + ACL
#   docker compose up --build       # control page: http://localhost:8000/
#   docker compose --profile fleet up --scale fleet=4    # + 4 robots named after their hostnames
#   docker compose --profile rest up                     # + a router with zenoh's REST API on :8001
#   docker compose -f compose.yaml -f deploy/compose.gpu.yaml up --build   # CUDA inference
#
# Every service joins the router by endpoint (multicast scouting is off everywhere: it does not
# cross Docker networks). The server and robots read their settings from DIFFUSELOCO_* variables,
# the same ones `diffuseloco serve|robot --help` names. See deploy/README.md.
# Zenoh access control is on by default: each service logs in to the router as its own user
# (deploy/zenoh/generated/, written by make_acl.py), and a robot may speak only for itself.
#
# Healthchecks set no `start_interval`: Docker Engine < 25 (Debian 12's docker.io is 20.10) refuses
# to create a container that has one. Short intervals instead keep start-up quick.
name: diffuseloco

x-zenoh-client: &zenoh-client
  DIFFUSELOCO_ZENOH_MODE: client
  DIFFUSELOCO_ZENOH_CONNECT: ${DIFFUSELOCO_ZENOH_CONNECT:-tcp/router:7447}
  DIFFUSELOCO_ZENOH_PREFIX: ${DIFFUSELOCO_ZENOH_PREFIX:-diffuseloco}
  DIFFUSELOCO_LOG_LEVEL: ${DIFFUSELOCO_LOG_LEVEL:-INFO}

x-app: &app
  image: ${DIFFUSELOCO_IMAGE:-diffuseloco:latest}
  build:
    context: .
    target: runtime
    args:
      WITH_VIDEO: ${DIFFUSELOCO_WITH_VIDEO:-0}
      # 1: install only from wheelhouse/ (a site without PyPI; see that folder's README).
      PIP_NO_INDEX: ${DIFFUSELOCO_PIP_NO_INDEX:-0}
      APP_UID: ${DIFFUSELOCO_UID:-10001}
      APP_GID: ${DIFFUSELOCO_GID:-10001}
  init: true
  restart: unless-stopped
  stop_grace_period: 10s
  security_opt:
    - no-new-privileges:true
  cap_drop:
    - ALL
  logging:
    driver: json-file
    options:
      max-size: 10m
      max-file: "3"

x-robot: &robot
  <<: *app
  depends_on:
    router:
      condition: service_healthy
    server:
      condition: service_healthy
  # Healthy while the robot holds its liveliness token on the router (the robot id is the same
  # DIFFUSELOCO_ROBOT_ID the robot uses; `auto` means the container's hostname).
  healthcheck:
    test:
      - CMD
      - python
      - -c
      - |
        import os, socket, sys
        from protocol.keys import KeySpace
        from protocol.session import ZenohConfig, open_session
        rid = os.environ.get("DIFFUSELOCO_ROBOT_ID") or "auto"
        rid = socket.gethostname() if rid == "auto" else rid
        cfg = ZenohConfig.from_strings(mode="client", connect=os.environ["DIFFUSELOCO_ZENOH_CONNECT"], config_file=os.environ.get("DIFFUSELOCO_ZENOH_CONFIG") or None)
        with open_session(cfg) as s:
            key = KeySpace(os.environ.get("DIFFUSELOCO_ZENOH_PREFIX") or "diffuseloco").robot_alive(rid)
            sys.exit(0 if any(r.ok for r in s.liveliness().get(key, timeout=3.0)) else 1)
    interval: 10s
    timeout: 10s
    retries: 3
    start_period: 60s

services:
  router:
    image: eclipse/zenoh:1.10.2
    # The image's entrypoint runs `zenohd "$@"`.
    command: ["-c", "/etc/zenoh/${ZENOH_ROUTER_CONFIG:-generated/router-acl.json5}"]
    restart: unless-stopped
    init: true
    environment:
      RUST_LOG: ${ZENOH_LOG:-info}
    volumes:
      - ./deploy/zenoh:/etc/zenoh:ro
    ports:
      - "${ZENOH_PORT:-7447}:7447/tcp"
    healthcheck:
      # TCP check with the image's busybox nc (the router image is Alpine-based).
      test: ["CMD-SHELL", "nc -z 127.0.0.1 7447 || nc -z ::1 7447"]
      interval: 5s
      timeout: 3s
      retries: 5
      start_period: 10s

  server:
    <<: *app
    command: ["serve"]
    environment:
      <<: *zenoh-client
      # Zenoh user `server` (deploy/zenoh/make_acl.py); a JSON5 file for TLS etc. otherwise.
      DIFFUSELOCO_ZENOH_CONFIG: ${DIFFUSELOCO_SERVER_ZENOH_CONFIG:-/etc/diffuseloco/zenoh/generated/client-server.json5}
      DIFFUSELOCO_ALLOWED_HOSTS: ${DIFFUSELOCO_ALLOWED_HOSTS:-}
      DIFFUSELOCO_API_TOKEN: ${DIFFUSELOCO_API_TOKEN:?set DIFFUSELOCO_API_TOKEN in .env (copy .env.example)}
      DIFFUSELOCO_CHECKPOINT_DIR: /checkpoints
      DIFFUSELOCO_CHECKPOINT: ${DIFFUSELOCO_CHECKPOINT:-go1_walk.onnx}
      DIFFUSELOCO_HTTP_HOST: 0.0.0.0
      DIFFUSELOCO_HTTP_PORT: "8000"
      DIFFUSELOCO_PROVIDERS: ${DIFFUSELOCO_PROVIDERS:-cpu}
      DIFFUSELOCO_THREADS: ${DIFFUSELOCO_THREADS:-1}
    volumes:
      # Read-write: checkpoints uploaded through the control surface are stored here.
      - ./checkpoints:/checkpoints
      - ./deploy/zenoh:/etc/diffuseloco/zenoh:ro
    ports:
      - "${DIFFUSELOCO_HTTP_PORT:-8000}:8000"
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      # The slim image has no curl. /ready is 200 once a checkpoint is active and the zenoh
      # queryable is up (/health only says the process answers HTTP).
      test:
        - CMD
        - python
        - -c
        - "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:8000/ready', timeout=3).status == 200 else 1)"
      interval: 5s
      timeout: 5s
      retries: 5
      start_period: 60s

  robot:
    <<: *robot
    command: ["robot"]
    environment:
      <<: *zenoh-client
      DIFFUSELOCO_ROBOT_ID: ${DIFFUSELOCO_ROBOT_ID:-go1-0}
      # The robot's own loops (docs/results.md): heading hold gain and stand hold delay, 0 = off.
      DIFFUSELOCO_HEADING_GAIN: ${DIFFUSELOCO_HEADING_GAIN:-1}
      DIFFUSELOCO_STAND_AFTER: ${DIFFUSELOCO_STAND_AFTER:-1}
      # The zenoh user named like the robot: it may publish and query only as that id.
      DIFFUSELOCO_ZENOH_CONFIG: ${DIFFUSELOCO_ROBOT_ZENOH_CONFIG:-/etc/diffuseloco/zenoh/generated/client-go1-0.json5}
    volumes:
      - ./deploy/zenoh:/etc/diffuseloco/zenoh:ro

  # More robots: `docker compose --profile fleet up --scale fleet=N`. Each replica takes its
  # container hostname (unique per container) as robot id.
  fleet:
    <<: *robot
    profiles: ["fleet"]
    command: ["robot"]
    environment:
      <<: *zenoh-client
      DIFFUSELOCO_ROBOT_ID: auto
      DIFFUSELOCO_HEADING_GAIN: ${DIFFUSELOCO_HEADING_GAIN:-1}
      DIFFUSELOCO_STAND_AFTER: ${DIFFUSELOCO_STAND_AFTER:-1}
      # Hostname ids cannot be known in advance: the shared user `fleet` (make_acl.py --fleet)
      # may act as any robot id. Named robots with their own users are the stronger choice.
      DIFFUSELOCO_ZENOH_CONFIG: ${DIFFUSELOCO_FLEET_ZENOH_CONFIG:-/etc/diffuseloco/zenoh/generated/client-fleet.json5}
    volumes:
      - ./deploy/zenoh:/etc/diffuseloco/zenoh:ro
    deploy:
      replicas: ${DIFFUSELOCO_FLEET_SIZE:-3}

  # Debugging only: a second router with zenoh's REST plugin, joined to the main one. It has no
  # zenoh user, so it joins only a router without access control (ZENOH_ROUTER_CONFIG=router.json5).
  #   curl http://localhost:8001/@/*/router
  zenoh-rest:
    image: eclipse/zenoh:1.10.2
    profiles: ["rest"]
    command: ["-c", "/etc/zenoh/router-rest.json5"]
    restart: unless-stopped
    init: true
    environment:
      RUST_LOG: ${ZENOH_LOG:-info}
    volumes:
      - ./deploy/zenoh:/etc/zenoh:ro
    ports:
      # The REST API has no authentication: localhost only.
      - "127.0.0.1:${ZENOH_REST_PORT:-8001}:8000/tcp"
    depends_on:
      router:
        condition: service_healthy
