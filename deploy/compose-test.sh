#!/bin/sh
# The compose stack built, started and tested on this machine (make test-deploy; make test runs it
# after the pytest suite, the images built meanwhile):
#  1. an engine: the one DOCKER_HOST (or the default socket) names if it answers, else a dockerd
#     of our own (deploy/local-engine.sh: no bridge, no firewall rules, all state in var/docker/)
#  2. the base image from Debian's packages (deploy/local-base-image.sh, cached by tag)
#  3. the six images of deploy/Dockerfile, one at a time, niced, torch from var/deploy/wheels
#  4. `docker-compose up` with deploy/compose.test.yml (host network, loopback ports), then
#     tests/deploy against it
#  5. always: the stack down with its volumes, and our own engine stopped (deploy/local-engine.sh;
#     an engine that was already answering elsewhere is left as it was).
# Nothing is left running, and nothing is written outside var/ (images, volumes and the engine's
# state live in var/docker/, the base tarball and the wheels in var/deploy/).
#   deploy/compose-test.sh [pytest arguments]    (default: tests/deploy)
#   deploy/compose-test.sh images                 (steps 1-3 only; our engine keeps running for
#                                                  the next call, which stops it)
set -eu
images_only=0
if [ "${1:-}" = images ]; then images_only=1; shift; fi
[ $# -gt 0 ] || set -- tests/deploy
ROOT=$(cd "$(dirname "$0")/.." && pwd)
cd "$ROOT"
PROJECT=interpret-test
TORCH_WHEELS=${INTERPRET_TORCH_WHEELS:-/opt/wheels}
stamp() { echo "[compose-test $(date -u +%H:%M:%S)] $*"; }

ours=0
if ! docker version --format '{{.Server.Version}}' >/dev/null 2>&1; then
    eval "$(deploy/local-engine.sh env)"
    ours=1
    docker version --format '{{.Server.Version}}' >/dev/null 2>&1 || deploy/local-engine.sh start
fi
export DOCKER_HOST=${DOCKER_HOST:-unix:///var/run/docker.sock}

# Secrets for this run only: the production settings refuse the development ones.
INTERPRET_STORE_TOKEN=$(python3 -c 'import secrets; print(secrets.token_urlsafe(24))')
INTERPRET_GATEWAY_EXPERIMENTER_KEY=$(python3 -c 'import secrets; print(secrets.token_urlsafe(24))')
POSTGRES_PASSWORD=$(python3 -c 'import secrets; print(secrets.token_urlsafe(24))')
INTERPRET_FLOWER_BASIC_AUTH=watcher:$(python3 -c 'import secrets; print(secrets.token_urlsafe(24))')
# One trainer: on the host's network two replicas share a hostname, and a worker names its
# claims host:pid (both pid 1).
INTERPRET_TRAINER_REPLICAS=1
export INTERPRET_STORE_TOKEN INTERPRET_GATEWAY_EXPERIMENTER_KEY POSTGRES_PASSWORD \
    INTERPRET_FLOWER_BASIC_AUTH INTERPRET_TRAINER_REPLICAS
COMPOSE="docker-compose --compatibility -p $PROJECT -f docker-compose.yml -f deploy/compose.test.yml"

cleanup() {
    status=$?
    if [ "$images_only" = 0 ] || [ "$status" != 0 ]; then
        stamp "down"
        $COMPOSE down --volumes --remove-orphans -t 10 >/dev/null 2>&1 || true
        if [ "$ours" = 1 ]; then deploy/local-engine.sh stop; fi
    fi
    exit $status
}
trap cleanup EXIT INT TERM

stamp "base image"
BASE=$(deploy/local-base-image.sh)
export INTERPRET_TEST_BASE_IMAGE="$BASE"

mkdir -p var/deploy/wheels
for wheel in "$TORCH_WHEELS"/torch-2.13.0+cpu-*.whl; do
    [ -f "$wheel" ] || continue
    target="var/deploy/wheels/$(basename "$wheel")"
    [ -f "$target" ] || ln "$wheel" "$target" 2>/dev/null || cp "$wheel" "$target"
done

for target in store gateway flower simulator restructurer trainer; do
    stamp "image interpretrt-$target"
    # The classic builder: engine 20.10 has no BuildKit front end the client could reach here.
    DOCKER_BUILDKIT=0 nice -n 10 docker build -q --network host -f deploy/Dockerfile \
        --target "$target" --build-arg BASE_IMAGE="$BASE" \
        --build-arg LOCAL_WHEELS=var/deploy/wheels -t "interpretrt-$target" . >/dev/null
done

if [ "$images_only" = 1 ]; then stamp "images ready"; exit 0; fi

stamp "up"
# On the host's network a container publishes nothing, and compose refuses a service that still
# lists ports: the merged file, less the gateway's and Flower's `ports:`, is what runs.
$COMPOSE config >var/deploy/compose.run.yml
.venv/bin/python - var/deploy/compose.run.yml <<'PY'
import sys

import yaml

path = sys.argv[1]
with open(path) as file:
    config = yaml.safe_load(file)
for service in config["services"].values():
    service.pop("ports", None)
with open(path, "w") as file:
    yaml.safe_dump(config, file, sort_keys=False)
PY
COMPOSE="docker-compose --compatibility -p $PROJECT -f var/deploy/compose.run.yml"
$COMPOSE up -d --no-build
stamp "tests"
INTERPRET_TEST_BASE_URL=http://127.0.0.1:28000 \
INTERPRET_TEST_EXPERIMENTER_KEY="$INTERPRET_GATEWAY_EXPERIMENTER_KEY" \
INTERPRET_TEST_COMPOSE_PROJECT=$PROJECT \
INTERPRET_TEST_COMPOSE_COMMAND="$COMPOSE" \
INTERPRET_TEST_STORE_URL=http://127.0.0.1:28001 \
    .venv/bin/pytest -q -p no:cacheprovider "$@"
