#!/bin/sh
# PostgreSQL from Debian's packages for the compose tests (deploy/compose.test.yml), where the
# official image cannot be pulled: on an empty $PGDATA it makes the cluster the official image
# would (POSTGRES_USER with POSTGRES_PASSWORD, database POSTGRES_DB), then serves on loopback.
set -eu
BIN=$(ls -d /usr/lib/postgresql/*/bin | tail -1)
if [ ! -s "$PGDATA/PG_VERSION" ]; then
    pwfile=$(mktemp)
    printf '%s\n' "$POSTGRES_PASSWORD" >"$pwfile"
    "$BIN/initdb" -D "$PGDATA" -U "$POSTGRES_USER" --pwfile="$pwfile" --auth=scram-sha-256 \
        -E UTF8 --locale=C.UTF-8 >/dev/null
    rm -f "$pwfile"
    echo "CREATE DATABASE \"$POSTGRES_DB\" OWNER \"$POSTGRES_USER\";" \
        | "$BIN/postgres" --single -D "$PGDATA" -j postgres >/dev/null
fi
exec "$BIN/postgres" -D "$PGDATA" -c listen_addresses=127.0.0.1 -p "$PGPORT" \
    -c unix_socket_directories=/tmp
