# The gateway: the public REST API, auth and the web UI. It submits jobs through
# `interpretrt.jobs.dispatch` (Redis) and reads results from the store.
# Build from the repository root so that the shared library is in the context:
#   docker build -f services/gateway/Dockerfile -t interpretrt-gateway .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    INTERPRET_GATEWAY_HOST=0.0.0.0 \
    INTERPRET_GATEWAY_PORT=8000

# Box2D has wheels for CPython 3.11 on x86-64; swig and a compiler cover the other platforms.
RUN apt-get update \
    && apt-get install -y --no-install-recommends swig build-essential \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
# torch first, the CPU build from PyTorch's own index and at the pinned version: the project's
# install below then finds it satisfied and never pulls the multi-GB CUDA build.
COPY pyproject.toml constraints.txt README.md ./
RUN pip install -c constraints.txt torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
COPY shared ./shared
COPY services ./services
COPY prompts ./prompts
RUN pip install -c constraints.txt -e .

# The service runs as an unprivileged user with a fixed uid/gid (10002; docker-compose.yml
# sets the same `user:`). It owns nothing in the image: the code and site-packages stay root's
# and read-only to it. What it writes goes to /tmp (HOME and the caches point there), a tmpfs
# in docker-compose.yml, where the root file system is mounted read-only.
RUN groupadd --gid 10002 gateway \
    && useradd --uid 10002 --gid 10002 --no-create-home --no-log-init --home-dir /tmp \
        --shell /usr/sbin/nologin gateway
ENV HOME=/tmp \
    TMPDIR=/tmp \
    XDG_CACHE_HOME=/tmp/.cache \
    MPLCONFIGDIR=/tmp/matplotlib
USER 10002:10002
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --start-period=20s --retries=3 \
    CMD python -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ['INTERPRET_GATEWAY_PORT'] + '/health', timeout=2)" || exit 1
CMD ["python", "-m", "interpretrt.gateway"]
