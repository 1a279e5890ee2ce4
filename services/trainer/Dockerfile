# The training worker: a Celery worker on the `train` queue (and, with another command, on the
# `evaluate` queue; docker-compose.yml runs both from this image).
# Build from the repository root so that the shared library is in the context:
#   docker build -f services/trainer/Dockerfile -t interpretrt-trainer .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1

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

# The service runs as an unprivileged user with a fixed uid/gid (10005; docker-compose.yml
# sets the same `user:`). It owns nothing in the image: the code and site-packages stay root's
# and read-only to it. What it writes goes to /tmp (HOME and the caches point there), a tmpfs
# in docker-compose.yml, where the root file system is mounted read-only.
RUN groupadd --gid 10005 trainer \
    && useradd --uid 10005 --gid 10005 --no-create-home --no-log-init --home-dir /tmp \
        --shell /usr/sbin/nologin trainer
ENV HOME=/tmp \
    TMPDIR=/tmp \
    XDG_CACHE_HOME=/tmp/.cache \
    MPLCONFIGDIR=/tmp/matplotlib
USER 10005:10005
# A worker has no HTTP port, and a solo-pool worker does not answer a broker ping while it runs a
# job: the healthcheck checks that it reaches its broker and the store.
HEALTHCHECK --interval=30s --timeout=10s --start-period=60s --retries=3 \
    CMD python -m interpretrt.jobs.healthcheck || exit 1
CMD ["sh", "-c", "exec celery -A interpretrt.jobs.app:celery_app worker -Q \"${INTERPRET_WORKER_QUEUE:-train}\" -n \"${INTERPRET_WORKER_NODE:-train}@%h\" --pool solo --loglevel INFO --without-gossip --without-mingle"]
