#!/bin/sh
# A Docker engine for the compose tests on a machine that has none running: started from Debian's
# dockerd with no bridge and no firewall rules (every test container uses the host's network, on
# loopback ports), its socket, data, state and pidfile under var/docker/. `stop` ends only the
# engine this script started (its pidfile), and the containers with it.
#   deploy/local-engine.sh start|stop|env
set -eu
ROOT=$(cd "$(dirname "$0")/.." && pwd)
STATE="$ROOT/var/docker"
SOCK="$STATE/docker.sock"
PIDFILE="$STATE/dockerd.pid"

answers() { DOCKER_HOST="unix://$SOCK" docker version --format '{{.Server.Version}}' >/dev/null 2>&1; }

case "${1:-}" in
start)
    if answers; then echo "engine already answers at unix://$SOCK"; exit 0; fi
    command -v dockerd >/dev/null || { echo "no dockerd: apt-get install docker.io" >&2; exit 1; }
    [ "$(id -u)" = 0 ] || { echo "dockerd needs root" >&2; exit 1; }
    mkdir -p "$STATE/data" "$STATE/exec"
    # --bridge=none and --iptables=false: the engine makes no network interface and touches no
    # firewall; --ip-forward/--ip-masq off for the same reason. Niced, with its containers and
    # builds (they inherit it): make test builds the images while the pytest suite runs.
    nohup nice -n 10 ionice -c 2 -n 7 \
        dockerd --host "unix://$SOCK" --data-root "$STATE/data" --exec-root "$STATE/exec" \
        --pidfile "$PIDFILE" --bridge=none --iptables=false --ip6tables=false \
        --ip-forward=false --ip-masq=false --userland-proxy=false \
        >"$STATE/dockerd.log" 2>&1 &
    for _ in $(seq 60); do answers && { echo "engine up at unix://$SOCK"; exit 0; }; sleep 1; done
    echo "dockerd did not answer in 60 s; its log: $STATE/dockerd.log" >&2; tail -20 "$STATE/dockerd.log" >&2
    exit 1 ;;
stop)
    [ -f "$PIDFILE" ] || { echo "no engine of ours running"; exit 0; }
    pid=$(cat "$PIDFILE")
    if answers; then
        ids=$(DOCKER_HOST="unix://$SOCK" docker ps -q)
        [ -z "$ids" ] || DOCKER_HOST="unix://$SOCK" docker stop -t 10 $ids >/dev/null
    fi
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 30); do kill -0 "$pid" 2>/dev/null || break; sleep 1; done
    kill -0 "$pid" 2>/dev/null && kill -KILL "$pid"
    rm -f "$PIDFILE"
    # dockerd leaves its bind mount of the host's network namespace behind.
    if mountpoint -q "$STATE/exec/netns/default" 2>/dev/null; then
        umount "$STATE/exec/netns/default"
    fi
    echo "engine stopped" ;;
env)
    echo "export DOCKER_HOST=unix://$SOCK" ;;
*)
    echo "usage: $0 start|stop|env" >&2; exit 2 ;;
esac
