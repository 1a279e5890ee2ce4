# The images of the Python services, one target each, all from this file:
#   docker build -f deploy/Dockerfile --target gateway -t interpretrt-gateway .
# (from the repository root: the context holds shared/, services/ and prompts/ whole). Two
# environments are built once and shared: `light` (store, gateway, flower: no torch) and
# `full` (simulator, restructurer, trainer: torch's CPU build). What goes into each is decided in
# one place, deploy/install-python.sh.
#
# Build arguments:
#   BASE_IMAGE      the Python 3.11 image to start from (default the official slim one; where no
#                   registry is reachable, deploy/local-base-image.sh builds one from Debian's
#                   packages)
#   LOCAL_WHEELS    a folder of the build context whose wheels pip may use first (torch's CPU
#                   wheel, say); the default holds none, so torch comes from PyTorch's CPU index
#   BUILD_PACKAGES  Debian packages the build stage needs (e.g. "swig build-essential" where
#                   Box2D has no wheel: x86-64 has one); never part of a final image
ARG BASE_IMAGE=python:3.11-slim

FROM ${BASE_IMAGE} AS base
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PATH=/opt/venv/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
WORKDIR /app

# --- build stages: the dependencies in /opt/venv, from pyproject.toml alone (their layers
# outlive edits to the sources)
FROM base AS build
ARG BUILD_PACKAGES=""
RUN if [ -n "$BUILD_PACKAGES" ]; then \
        apt-get update && apt-get install -y --no-install-recommends $BUILD_PACKAGES \
        && rm -rf /var/lib/apt/lists/*; fi
ARG LOCAL_WHEELS=deploy/wheels
COPY ${LOCAL_WHEELS}/ /wheels/
COPY pyproject.toml constraints.txt deploy/install-python.sh ./

FROM build AS build-light
RUN sh install-python.sh deps light

# --- the runtime images copy the environment out of the build stage (no compilers, no wheels),
# then the sources; everything owned by root. The stages without torch come first: the classic
# builder builds every stage before the target, so the store and the gateway never wait for it.
FROM base AS light
COPY --from=build-light /opt/venv /opt/venv
# The sources and the project's editable install last: an edit to the code redoes only these
# layers, not the copy of the environment.
COPY pyproject.toml constraints.txt README.md deploy/install-python.sh ./
COPY shared ./shared
COPY services ./services
COPY prompts ./prompts
RUN sh install-python.sh project
# The unprivileged users write only to /tmp (a tmpfs in docker-compose.yml, where the root file
# system is read-only) and to their volumes.
ENV HOME=/tmp \
    TMPDIR=/tmp \
    XDG_CACHE_HOME=/tmp/.cache \
    MPLCONFIGDIR=/tmp/matplotlib

# --- one target per service: its user (fixed uid/gid, docker-compose.yml repeats it as `user:`),
# its volume's folder, its command. The user owns nothing but that folder.
FROM light AS store
ENV INTERPRET_STORE_HOST=0.0.0.0 \
    INTERPRET_STORE_PORT=8001 \
    INTERPRET_DATABASE_URL=sqlite:////data/store.db
# SQLite, when no PostgreSQL URL is set, lands in the /data volume.
RUN groupadd --gid 10001 store \
    && useradd --uid 10001 --gid 10001 --no-create-home --no-log-init --home-dir /tmp \
        --shell /usr/sbin/nologin store \
    && mkdir -p /data && chown 10001:10001 /data
USER 10001:10001
VOLUME /data
EXPOSE 8001
HEALTHCHECK --interval=10s --timeout=3s --start-period=20s --retries=3 \
    CMD python -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ['INTERPRET_STORE_PORT'] + '/health', timeout=2)" || exit 1
CMD ["python", "-m", "interpretrt.store"]

FROM light AS gateway
ENV INTERPRET_GATEWAY_HOST=0.0.0.0 \
    INTERPRET_GATEWAY_PORT=8000
RUN groupadd --gid 10002 gateway \
    && useradd --uid 10002 --gid 10002 --no-create-home --no-log-init --home-dir /tmp \
        --shell /usr/sbin/nologin gateway
USER 10002:10002
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --start-period=20s --retries=3 \
    CMD python -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ['INTERPRET_GATEWAY_PORT'] + '/health', timeout=2)" || exit 1
CMD ["python", "-m", "interpretrt.gateway"]

# Flower, the queue monitor (the `flower` extra is part of the light environment). Its entry
# point refuses to start without INTERPRET_FLOWER_BASIC_AUTH; inside a container it listens on
# every interface, and docker-compose.yml publishes it on the host's loopback only.
FROM light AS flower
ENV INTERPRET_FLOWER_HOST=0.0.0.0 \
    INTERPRET_FLOWER_PORT=5555
RUN groupadd --gid 10006 flower \
    && useradd --uid 10006 --gid 10006 --no-create-home --no-log-init --home-dir /tmp \
        --shell /usr/sbin/nologin flower
USER 10006:10006
EXPOSE 5555
# /healthcheck is the one page Flower serves without the password.
HEALTHCHECK --interval=15s --timeout=5s --start-period=20s --retries=3 \
    CMD python -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ['INTERPRET_FLOWER_PORT'] + '/healthcheck', timeout=2)" || exit 1
CMD ["python", "-m", "interpretrt.jobs.flower"]

# --- the same with torch ----------------------------------------------------------------------
FROM build AS build-full
RUN sh install-python.sh deps full

FROM base AS full
COPY --from=build-full /opt/venv /opt/venv
# The sources and the project's editable install last: an edit to the code redoes only these
# layers, not the copy of the environment.
COPY pyproject.toml constraints.txt README.md deploy/install-python.sh ./
COPY shared ./shared
COPY services ./services
COPY prompts ./prompts
RUN sh install-python.sh project
ENV HOME=/tmp \
    TMPDIR=/tmp \
    XDG_CACHE_HOME=/tmp/.cache \
    MPLCONFIGDIR=/tmp/matplotlib

FROM full AS simulator
ENV INTERPRET_SIMULATOR_HOST=0.0.0.0 \
    INTERPRET_SIMULATOR_PORT=8010 \
    INTERPRET_SIMULATOR_DEMONSTRATIONS_DIR=/data/demonstrations
# Recorded demonstrations go to the /data/demonstrations volume.
RUN groupadd --gid 10003 simulator \
    && useradd --uid 10003 --gid 10003 --no-create-home --no-log-init --home-dir /tmp \
        --shell /usr/sbin/nologin simulator \
    && mkdir -p /data/demonstrations && chown 10003:10003 /data/demonstrations
USER 10003:10003
VOLUME /data/demonstrations
EXPOSE 8010
HEALTHCHECK --interval=10s --timeout=3s --start-period=20s --retries=3 \
    CMD python -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ['INTERPRET_SIMULATOR_PORT'] + '/health', timeout=2)" || exit 1
CMD ["python", "-m", "interpretrt.simulator"]

FROM full AS restructurer
# The result cache of the restructurer (an unchanged prompt is not sent to the LLM twice).
ENV INTERPRET_LLM_CACHE_DIR=/data/restructurer
RUN groupadd --gid 10004 restructurer \
    && useradd --uid 10004 --gid 10004 --no-create-home --no-log-init --home-dir /tmp \
        --shell /usr/sbin/nologin restructurer \
    && mkdir -p /data/restructurer && chown 10004:10004 /data/restructurer
USER 10004:10004
VOLUME /data/restructurer
# A worker has no HTTP port, and a solo-pool worker does not answer a broker ping while it runs a
# job: the healthcheck checks that it reaches its broker and the store.
HEALTHCHECK --interval=30s --timeout=10s --start-period=60s --retries=3 \
    CMD python -m interpretrt.jobs.healthcheck || exit 1
# INTERPRET_WORKER_CONCURRENCY restructure jobs at once, in threads (1: the solo pool): a
# restructure mostly waits on the LLM, so one worker holds many calls.
CMD ["sh", "-c", "exec interpret worker --queue \"${INTERPRET_WORKER_QUEUE:-restructure}\" --name \"${INTERPRET_WORKER_NODE:-restructure}\" --concurrency \"${INTERPRET_WORKER_CONCURRENCY:-16}\""]

# The trainer image runs the train and evaluate workers and the reconciler.
FROM full AS trainer
RUN groupadd --gid 10005 trainer \
    && useradd --uid 10005 --gid 10005 --no-create-home --no-log-init --home-dir /tmp \
        --shell /usr/sbin/nologin trainer
USER 10005:10005
HEALTHCHECK --interval=30s --timeout=10s --start-period=60s --retries=3 \
    CMD python -m interpretrt.jobs.healthcheck || exit 1
# One job at a time (the solo pool): a training or an evaluation keeps a core busy.
CMD ["sh", "-c", "exec interpret worker --queue \"${INTERPRET_WORKER_QUEUE:-train}\" --name \"${INTERPRET_WORKER_NODE:-train}\" --concurrency \"${INTERPRET_WORKER_CONCURRENCY:-1}\""]
