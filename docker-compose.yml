# InterPReT as containers: `cp deploy/.env.example .env`, set the secrets, `docker compose up`.
# Public: the gateway on ${INTERPRET_GATEWAY_PUBLISH_PORT:-8000}; Flower (queues, behind a
# password) on the host's loopback, port ${INTERPRET_FLOWER_PUBLISH_PORT:-5555}.
# Everything else talks on the compose network only. See docs/deployment.md.
# The Python services' images are the targets of deploy/Dockerfile (build argument BASE_IMAGE, by
# default python:3.11-slim; LOCAL_WHEELS, a folder of wheels such as torch's CPU build).

x-worker-env: &worker-env
  INTERPRET_JOBS_REDIS_URL: redis://redis:6379/0
  # A deployment has its own Redis: no key prefix, so Flower sees the queues as they are.
  INTERPRET_JOBS_KEY_PREFIX: ""
  INTERPRET_JOBS_VISIBILITY_TIMEOUT_S: ${INTERPRET_JOBS_VISIBILITY_TIMEOUT_S:-7200}
  INTERPRET_JOBS_LEASE_S: ${INTERPRET_JOBS_LEASE_S:-120}
  INTERPRET_JOBS_QUEUED_GRACE_S: ${INTERPRET_JOBS_QUEUED_GRACE_S:-30}
  INTERPRET_JOBS_MAX_ATTEMPTS: ${INTERPRET_JOBS_MAX_ATTEMPTS:-5}
  INTERPRET_STORE_URL: http://store:8001
  INTERPRET_STORE_TOKEN: ${INTERPRET_STORE_TOKEN:?set INTERPRET_STORE_TOKEN in .env}
  INTERPRET_SANDBOX_CPU_SECONDS: ${INTERPRET_SANDBOX_CPU_SECONDS:-600}
  INTERPRET_SANDBOX_WALL_SECONDS: ${INTERPRET_SANDBOX_WALL_SECONDS:-900}
  INTERPRET_SANDBOX_MEMORY_MB: ${INTERPRET_SANDBOX_MEMORY_MB:-2048}

# What the Python containers may do (docs/deployment.md, "What the containers may do"). Each runs
# as its image's unprivileged user (`user:` below, the uid/gid its Dockerfile creates), with a
# read-only root file system, no capabilities, and no way to gain privileges (no setuid, no file
# capabilities). The only place it can write is a tmpfs on /tmp (plus its named volume, if it
# has one); HOME, TMPDIR and the caches point there (`*scratch-env`). This matters most for the
# restructurer, the trainer image (trainer, evaluator, reconciler) and the simulator: they start
# the sandbox children that run LLM-written code.
# The sandbox may create Linux namespaces for its children when it has the rights to. In a
# default Docker container it has not (Docker's seccomp profile refuses unshare without
# CAP_SYS_ADMIN), so the children rely on the sandbox's own seccomp filter and resource limits,
# and on this container. Do not add privileges (cap_add, seccomp=unconfined, privileged) to make
# namespaces work: that would widen the container for every process in it.
x-hardening: &hardening
  read_only: true
  # Docker mounts a tmpfs noexec, nosuid and nodev by default.
  tmpfs:
    - /tmp:size=64m,mode=1777
  security_opt:
    - no-new-privileges:true
  cap_drop:
    - ALL

x-scratch-env: &scratch-env
  HOME: /tmp
  TMPDIR: /tmp
  XDG_CACHE_HOME: /tmp/.cache
  MPLCONFIGDIR: /tmp/matplotlib

x-worker-depends: &worker-depends
  redis:
    condition: service_healthy
  store:
    condition: service_healthy

services:
  redis:
    image: redis:7.2-alpine
    # Redis and PostgreSQL run as their images' own non-root users (redis, postgres) from the
    # start, so their entrypoints skip the root-only chown and privilege drop and need no
    # capability. A new volume is created owned by that user; an old one was chowned to it.
    user: redis
    security_opt:
      - no-new-privileges:true
    cap_drop:
      - ALL
    # Append-only keeps queued messages over a restart; if they are lost anyway, the reconciler
    # sends the store's queued jobs again.
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

  postgres:
    image: postgres:16-alpine
    # The image's own non-root user, as for Redis above.
    user: postgres
    security_opt:
      - no-new-privileges:true
    cap_drop:
      - ALL
    environment:
      POSTGRES_USER: ${POSTGRES_USER:-interpret}
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}
      POSTGRES_DB: ${POSTGRES_DB:-interpret}
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U \"$${POSTGRES_USER}\" -d \"$${POSTGRES_DB}\""]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  store:
    build:
      context: .
      dockerfile: deploy/Dockerfile
      target: store
    image: interpretrt-store
    <<: *hardening
    user: "10001:10001"
    environment:
      <<: *scratch-env
      INTERPRET_STORE_ENVIRONMENT: production
      INTERPRET_DATABASE_URL: postgresql+psycopg://${POSTGRES_USER:-interpret}:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}@postgres:5432/${POSTGRES_DB:-interpret}
      INTERPRET_STORE_HOST: 0.0.0.0
      INTERPRET_STORE_PORT: "8001"
      INTERPRET_STORE_TOKEN: ${INTERPRET_STORE_TOKEN:?set INTERPRET_STORE_TOKEN in .env}
    depends_on:
      postgres:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8001/health', timeout=2)"]
      interval: 10s
      timeout: 5s
      start_period: 30s
      retries: 5
    restart: unless-stopped

  simulator:
    build:
      context: .
      dockerfile: deploy/Dockerfile
      target: simulator
    image: interpretrt-simulator
    <<: *hardening
    user: "10003:10003"
    environment:
      <<: *scratch-env
      INTERPRET_SIMULATOR_HOST: 0.0.0.0
      INTERPRET_SIMULATOR_PORT: "8010"
      INTERPRET_SIMULATOR_DEMONSTRATIONS_DIR: /data/demonstrations
      INTERPRET_SIMULATOR_EVALUATION_PROCESSES: ${INTERPRET_SIMULATOR_EVALUATION_PROCESSES:-2}
      INTERPRET_STORE_URL: http://store:8001
      INTERPRET_STORE_TOKEN: ${INTERPRET_STORE_TOKEN:?set INTERPRET_STORE_TOKEN in .env}
    volumes:
      - demonstrations:/data/demonstrations
    depends_on:
      store:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8010/health', timeout=2)"]
      interval: 10s
      timeout: 5s
      start_period: 30s
      retries: 5
    restart: unless-stopped

  gateway:
    build:
      context: .
      dockerfile: deploy/Dockerfile
      target: gateway
    image: interpretrt-gateway
    <<: *hardening
    user: "10002:10002"
    environment:
      <<: [*worker-env, *scratch-env]
      INTERPRET_GATEWAY_ENVIRONMENT: production
      INTERPRET_GATEWAY_HOST: 0.0.0.0
      INTERPRET_GATEWAY_PORT: "8000"
      INTERPRET_GATEWAY_EXPERIMENTER_KEY: ${INTERPRET_GATEWAY_EXPERIMENTER_KEY:?set INTERPRET_GATEWAY_EXPERIMENTER_KEY in .env}
      INTERPRET_GATEWAY_SIMULATOR_URL: http://simulator:8010
      INTERPRET_GATEWAY_REDIS_URL: redis://redis:6379/0
    ports:
      - "${INTERPRET_GATEWAY_PUBLISH_PORT:-8000}:8000"
    depends_on:
      redis:
        condition: service_healthy
      store:
        condition: service_healthy
      simulator:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=2)"]
      interval: 10s
      timeout: 5s
      start_period: 30s
      retries: 5
    restart: unless-stopped

  restructurer:
    build:
      context: .
      dockerfile: deploy/Dockerfile
      target: restructurer
    image: interpretrt-restructurer
    <<: *hardening
    user: "10004:10004"
    environment:
      <<: [*worker-env, *scratch-env]
      INTERPRET_WORKER_QUEUE: restructure
      INTERPRET_WORKER_NODE: restructure
      # Restructure jobs run at once, in threads of the one worker: each mostly waits minutes
      # on the LLM, so twenty participants pressing Train together need not queue behind one
      # another (issue #14). 1 is the solo pool, one job at a time.
      INTERPRET_WORKER_CONCURRENCY: "16"
      INTERPRET_LLM_PROVIDER: ${INTERPRET_LLM_PROVIDER:-offline}
      INTERPRET_LLM_BASE_URL: ${INTERPRET_LLM_BASE_URL:-https://api.openai.com/v1}
      INTERPRET_LLM_MODEL: ${INTERPRET_LLM_MODEL:-gpt-5-mini}
      INTERPRET_LLM_API_KEY: ${INTERPRET_LLM_API_KEY:-}
      INTERPRET_LLM_CACHE_DIR: /data/restructurer
    volumes:
      - restructurer-cache:/data/restructurer
    depends_on: *worker-depends
    healthcheck:
      # Not a broker ping (a solo-pool worker cannot answer one while it runs a job, and a
      # threaded one says nothing of its jobs): check that it can reach its broker and store
      # (the container exits if the worker process does).
      test: ["CMD", "python", "-m", "interpretrt.jobs.healthcheck"]
      interval: 30s
      timeout: 10s
      start_period: 60s
      retries: 3
    restart: unless-stopped

  trainer:
    build:
      context: .
      dockerfile: deploy/Dockerfile
      target: trainer
    image: interpretrt-trainer
    <<: *hardening
    user: "10005:10005"
    environment:
      <<: [*worker-env, *scratch-env]
      INTERPRET_WORKER_QUEUE: train
      INTERPRET_WORKER_NODE: train
    depends_on: *worker-depends
    deploy:
      replicas: ${INTERPRET_TRAINER_REPLICAS:-2}
    healthcheck:
      # A solo-pool worker does not answer a broker ping while it runs a job: check that it can
      # reach its broker and store instead (the container exits if the worker process does).
      test: ["CMD", "python", "-m", "interpretrt.jobs.healthcheck"]
      interval: 30s
      timeout: 10s
      start_period: 60s
      retries: 3
    restart: unless-stopped

  evaluator:
    image: interpretrt-trainer
    build:
      context: .
      dockerfile: deploy/Dockerfile
      target: trainer
    <<: *hardening
    user: "10005:10005"
    environment:
      <<: [*worker-env, *scratch-env]
      INTERPRET_WORKER_QUEUE: evaluate
      INTERPRET_WORKER_NODE: evaluate
    depends_on: *worker-depends
    healthcheck:
      # A solo-pool worker does not answer a broker ping while it runs a job: check that it can
      # reach its broker and store instead (the container exits if the worker process does).
      test: ["CMD", "python", "-m", "interpretrt.jobs.healthcheck"]
      interval: 30s
      timeout: 10s
      start_period: 60s
      retries: 3
    restart: unless-stopped

  reconciler:
    image: interpretrt-trainer
    build:
      context: .
      dockerfile: deploy/Dockerfile
      target: trainer
    <<: *hardening
    user: "10005:10005"
    command: ["python", "-m", "interpretrt.jobs.reconciler"]
    environment:
      <<: [*worker-env, *scratch-env]
      INTERPRET_JOBS_RECONCILE_INTERVAL_S: ${INTERPRET_JOBS_RECONCILE_INTERVAL_S:-10}
      INTERPRET_JOBS_HEARTBEAT_FILE: /tmp/reconciler-heartbeat
    depends_on: *worker-depends
    healthcheck:
      # Healthy while a pass finished within the last minute.
      test: ["CMD", "python", "-c", "import os, sys, time; sys.exit(time.time() - os.path.getmtime('/tmp/reconciler-heartbeat') > 60)"]
      interval: 15s
      timeout: 5s
      start_period: 30s
      retries: 3
    restart: unless-stopped

  flower:
    # Our light image with Flower, started by `python -m interpretrt.jobs.flower`, which refuses
    # to start without INTERPRET_FLOWER_BASIC_AUTH (a strong password) and hands it to Flower in
    # its environment, not on its command line. Published on the host's loopback only: reach it
    # from elsewhere through an SSH tunnel or a TLS proxy (docs/deployment.md).
    build:
      context: .
      dockerfile: deploy/Dockerfile
      target: flower
    image: interpretrt-flower
    <<: *hardening
    user: "10006:10006"
    environment:
      <<: *scratch-env
      INTERPRET_FLOWER_BASIC_AUTH: ${INTERPRET_FLOWER_BASIC_AUTH:?set INTERPRET_FLOWER_BASIC_AUTH in .env}
      INTERPRET_FLOWER_HOST: 0.0.0.0
      INTERPRET_FLOWER_PORT: "5555"
      INTERPRET_JOBS_REDIS_URL: redis://redis:6379/0
      # The workers' (empty) key prefix: Flower reads their queues and events as they are.
      INTERPRET_JOBS_KEY_PREFIX: ""
    ports:
      - "127.0.0.1:${INTERPRET_FLOWER_PUBLISH_PORT:-5555}:5555"
    depends_on:
      redis:
        condition: service_healthy
    healthcheck:
      # /healthcheck is the one page Flower serves without the password.
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:5555/healthcheck', timeout=2)"]
      interval: 15s
      timeout: 5s
      start_period: 20s
      retries: 3
    restart: unless-stopped

volumes:
  redis-data:
  postgres-data:
  demonstrations:
  restructurer-cache:
