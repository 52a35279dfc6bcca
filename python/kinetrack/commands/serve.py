"""`kinetrack serve`: the monitoring service on one node — devices upload through gateways,
every patient is analysed live, alerts reach clinicians (API: /api/v1, OpenAPI at
/api/v1/openapi.json, web app at /app/). Embedded default: SQLite (WAL) and raw chunk files in
--data DIR. Create the first admin with `kinetrack admin init --data DIR`."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from pathlib import Path

GIL_SWITCH_INTERVAL_S = 0.0005  # how long a thread may hold the interpreter lock while another waits


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "serve", help="run the monitoring service (API, ingest, live analysis, alerts)", description=__doc__
    )
    add_server_args(p)
    p.set_defaults(func=run)


def add_server_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--data", required=True, type=Path, metavar="DIR", help="data directory (database + raw chunks)")
    p.add_argument(
        "--host", default="127.0.0.1", help="listen address (default 127.0.0.1; use a reverse proxy in front)"
    )
    p.add_argument("--port", type=int, default=8765, help="listen port (default 8765; 0 = any free port)")
    p.add_argument("--database", default=None, metavar="URL", help="SQLAlchemy URL (default: SQLite in DIR)")
    p.add_argument("--tls-cert", type=Path, default=None, help="PEM certificate: serve HTTPS directly")
    p.add_argument("--tls-key", type=Path, default=None, help="PEM private key for --tls-cert")
    p.add_argument("--workers", type=int, default=2, help="analysis threads (default 2)")
    p.add_argument(
        "--escalate-after",
        type=float,
        default=120.0,
        metavar="S",
        help="escalate unacknowledged urgent alerts after S s",
    )
    p.add_argument(
        "--no-data-after", type=float, default=900.0, metavar="S", help="device-health alert after S s without data"
    )
    p.add_argument(
        "--link-loss-after",
        type=float,
        default=60.0,
        metavar="S",
        help="device-health alert when a chunk gap stays open S s",
    )
    p.add_argument(
        "--check-every", type=float, default=None, metavar="S", help="device-health/escalation check period (s)"
    )
    p.add_argument("--checkpoint-every", type=float, default=None, metavar="S", help="session checkpoint interval (s)")
    p.add_argument(
        "--rules",
        default=None,
        metavar="MODULE:FACTORY",
        help="user rules besides the shipped ones (a callable returning Rule objects)",
    )
    p.add_argument("--port-file", type=Path, default=None, help="write the bound port to this file once listening")
    p.add_argument("--log-level", default="warning", choices=("debug", "info", "warning", "error"))
    p.add_argument(
        "--role",
        default="all",
        choices=("all", "ingest", "worker", "api"),
        help="scale-out role (docs/deploy.md): all = one node (default); ingest / worker / api share "
        "--database postgresql://… and --nats",
    )
    p.add_argument("--nats", default=None, metavar="URL", help="NATS JetStream server of the scale-out roles")


def config_from(args):
    from ..serve.config import ServeConfig

    cfg = ServeConfig(
        data_dir=args.data,
        database_url=args.database,
        analysis_workers=args.workers,
        escalate_after_s=args.escalate_after,
        no_data_s=args.no_data_after,
    )
    cfg.rules = args.rules
    cfg.link_loss_after_s = args.link_loss_after
    if args.check_every is not None:
        cfg.health_check_s = args.check_every
    if args.checkpoint_every is not None:
        cfg.checkpoint_every_s = args.checkpoint_every
    return cfg


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from ..errors import KinetrackError
    from ..serve.app import create_app
    from ..serve.ingest_wire import MAX_FRAME_BYTES

    if (args.tls_cert is None) != (args.tls_key is None):
        raise KinetrackError("give both --tls-cert and --tls-key, or neither")
    for f in (args.tls_cert, args.tls_key):
        if f is not None and not f.is_file():
            raise KinetrackError(f"{f} does not exist")
    # A full disk or a file-size limit must fail a write (and answer 507), not kill the server.
    if hasattr(signal, "SIGXFSZ"):
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    # The event loop (every HTTP upload and WebSocket push) shares the interpreter lock with the
    # CPU-bound analysis threads; at Python's default 5-ms switch interval each of its many short
    # I/O steps waits up to that long for the lock (figures: docs/webapp.md, run L).
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    role = getattr(args, "role", "all")
    if role != "all" and not args.nats:
        raise KinetrackError(f"--role {role} needs --nats nats://host:port")
    if role == "worker":
        from ..serve.roles import run_worker_cli

        return run_worker_cli(args, config_from(args))
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    if role == "all":
        app = create_app(config_from(args))
    else:
        from ..serve.roles import role_app

        app = role_app(config_from(args), role, args.nats)
    config = uvicorn.Config(
        app,
        host=args.host,
        port=args.port,
        log_level=args.log_level,
        ssl_certfile=str(args.tls_cert) if args.tls_cert else None,
        ssl_keyfile=str(args.tls_key) if args.tls_key else None,
        proxy_headers=True,
        forwarded_allow_ips="127.0.0.1",
        ws_max_size=MAX_FRAME_BYTES,  # the gateway ingest's largest frame (web app messages are small)
        timeout_graceful_shutdown=5,
    )
    server = uvicorn.Server(config)
    if args.port_file is not None:
        _announce_port(server, args.port_file)
    server.run()
    return 0


def _announce_port(server, path: Path) -> None:
    """Write the bound port (useful with --port 0) once uvicorn listens."""
    import asyncio

    original = server.startup

    async def startup(sockets=None):
        await original(sockets=sockets)
        for s in server.servers:
            for sock in s.sockets:
                tmp = path.with_suffix(".tmp")
                tmp.write_text(str(sock.getsockname()[1]))
                tmp.replace(path)
                print(f"kinetrack serve: listening on {sock.getsockname()[0]}:{sock.getsockname()[1]}", file=sys.stderr)
                return

    server.startup = startup
    del asyncio
