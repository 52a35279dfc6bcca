#!/bin/sh
# Installs the engines the scale-out tests start for themselves (tests/engines.py): PostgreSQL
# (initdb/pg_ctl, run there as an unprivileged user) and nats-server with JetStream.
# Debian/Ubuntu only (apt-get): as root or through sudo it installs what is missing; otherwise
# it prints what is missing and exits 1 (the tests that need it then skip, naming it). Idempotent.
set -eu

need=""
ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || command -v initdb >/dev/null 2>&1 || need="$need postgresql"
command -v nats-server >/dev/null 2>&1 || [ -x /usr/sbin/nats-server ] || need="$need nats-server"
if [ -z "$need" ]; then
    echo "engines already installed: $(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | tail -n1); $(nats-server --version 2>/dev/null || /usr/sbin/nats-server --version)"
    exit 0
fi
. "$(dirname "$0")/apt-install.sh"
# The Debian packages start their own system services where systemd runs; the tests start
# their own servers on free ports, so these are not needed.
apt_install install-engines $need
