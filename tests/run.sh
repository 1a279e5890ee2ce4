#!/bin/sh
# make test: the pytest suite, then the compose tests against the stack deploy/compose-test.sh
# builds and starts. The stack's images (the slow part on a new machine: a Debian base image and
# five builds) are built in the background, niced, while the suite runs; the compose tests start
# when both are done. Both parts always run; the exit status fails if either failed.
# INTERPRET_TEST_SKIP_DEPLOY=1 leaves the compose part out knowingly (the Makefile's deploy-tools
# target says when it is needed).
#   tests/run.sh [pytest arguments for the suite]
set -u
cd "$(dirname "$0")/.."
stamp() { echo "[make test $(date -u +%H:%M:%S)] $*"; }
now() { date +%s; }
started=$(now)
images=""
if [ -z "${INTERPRET_TEST_SKIP_DEPLOY:-}" ]; then
    mkdir -p var/deploy
    stamp "building the compose stack's images in the background (log: var/deploy/images.log)"
    deploy/compose-test.sh images >var/deploy/images.log 2>&1 &
    images=$!
    trap 'kill "$images" 2>/dev/null; exit 130' INT TERM
fi

status=0
.venv/bin/pytest -q -m "not compose" "$@" || status=$?
suite_s=$(( $(now) - started ))
stamp "pytest suite: exit $status after ${suite_s} s"

if [ -z "$images" ]; then
    stamp "compose tests left out (INTERPRET_TEST_SKIP_DEPLOY is set)"
    exit $status
fi
if ! wait "$images"; then
    stamp "the compose stack's images did not build; the end of var/deploy/images.log:"
    tail -40 var/deploy/images.log
    exit 1
fi
waited_s=$(( $(now) - started - suite_s ))
stamp "images ready (${waited_s} s waited after the suite); the compose tests"
compose_status=0
# Only the compose tests: the rest of tests/deploy ran in the suite.
deploy/compose-test.sh tests/deploy -m compose || compose_status=$?
stamp "compose tests: exit $compose_status, $(( $(now) - started - suite_s - waited_s )) s;" \
      "all of make test: $(( $(now) - started )) s"
[ "$status" = 0 ] && status=$compose_status
exit $status
