# kinetrack scale-out on one machine (honcho start / foreman start); docs/deploy.md explains it.
# Needs: a PostgreSQL database in $KT_DATABASE (postgresql://user@host/db), nats-server on PATH,
# $KT_DATA a writable directory. Every process listens on 127.0.0.1; put a reverse proxy in front.
nats: nats-server -js -a 127.0.0.1 -p 4222 -sd ${KT_DATA}/nats
ingest: kinetrack serve --role ingest --data ${KT_DATA}/ingest --database ${KT_DATABASE} --nats nats://127.0.0.1:4222 --port 8765
worker1: kinetrack serve --role worker --data ${KT_DATA}/worker1 --database ${KT_DATABASE} --nats nats://127.0.0.1:4222 --port 9101 --workers 1
worker2: kinetrack serve --role worker --data ${KT_DATA}/worker2 --database ${KT_DATABASE} --nats nats://127.0.0.1:4222 --port 9102 --workers 1
api: kinetrack serve --role api --data ${KT_DATA}/api --database ${KT_DATABASE} --nats nats://127.0.0.1:4222 --port 8766
