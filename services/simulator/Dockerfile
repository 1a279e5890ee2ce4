# The simulator service: live driving (WebSocket), track geometry, rollouts and evaluation.
# Build from the repository root so that the shared library is in the context:
#   docker build -f services/simulator/Dockerfile -t interpretrt-simulator .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    INTERPRET_SIMULATOR_HOST=0.0.0.0 \
    INTERPRET_SIMULATOR_PORT=8010 \
    INTERPRET_SIMULATOR_DEMONSTRATIONS_DIR=/data/demonstrations

# Box2D ships wheels for CPython 3.11; swig and a compiler are here for platforms where it does not.
RUN apt-get update \
    && apt-get install -y --no-install-recommends swig build-essential curl \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY pyproject.toml constraints.txt README.md ./
# torch first, the CPU build from PyTorch's own index at the pinned version (rollouts of
# structured policies run torch in the sandbox): the install below then finds it satisfied and
# never pulls the multi-GB CUDA build.
RUN pip install -c constraints.txt torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
COPY shared ./shared
COPY services ./services
COPY prompts ./prompts
RUN pip install -c constraints.txt .

# The service runs as an unprivileged user with a fixed uid/gid (10003; docker-compose.yml
# sets the same `user:`). It owns nothing in the image: the code and site-packages stay root's
# and read-only to it. What it writes goes to /tmp (HOME and the caches point there), a tmpfs
# in docker-compose.yml, where the root file system is mounted read-only.
# Recorded demonstrations go to the /data/demonstrations volume.
RUN groupadd --gid 10003 simulator \
    && useradd --uid 10003 --gid 10003 --no-create-home --no-log-init --home-dir /tmp \
        --shell /usr/sbin/nologin simulator \
    && mkdir -p /data/demonstrations && chown 10003:10003 /data/demonstrations
ENV HOME=/tmp \
    TMPDIR=/tmp \
    XDG_CACHE_HOME=/tmp/.cache \
    MPLCONFIGDIR=/tmp/matplotlib
USER 10003:10003
VOLUME /data/demonstrations
EXPOSE 8010
HEALTHCHECK --interval=10s --timeout=3s --start-period=20s --retries=3 \
    CMD curl -fsS "http://127.0.0.1:${INTERPRET_SIMULATOR_PORT}/health" || exit 1
CMD ["python", "-m", "interpretrt.simulator"]
