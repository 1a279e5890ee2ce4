# The compose stack on a test machine (deploy/compose-test.sh): every container on the host's
# network, listening on 127.0.0.1 only, on ports no local stack uses, so the engine needs no
# bridge and no firewall rule and no traffic leaves loopback. Redis and PostgreSQL come from
# Debian's packages in the local base image (deploy/local-base-image.sh), as no registry may be
# reachable. Flower is our own image too (target `flower`), behind the run's basic-auth secret.
#   docker-compose --compatibility -f docker-compose.yml -f deploy/compose.test.yml up -d
# Ports: Redis 26379, PostgreSQL 25432, store 28001, simulator 28010, gateway 28000, Flower 25555.

x-test-worker-env: &test-worker-env
  INTERPRET_JOBS_REDIS_URL: redis://127.0.0.1:26379/0
  INTERPRET_STORE_URL: http://127.0.0.1:28001

x-test-build: &test-build
  context: .
  dockerfile: deploy/Dockerfile
  network: host
  args:
    BASE_IMAGE: ${INTERPRET_TEST_BASE_IMAGE:-interpret-local/base:bookworm-1}
    LOCAL_WHEELS: var/deploy/wheels

services:
  redis:
    image: ${INTERPRET_TEST_BASE_IMAGE:-interpret-local/base:bookworm-1}
    network_mode: host
    # Debian's redis user owns /var/lib/redis, which the new volume copies.
    command: ["redis-server", "--bind", "127.0.0.1", "--port", "26379", "--appendonly", "yes",
              "--dir", "/var/lib/redis", "--save", ""]
    volumes:
      - redis-test-data:/var/lib/redis
    healthcheck:
      test: ["CMD", "redis-cli", "-p", "26379", "ping"]

  postgres:
    image: ${INTERPRET_TEST_BASE_IMAGE:-interpret-local/base:bookworm-1}
    network_mode: host
    entrypoint: ["sh", "/deploy/local-postgres.sh"]
    environment:
      PGDATA: /var/lib/postgresql/interpret
      PGPORT: "25432"
    volumes:
      - ./deploy:/deploy:ro
      - postgres-test-data:/var/lib/postgresql
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -h 127.0.0.1 -p 25432 -U \"$${POSTGRES_USER}\" -d \"$${POSTGRES_DB}\""]

  store:
    build:
      <<: *test-build
      target: store
    network_mode: host
    environment:
      INTERPRET_DATABASE_URL: postgresql+psycopg://${POSTGRES_USER:-interpret}:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@127.0.0.1:25432/${POSTGRES_DB:-interpret}
      INTERPRET_STORE_HOST: 127.0.0.1
      INTERPRET_STORE_PORT: "28001"
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:28001/health', timeout=2)"]
      interval: 3s

  simulator:
    build:
      <<: *test-build
      target: simulator
    network_mode: host
    environment:
      INTERPRET_SIMULATOR_HOST: 127.0.0.1
      INTERPRET_SIMULATOR_PORT: "28010"
      INTERPRET_STORE_URL: http://127.0.0.1:28001
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:28010/health', timeout=2)"]
      interval: 3s

  gateway:
    build:
      <<: *test-build
      target: gateway
    network_mode: host
    environment:
      <<: *test-worker-env
      INTERPRET_GATEWAY_HOST: 127.0.0.1
      INTERPRET_GATEWAY_PORT: "28000"
      INTERPRET_GATEWAY_SIMULATOR_URL: http://127.0.0.1:28010
      INTERPRET_GATEWAY_REDIS_URL: redis://127.0.0.1:26379/0
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:28000/health', timeout=2)"]
      interval: 3s

  restructurer:
    build:
      <<: *test-build
      target: restructurer
    network_mode: host
    environment: *test-worker-env

  trainer:
    build:
      <<: *test-build
      target: trainer
    network_mode: host
    environment: *test-worker-env

  evaluator:
    build:
      <<: *test-build
      target: trainer
    network_mode: host
    environment: *test-worker-env

  reconciler:
    build:
      <<: *test-build
      target: trainer
    network_mode: host
    environment: *test-worker-env

  flower:
    build:
      <<: *test-build
      target: flower
    network_mode: host
    environment:
      INTERPRET_FLOWER_HOST: 127.0.0.1
      INTERPRET_FLOWER_PORT: "25555"
      INTERPRET_JOBS_REDIS_URL: redis://127.0.0.1:26379/0
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:25555/healthcheck', timeout=2)"]
      interval: 3s

volumes:
  redis-test-data:
  postgres-test-data:
