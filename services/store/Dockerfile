# The session store: SQLAlchemy models, Alembic migrations and the internal REST API.
# Build from the repository root so that the shared library is in the context:
#   docker build -f services/store/Dockerfile -t interpretrt-store .
# It runs the migrations, then serves on port 8001. Set INTERPRET_DATABASE_URL (or DATABASE_URL)
# to a PostgreSQL URL and INTERPRET_STORE_TOKEN to the shared secret; SQLite lands in /data.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    INTERPRET_STORE_HOST=0.0.0.0 \
    INTERPRET_STORE_PORT=8001 \
    INTERPRET_DATABASE_URL=sqlite:////data/store.db

WORKDIR /app
COPY pyproject.toml constraints.txt README.md ./
COPY shared ./shared
COPY services ./services
# The store never imports torch or Box2D: install the package without its declared dependencies
# and add only what the store imports, which keeps the image small.
RUN pip install -c constraints.txt --no-deps . \
    && pip install -c constraints.txt "numpy>=1.26" "sqlalchemy>=2.0" "alembic>=1.13" \
        "psycopg[binary]>=3.1" "fastapi>=0.115" "uvicorn[standard]>=0.30" "httpx>=0.27" \
        "pydantic>=2.7" "pydantic-settings>=2.3" "safetensors>=0.4" "python-multipart>=0.0.9"

# The service runs as an unprivileged user with a fixed uid/gid (10001; docker-compose.yml
# sets the same `user:`). It owns nothing in the image: the code and site-packages stay root's
# and read-only to it. What it writes goes to /tmp (HOME and the caches point there), a tmpfs
# in docker-compose.yml, where the root file system is mounted read-only.
# SQLite, when no PostgreSQL URL is set, lands in the /data volume.
RUN groupadd --gid 10001 store \
    && useradd --uid 10001 --gid 10001 --no-create-home --no-log-init --home-dir /tmp \
        --shell /usr/sbin/nologin store \
    && mkdir -p /data && chown 10001:10001 /data
ENV HOME=/tmp \
    TMPDIR=/tmp \
    XDG_CACHE_HOME=/tmp/.cache \
    MPLCONFIGDIR=/tmp/matplotlib
USER 10001:10001
VOLUME /data
EXPOSE 8001
HEALTHCHECK --interval=10s --timeout=3s --start-period=20s --retries=3 \
    CMD python -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ['INTERPRET_STORE_PORT'] + '/health', timeout=2)" || exit 1
CMD ["python", "-m", "interpretrt.store"]
