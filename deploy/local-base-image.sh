#!/bin/sh
# The base image for building and testing the stack where no image registry is reachable: Debian
# bookworm from its mirror (debootstrap) with Python 3.11, venv and pip, Redis and PostgreSQL,
# imported into the engine at DOCKER_HOST, then given this machine's CA bundle (pip in the image
# builds then trusts what the host trusts, a TLS-inspecting proxy included) and tagged $TAG. The
# root file system's tarball is kept in var/deploy/, so a second run is a no-op (the tag exists)
# and a fresh engine only re-imports.
#   deploy/local-base-image.sh        (prints the tag)
set -eu
ROOT=$(cd "$(dirname "$0")/.." && pwd)
CACHE="$ROOT/var/deploy"
# Bump the suffix when the package list changes: the cached tarball and tag are by this name.
TAG=interpret-local/base:bookworm-1
ROOTFS_TAG=interpret-local/rootfs:bookworm-1
HOST_CA=${INTERPRET_HOST_CA_BUNDLE:-/etc/ssl/certs/ca-certificates.crt}
TARBALL="$CACHE/base-bookworm-1.tar"
MIRROR=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
PACKAGES=python3.11,python3-venv,python3-pip,ca-certificates,redis-server,postgresql,passwd

if docker image inspect "$TAG" >/dev/null 2>&1; then echo "$TAG"; exit 0; fi
mkdir -p "$CACHE"
if [ ! -f "$TARBALL" ]; then
    command -v debootstrap >/dev/null || { echo "no debootstrap: apt-get install debootstrap" >&2; exit 1; }
    rootfs="$CACHE/rootfs"
    rm -rf "$rootfs"
    nice -n 10 debootstrap --variant=minbase --include="$PACKAGES" bookworm "$rootfs" "$MIRROR" >&2
    # The image has no init: services are started by their containers' commands.
    rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/*
    printf 'deb %s bookworm main\n' "$MIRROR" >"$rootfs/etc/apt/sources.list"
    tar -C "$rootfs" --numeric-owner -cf "$TARBALL.part" .
    mv "$TARBALL.part" "$TARBALL"
    rm -rf "$rootfs"
fi
docker image inspect "$ROOTFS_TAG" >/dev/null 2>&1 || docker import \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8' \
    --change 'CMD ["/bin/bash"]' "$TARBALL" "$ROOTFS_TAG" >/dev/null
mkdir -p "$CACHE/host-ca"
cp "$HOST_CA" "$CACHE/host-ca/ca-certificates.crt"
printf '%s\n' "FROM $ROOTFS_TAG" \
    'COPY ca-certificates.crt /etc/ssl/certs/ca-certificates.crt' \
    'ENV PIP_CERT=/etc/ssl/certs/ca-certificates.crt SSL_CERT_FILE=/etc/ssl/certs/ca-certificates.crt' \
    | DOCKER_BUILDKIT=0 docker build -q -t "$TAG" -f - "$CACHE/host-ca" >/dev/null
echo "$TAG"
