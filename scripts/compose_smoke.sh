#!/usr/bin/env bash
# A real `docker compose up` of compose.yaml on this machine, checked end to end, then torn down.
#
#   make compose-smoke                      # = sudo-less root: bash scripts/compose_smoke.sh
#   DIFFUSELOCO_SMOKE_GOALS="0.6 0.3" bash scripts/compose_smoke.sh
#
# Needs root (apt-get, dockerd) and the project's .venv (`make install`: the watcher and `pip wheel`).
# Steps, each with a time bound; the first failure stops the run, saves every container's log
# under .cache/compose-smoke/logs/ and tears the stack down:
#   1. engine: apt-get install docker.io (+ mmdebstrap) if dockerd is missing; Compose v2 from
#      Debian 13's docker-compose package if `docker compose` is not v2 (Debian 12 has only v1);
#      dockerd started if it is not running, and stopped at the end only if this script started it.
#   2. stand-in base images, only where the real ones are absent (Docker Hub is not reachable
#      here): python:3.11-slim-bookworm from a Debian 12 rootfs (mmdebstrap -> docker import), and
#      eclipse/zenoh:1.10.2 from deploy/stand-ins/zenoh-router (a router from the eclipse-zenoh
#      wheel). Rootfs tarballs are cached in .cache/compose-smoke/ (see deploy/README.md).
#   3. wheelhouse/ filled with `pip wheel` on the host; the image is built offline from it.
#   4. `docker compose up --build --wait` with compose.yaml + deploy/compose.smoke.yaml (host
#      network, loopback endpoints, free ports, a scratch checkpoint directory): every service
#      healthy.
#   5. for each goal in DIFFUSELOCO_SMOKE_GOALS: PUT it with curl through the published HTTP port,
#      then measure the robot's mean vx from its telemetry over Zenoh (scripts/compose_smoke_watch).
#   6. checkpoint swap over HTTP (upload + activate with curl); /status and the robot's telemetry
#      name the new checkpoint and the robot still tracks the last goal.
#   7. `docker compose stop`: every container exits on SIGTERM (not killed after the grace
#      period); `docker compose down`: no container or network of the project is left; the
#      project's untagged images (the ones this run's rebuild replaced) are removed.
#
# Configuration comes from the compose environment (.env and the shell, as `docker compose`
# reads it): the API token (a random one is made for this run when none is set), the checkpoint,
# the robot id, the Zenoh prefix, ZENOH_ROUTER_CONFIG and DIFFUSELOCO_ZENOH_CONFIG (the containers'
# /etc/diffuseloco/zenoh/X is the host's deploy/zenoh/X). The watcher joins the router with
# DIFFUSELOCO_SMOKE_ZENOH_CONFIG (a host path) if set, else as `observer` when access control is on
# (compose's default: the script runs deploy/zenoh/make_acl.py), else with the robot's client file.
set -euo pipefail
cd "$(dirname "$0")/.."

CACHE="${DIFFUSELOCO_SMOKE_CACHE:-$PWD/.cache/compose-smoke}"
PROJECT="${DIFFUSELOCO_SMOKE_PROJECT:-diffuseloco-smoke}"
# vx in m/s. 0.2 after 0.5 made go1_walk fall in 2 of 5 runs here (deploy/README.md).
GOALS="${DIFFUSELOCO_SMOKE_GOALS:-0.5 0.3}"
SWAP_FILE="${DIFFUSELOCO_SMOKE_SWAP:-checkpoints/go1_walk_ddim5.onnx}"
TOLERANCE="${DIFFUSELOCO_SMOKE_TOLERANCE:-0.15}"  # m/s on the mean vx
WAIT_S="${DIFFUSELOCO_SMOKE_WAIT_S:-300}"         # bound on `up --wait` (build included)
BUILD_CACHE_KEEP="${DIFFUSELOCO_SMOKE_BUILD_CACHE_KEEP:-4GB}"  # cap on the engine's build cache after a pass
PY="${DIFFUSELOCO_SMOKE_PYTHON:-$PWD/.venv/bin/python}"
PYTHON_IMAGE=python:3.11-slim-bookworm
ROUTER_IMAGE=eclipse/zenoh:1.10.2
ROUTER_BASE=diffuseloco-stand-in/router-base:bookworm
STAND_IN_LABEL=org.diffuseloco.stand-in
mkdir -p "$CACHE/logs"

started_dockerd=""
stack_up=""
t0=$SECONDS
log() { printf '[compose-smoke %4ds] %s\n' $((SECONDS - t0)) "$*"; }
fail() { log "FAIL: $*"; exit 1; }
compose() { docker compose -p "$PROJECT" -f compose.yaml -f deploy/compose.smoke.yaml "$@"; }

cleanup() {
    local rc=$?
    if [ -n "$stack_up" ]; then
        if [ "$rc" -ne 0 ]; then
            compose ps -a >"$CACHE/logs/ps.txt" 2>&1 || true
            compose logs --no-color --timestamps >"$CACHE/logs/compose.log" 2>&1 || true
            log "logs of the failed run: $CACHE/logs/"
        fi
        compose down --remove-orphans --timeout 20 >/dev/null 2>&1 || true
    fi
    if [ -n "$started_dockerd" ]; then
        log "stopping the dockerd this run started (pid $started_dockerd)"
        kill "$started_dockerd" 2>/dev/null || true
        for _ in $(seq 60); do kill -0 "$started_dockerd" 2>/dev/null || break; sleep 0.5; done
    fi
    [ "$rc" -eq 0 ] && log "PASS in $((SECONDS - t0)) s" || log "exit $rc after $((SECONDS - t0)) s"
}
trap cleanup EXIT

[ "$(id -u)" -eq 0 ] || fail "needs root (apt-get, dockerd); run it as root"
[ -x "$PY" ] || fail "$PY is missing: run \`make install\` first"

# --- 1. engine -------------------------------------------------------------------------------
apt_install() {
    log "apt-get install $*"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@" >/dev/null
}
missing=()
command -v dockerd >/dev/null || missing+=(docker.io)
command -v mmdebstrap >/dev/null || missing+=(mmdebstrap)
command -v curl >/dev/null || missing+=(curl)
[ ${#missing[@]} -eq 0 ] || apt_install "${missing[@]}"

compose_v2() { docker compose version --short 2>/dev/null | grep -q '^v\?2\.'; }
if ! compose_v2; then
    # Debian 12 packages Compose v1 only; Debian 13's v2 package is one static binary. apt reads
    # a private list and state under $CACHE, so the system's sources and package lists are untouched.
    apt_dir="$CACHE/apt"
    deb=$(ls "$CACHE"/docker-compose_2.*_amd64.deb 2>/dev/null | tail -1 || true)
    if [ -z "$deb" ]; then
        log "fetching Compose v2 from Debian 13 (docker-compose/trixie)"
        mkdir -p "$apt_dir/lists/partial" "$apt_dir/cache/archives/partial"
        echo "deb http://deb.debian.org/debian trixie main" >"$apt_dir/trixie.list"
        opts=(-o "Dir::Etc::sourcelist=$apt_dir/trixie.list" -o Dir::Etc::sourceparts=-
              -o "Dir::State::Lists=$apt_dir/lists" -o "Dir::Cache=$apt_dir/cache")
        apt-get "${opts[@]}" update -qq
        (cd "$CACHE" && apt-get "${opts[@]}" download docker-compose/trixie 2>/dev/null)
        deb=$(ls "$CACHE"/docker-compose_2.*_amd64.deb | tail -1)
    fi
    rm -rf "$CACHE/compose-deb" && dpkg-deb -x "$deb" "$CACHE/compose-deb"
    mkdir -p "$HOME/.docker/cli-plugins"
    install -m 0755 "$CACHE/compose-deb/usr/libexec/docker/cli-plugins/docker-compose" \
        "$HOME/.docker/cli-plugins/docker-compose"
    compose_v2 || fail "docker compose is still not v2: $(docker compose version 2>&1)"
fi
log "$(docker compose version)"

if ! docker info >/dev/null 2>&1; then
    log "starting dockerd (log: $CACHE/dockerd.log)"
    # No bridge and no iptables rules: every container here is on the host network, and the
    # image build needs no network (it installs from wheelhouse/), which this proves.
    setsid dockerd --bridge=none --iptables=false --ip6tables=false >"$CACHE/dockerd.log" 2>&1 &
    started_dockerd=$!
    for _ in $(seq 60); do docker info >/dev/null 2>&1 && break; sleep 0.5; done
    docker info >/dev/null 2>&1 || fail "dockerd did not come up: $(tail -5 "$CACHE/dockerd.log")"
fi
log "engine $(docker version --format '{{.Server.Version}}')"

# --- 2. stand-in base images -----------------------------------------------------------------
have_image() { docker image inspect "$1" >/dev/null 2>&1; }
stand_in_of() { docker image inspect --format "{{ index .Config.Labels \"$STAND_IN_LABEL\" }}" "$1"; }

# A Debian 12 rootfs with the given packages, imported as an image (cached tarball in $CACHE).
import_rootfs() {
    local tag=$1 tarball=$2 packages=$3 what=$4
    if [ ! -s "$CACHE/$tarball" ]; then
        log "mmdebstrap bookworm +$packages -> $tarball"
        timeout 900 mmdebstrap --quiet --format=tar --variant=minbase --include="$packages" \
            --dpkgopt='path-exclude=/usr/share/doc/*' --dpkgopt='path-exclude=/usr/share/man/*' \
            --dpkgopt='path-exclude=/usr/share/locale/*' \
            bookworm "$CACHE/$tarball.part" http://deb.debian.org/debian
        mv "$CACHE/$tarball.part" "$CACHE/$tarball"
    fi
    log "docker import $tarball as $tag"
    docker import --change 'ENV LANG=C.UTF-8' --change 'CMD ["python3"]' \
        --change "LABEL $STAND_IN_LABEL=\"$what\"" "$CACHE/$tarball" "$tag" >/dev/null
}

if ! have_image "$PYTHON_IMAGE"; then
    import_rootfs "$PYTHON_IMAGE" python-base.tar python3,python3-venv,python-is-python3,ca-certificates \
        "$PYTHON_IMAGE (Debian 12 python3 3.11 in /usr/bin, not python.org's in /usr/local)"
fi
if ! have_image "$ROUTER_IMAGE"; then
    have_image "$ROUTER_BASE" || import_rootfs "$ROUTER_BASE" router-base.tar \
        python3,python3-venv,netcat-openbsd "base of the $ROUTER_IMAGE stand-in"
    context="$CACHE/router-context"
    rm -rf "$context" && mkdir -p "$context"
    cp deploy/stand-ins/zenoh-router/Dockerfile deploy/stand-ins/zenoh-router/zenohd.py "$context/"
    "$PY" -m pip download -q --no-deps --only-binary=:all: -d "$context" eclipse-zenoh==1.10.2
    log "docker build $ROUTER_IMAGE (stand-in)"
    DOCKER_BUILDKIT=0 docker build -q --build-arg "BASE_IMAGE=$ROUTER_BASE" -t "$ROUTER_IMAGE" \
        "$context" >/dev/null
fi
for image in "$PYTHON_IMAGE" "$ROUTER_IMAGE"; do
    label=$(stand_in_of "$image")
    log "$image: ${label:+stand-in, }${label:-the real image}"
done

# --- 3. wheelhouse ---------------------------------------------------------------------------
stamp="$(sha256sum pyproject.toml | cut -c1-16)-$("$PY" -c 'import sys; print(sys.version_info[:2])')"
if [ "$(cat wheelhouse/.stamp 2>/dev/null)" != "$stamp" ]; then
    log "pip wheel -> wheelhouse/ ('.[serve]' pip setuptools wheel)"
    rm -f wheelhouse/*.whl
    timeout 600 "$PY" -m pip wheel -q -w wheelhouse '.[serve]' pip 'setuptools>=68' wheel \
        >"$CACHE/logs/pip-wheel.log" 2>&1 || fail "pip wheel failed: see $CACHE/logs/pip-wheel.log"
    rm -f wheelhouse/diffuseloco-*.whl  # built from the source tree inside the image instead
    echo "$stamp" >wheelhouse/.stamp
fi
export DIFFUSELOCO_PIP_NO_INDEX=1

# --- 4. up -----------------------------------------------------------------------------------
free_port() { "$PY" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
ZENOH_PORT=$(free_port)
DIFFUSELOCO_HTTP_PORT=$(free_port)
export ZENOH_PORT DIFFUSELOCO_HTTP_PORT
export DIFFUSELOCO_SMOKE_CHECKPOINTS="$CACHE/checkpoints"
if ! compose config -q 2>/dev/null; then
    # The token is the one required variable; everything else has a default.
    DIFFUSELOCO_API_TOKEN="smoke-$("$PY" -c 'import secrets; print(secrets.token_urlsafe(24))')"
    export DIFFUSELOCO_API_TOKEN
    log "no DIFFUSELOCO_API_TOKEN in .env or the shell: using a random one for this run"
fi
compose config -q || fail "docker compose config rejects compose.yaml + deploy/compose.smoke.yaml"
compose config --format json >"$CACHE/config.json"
setting() {  # setting SERVICE KEY: the resolved environment value compose gives the service
    "$PY" -c 'import json, sys; c = json.load(open(sys.argv[1])); print(c["services"][sys.argv[2]]["environment"].get(sys.argv[3]) or "")' \
        "$CACHE/config.json" "$1" "$2"
}
build_arg() {
    "$PY" -c 'import json, sys; c = json.load(open(sys.argv[1])); print(c["services"]["server"]["build"]["args"][sys.argv[2]])' \
        "$CACHE/config.json" "$1"
}
TOKEN=$(setting server DIFFUSELOCO_API_TOKEN)
CHECKPOINT=$(setting server DIFFUSELOCO_CHECKPOINT)
ROBOT_ID=$(setting robot DIFFUSELOCO_ROBOT_ID)
PREFIX=$(setting robot DIFFUSELOCO_ZENOH_PREFIX)
CONNECT=$(setting robot DIFFUSELOCO_ZENOH_CONNECT)
container_config=$(setting robot DIFFUSELOCO_ZENOH_CONFIG)
# Access control is compose's default: one Zenoh user per service from make_acl.py (existing
# passwords are kept), the client files owned by the containers' uid (they are 0600). The watcher
# logs in as `observer`, the one user allowed to watch telemetry without being a robot or the server.
if [ "${ZENOH_ROUTER_CONFIG:-generated/router-acl.json5}" = generated/router-acl.json5 ]; then
    "$PY" deploy/zenoh/make_acl.py --robots "$ROBOT_ID" --chown "$(build_arg APP_UID):$(build_arg APP_GID)" \
        >"$CACHE/logs/make_acl.log" 2>&1 || fail "make_acl.py failed: see $CACHE/logs/make_acl.log"
    log "access control on: users server, observer and $ROBOT_ID (deploy/zenoh/generated/)"
    default_watch=deploy/zenoh/generated/client-observer.json5
else
    default_watch=${container_config:+deploy/zenoh/${container_config#/etc/diffuseloco/zenoh/}}
fi
WATCH_CONFIG="${DIFFUSELOCO_SMOKE_ZENOH_CONFIG:-$default_watch}"
BASE="http://127.0.0.1:$DIFFUSELOCO_HTTP_PORT"

# A scratch checkpoint directory, owned by the containers' uid as deploy/README.md asks, so that
# uploads work and nothing lands in the repository's ./checkpoints.
rm -rf "$DIFFUSELOCO_SMOKE_CHECKPOINTS" && mkdir -p "$DIFFUSELOCO_SMOKE_CHECKPOINTS"
cp "checkpoints/$CHECKPOINT" "$DIFFUSELOCO_SMOKE_CHECKPOINTS/"
chown -R "$(build_arg APP_UID):$(build_arg APP_GID)" "$DIFFUSELOCO_SMOKE_CHECKPOINTS"

log "docker compose up --build --wait (router :$ZENOH_PORT, http :$DIFFUSELOCO_HTTP_PORT, robot $ROBOT_ID)"
stack_up=1
up_start=$SECONDS
timeout $((WAIT_S + 30)) docker compose -p "$PROJECT" -f compose.yaml -f deploy/compose.smoke.yaml \
    up --build --detach --wait --wait-timeout "$WAIT_S" >"$CACHE/logs/up.log" 2>&1 \
    || fail "compose up did not get every service healthy: see $CACHE/logs/up.log"
compose ps --format json >"$CACHE/ps.json"
"$PY" - "$CACHE/ps.json" <<'EOF' || fail "not every service is running and healthy"
import json, sys
text = open(sys.argv[1]).read().strip()
rows = json.loads(text) if text.startswith("[") else [json.loads(line) for line in text.splitlines()]
states = {r["Service"]: (r["State"], r.get("Health", "")) for r in rows}
print("  services:", states)
sys.exit(0 if states and {"router", "server", "robot"} <= set(states)
         and all(s == ("running", "healthy") for s in states.values()) else 1)
EOF
log "every service healthy after $((SECONDS - up_start)) s"

# --- 5. goals with curl, velocity over Zenoh -------------------------------------------------
active_id() { curl -sf "$BASE/status" | "$PY" -c 'import json, sys; print(json.load(sys.stdin)["active_checkpoint"]["checkpoint_id"])'; }
put_goal() {
    curl -sf -X PUT -H "Authorization: Bearer $TOKEN" -H 'Content-Type: application/json' \
        -d "{\"vx\": $1, \"yaw_rate\": 0.0, \"height\": 0.27}" "$BASE/robots/$ROBOT_ID/goal" >/dev/null
}
watch_vx() {  # watch_vx GOAL CHECKPOINT_ID [PREVIOUS_MEAN_VX]
    timeout 60 "$PY" -m scripts.compose_smoke_watch --connect "$CONNECT" --prefix "$PREFIX" \
        --robot-id "$ROBOT_ID" --goal-vx "$1" --tolerance "$TOLERANCE" --expect-checkpoint "$2" \
        ${3:+--changed-from "$3"} ${WATCH_CONFIG:+--zenoh-config "$WATCH_CONFIG"}
}
mean_of() { "$PY" -c 'import json, sys; print(json.loads(sys.argv[1])["mean_vx"])' "$1"; }
checkpoint_id=$(active_id) || fail "GET /status failed"
last_goal=""
last_mean=""
for vx in $GOALS; do
    put_goal "$vx" || fail "PUT /robots/$ROBOT_ID/goal vx=$vx failed"
    result=$(watch_vx "$vx" "$checkpoint_id" "$last_mean") || fail "goal vx=$vx: $result"
    log "goal vx=$vx m/s -> $result"
    last_goal=$vx
    last_mean=$(mean_of "$result")
done

# --- 6. checkpoint swap over HTTP ------------------------------------------------------------
swap_name="smoke-swap-$(date +%s).onnx"
code=$(curl -s -o "$CACHE/logs/upload.json" -w '%{http_code}' -X POST \
    -H "Authorization: Bearer $TOKEN" -F "file=@$SWAP_FILE" -F "name=$swap_name" "$BASE/checkpoints")
[ "$code" = 201 ] || fail "upload of $SWAP_FILE answered $code: $(cat "$CACHE/logs/upload.json")"
code=$(curl -s -o "$CACHE/logs/activate.json" -w '%{http_code}' -X POST \
    -H "Authorization: Bearer $TOKEN" "$BASE/checkpoints/$swap_name/activate")
[ "$code" = 200 ] || fail "activate $swap_name answered $code: $(cat "$CACHE/logs/activate.json")"
new_id=$("$PY" -c 'import json, sys; print(json.load(open(sys.argv[1]))["checkpoint_id"])' "$CACHE/logs/activate.json")
[ "$new_id" != "$checkpoint_id" ] || fail "the swap kept checkpoint $checkpoint_id"
[ "$(active_id)" = "$new_id" ] || fail "/status does not name the new checkpoint $new_id"
result=$(watch_vx "${last_goal:-0.0}" "$new_id") || fail "after the swap: $result"
log "swapped $checkpoint_id -> $new_id ($SWAP_FILE): $result"

# --- 6b. a checkpoint directory the containers cannot write, as a fresh clone's ./checkpoints ---
# (owned by the host user, not uid 10001): the server must still start and serve, and refuse
# uploads with 503 instead of crash-looping.
chown -R root:root "$DIFFUSELOCO_SMOKE_CHECKPOINTS" && chmod -R go-w "$DIFFUSELOCO_SMOKE_CHECKPOINTS"
compose restart --timeout 20 server >/dev/null 2>&1 || fail "docker compose restart server failed"
for _ in $(seq 120); do curl -sf "$BASE/ready" >/dev/null && break; sleep 0.5; done
curl -sf "$BASE/ready" >/dev/null || fail "the server is not ready on a read-only checkpoint directory"
[ "$(active_id)" = "$new_id" ] || fail "after a restart the server does not serve $new_id (ACTIVE)"
code=$(curl -s -o "$CACHE/logs/upload-ro.json" -w '%{http_code}' -X POST \
    -H "Authorization: Bearer $TOKEN" -F "file=@$SWAP_FILE" -F "name=ro-$swap_name" "$BASE/checkpoints")
[ "$code" = 503 ] || fail "upload into a read-only directory answered $code, not 503"
log "read-only checkpoint directory: the server restarts, serves $new_id, uploads get 503"

# --- 7. stop and down ------------------------------------------------------------------------
stop_start=$SECONDS
compose stop --timeout 20 >/dev/null 2>&1 || fail "docker compose stop failed"
log "docker compose stop took $((SECONDS - stop_start)) s"
for id in $(compose ps -a -q); do
    read -r name code <<<"$(docker inspect --format '{{.Name}} {{.State.ExitCode}}' "$id")"
    # 137 = SIGKILL after the grace period: the process did not stop on SIGTERM.
    case "$code" in 0 | 143) log "  $name exited $code on SIGTERM" ;; *) fail "$name exited $code on stop" ;; esac
done
compose down --remove-orphans --timeout 20 >/dev/null 2>&1 || fail "docker compose down failed"
stack_up=""
left=$(docker ps -a -q --filter "label=com.docker.compose.project=$PROJECT")
[ -z "$left" ] || fail "containers left after down: $left"
left=$(docker network ls -q --filter "label=com.docker.compose.project=$PROJECT")
[ -z "$left" ] || fail "networks left after down: $left"
log "docker compose down left no container or network of $PROJECT"
# Each run rebuilds the app image under the same tag: the image it replaced stays behind untagged,
# and the build cache keeps every clone's context (a machine that ran this script some twenty times
# held 25 GB under /var/lib/docker; capping the cache at 4 GB freed 20 GB of it). This project's
# untagged images go; the build cache is trimmed to DIFFUSELOCO_SMOKE_BUILD_CACHE_KEEP
# (least recently used first; `off` leaves it alone, the cache is the engine's, not only ours).
removed=$(docker image prune -f --filter "label=com.docker.compose.project=$PROJECT" | grep -c '^Deleted: ' || true)
log "removed $removed untagged image layer(s) of $PROJECT"
if [ "$BUILD_CACHE_KEEP" != off ]; then
    freed=$(docker builder prune -f --keep-storage "$BUILD_CACHE_KEEP" 2>/dev/null | tail -n 1 || true)
    log "build cache trimmed to $BUILD_CACHE_KEEP: ${freed:-nothing reported}"
fi
