#!/usr/bin/env bash
# Start a local PostgreSQL server for the test suite and print its URL on stdout.
#
# Run as root on Debian 12 (or a derivative). Installs the `postgresql` package when no
# cluster is present, starts the newest cluster, and creates the role `gripsight`
# (password `gripsight`) and the database `gripsight_test` it owns. Safe to run again:
# what already exists is kept. Everything but the URL goes to stderr, so
#
#   export GRIPSIGHT_TEST_POSTGRES_URL="$(.ci/postgres.sh)"
#
# hands the URL to the tests (tests/evaluation/test_tune.py).
set -euo pipefail

ROLE=gripsight
PASSWORD=gripsight
DATABASE=gripsight_test
HOST=127.0.0.1

log() { echo "postgres.sh: $*" >&2; }

if [ "$(id -u)" -ne 0 ]; then
    log "must run as root (it installs packages and starts the server)"
    exit 2
fi

newest_version() {
    if [ -d /etc/postgresql ]; then
        ls /etc/postgresql | sort -V | tail -n 1
    fi
}

VERSION="$(newest_version)"
if [ -z "$VERSION" ] || ! command -v pg_ctlcluster >/dev/null 2>&1; then
    log "installing postgresql"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >&2
    apt-get install -y -qq --no-install-recommends postgresql >&2
    VERSION="$(newest_version)"
fi
if [ -z "$VERSION" ]; then
    # The package was installed without its default cluster: make one.
    VERSION="$(ls /usr/lib/postgresql | sort -V | tail -n 1)"
    log "creating cluster $VERSION/main"
    pg_createcluster "$VERSION" main >&2
fi
if [ ! -d "/etc/postgresql/$VERSION/main" ]; then
    log "creating cluster $VERSION/main"
    pg_createcluster "$VERSION" main >&2
fi

if pg_ctlcluster "$VERSION" main status >/dev/null 2>&1; then
    log "cluster $VERSION/main already running"
else
    log "starting cluster $VERSION/main"
    pg_ctlcluster "$VERSION" main start >&2
fi

PORT="$(pg_conftool -s "$VERSION" main show port 2>/dev/null || echo 5432)"

for _ in $(seq 1 60); do
    if pg_isready -q -h "$HOST" -p "$PORT"; then
        break
    fi
    sleep 0.5
done
if ! pg_isready -q -h "$HOST" -p "$PORT"; then
    log "server did not accept connections on $HOST:$PORT within 30 s"
    exit 1
fi

as_postgres() {
    # cd: psql warns when it cannot read the current folder as user postgres.
    (cd / && runuser -u postgres -- "$@")
}
sql() {
    as_postgres psql -p "$PORT" -v ON_ERROR_STOP=1 -qAtX "$@"
}

if [ "$(sql -c "SELECT 1 FROM pg_roles WHERE rolname = '$ROLE'")" != "1" ]; then
    log "creating role $ROLE"
    sql -c "CREATE ROLE $ROLE LOGIN PASSWORD '$PASSWORD'" >&2
else
    sql -c "ALTER ROLE $ROLE LOGIN PASSWORD '$PASSWORD'" >&2
fi
if [ "$(sql -c "SELECT 1 FROM pg_database WHERE datname = '$DATABASE'")" != "1" ]; then
    log "creating database $DATABASE"
    as_postgres createdb -p "$PORT" -O "$ROLE" "$DATABASE" >&2
fi

URL="postgresql://$ROLE:$PASSWORD@$HOST:$PORT/$DATABASE"
if ! PGPASSWORD="$PASSWORD" psql "$URL" -qAtX -c "SELECT 1" >/dev/null; then
    log "cannot log in as $ROLE over TCP at $HOST:$PORT (check pg_hba.conf)"
    exit 1
fi
echo "$URL"
