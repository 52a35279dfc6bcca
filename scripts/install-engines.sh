#!/bin/sh
# Installs the engines the scale-out tests start for themselves (tests/engines.py): PostgreSQL
# (initdb/pg_ctl, run there as an unprivileged user) and nats-server with JetStream.
# Debian/Ubuntu only (apt-get). As root it installs what is missing; otherwise it prints what is
# missing and exits 1 (the tests that need it then skip, naming it). Idempotent.
set -eu

need=""
ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || command -v initdb >/dev/null 2>&1 || need="$need postgresql"
command -v nats-server >/dev/null 2>&1 || [ -x /usr/sbin/nats-server ] || need="$need nats-server"
if [ -z "$need" ]; then
    echo "engines already installed: $(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | tail -n1); $(nats-server --version 2>/dev/null || /usr/sbin/nats-server --version)"
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1 || [ "$(id -u)" -ne 0 ]; then
    echo "install-engines: missing:$need (install as root with apt-get install$need)" >&2
    exit 1
fi
start=$(date +%s)
apt-get update -q
DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $need
# The Debian packages start their own system services where systemd runs; the tests start
# their own servers on free ports, so these are not needed.
echo "engines installed in $(($(date +%s) - start)) s:$need"
