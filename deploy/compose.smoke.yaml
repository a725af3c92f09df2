# This machine's override for scripts/compose_smoke.sh (`make compose-smoke`): the real compose.yaml
# with every container on the host network and every endpoint on 127.0.0.1, because tests here may
# reach loopback addresses only (Docker's bridge networks are not loopback). Nothing else changes:
# images, users, volumes' modes, healthchecks' commands, start order and restart policy are the real
# file's.
#
#   docker compose -f compose.yaml -f deploy/compose.smoke.yaml up --build --wait
#
# Ports come from the same variables as compose.yaml's published ports (ZENOH_PORT,
# DIFFUSELOCO_HTTP_PORT); the script picks free ones. Published ports mean nothing on the host
# network, so they are reset. The server gets a scratch checkpoint directory
# (DIFFUSELOCO_SMOKE_CHECKPOINTS), so that uploads never land in the repository's ./checkpoints.
x-loopback-client: &loopback-client
  DIFFUSELOCO_ZENOH_CONNECT: tcp/127.0.0.1:${ZENOH_PORT:-7447}

# The image builds with no network at all: it installs from wheelhouse/ (DIFFUSELOCO_PIP_NO_INDEX=1),
# which this proves, and the script's dockerd has no bridge for a build container to use.
x-offline-build: &offline-build
  network: none

services:
  router:
    network_mode: host
    ports: !reset []
    command:
      - -c
      - /etc/zenoh/${ZENOH_ROUTER_CONFIG:-generated/router-acl.json5}
      - --listen
      - tcp/127.0.0.1:${ZENOH_PORT:-7447}
    healthcheck:
      test: ["CMD-SHELL", "nc -z 127.0.0.1 ${ZENOH_PORT:-7447}"]

  server:
    network_mode: host
    build: *offline-build
    ports: !reset []
    environment:
      <<: *loopback-client
      DIFFUSELOCO_HTTP_HOST: 127.0.0.1
      DIFFUSELOCO_HTTP_PORT: ${DIFFUSELOCO_HTTP_PORT:-8000}
    volumes:
      # Compose merges mounts by target: this replaces ./checkpoints and keeps every other mount.
      - ${DIFFUSELOCO_SMOKE_CHECKPOINTS:?set by scripts/compose_smoke.sh}:/checkpoints
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import sys, urllib.request; sys.exit(0 if urllib.request.urlopen('http://127.0.0.1:${DIFFUSELOCO_HTTP_PORT:-8000}/ready', timeout=3).status == 200 else 1)"

  robot:
    network_mode: host
    build: *offline-build
    environment:
      <<: *loopback-client
