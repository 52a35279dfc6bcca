"""The ASGI application: FastAPI with the v1 routers under /api/v1, problem+json errors, the
service started and stopped by the lifespan, and the clinician web app mounted when present."""

from __future__ import annotations

from contextlib import asynccontextmanager

from fastapi import FastAPI

from .. import __version__
from . import problems
from .config import ServeConfig
from .routes import alerts, ingest, ingest_ws, patients, users, ws
from .service import Service

PREFIX = "/api/v1"


def create_app(config: ServeConfig, service: Service | None = None) -> FastAPI:
    svc = service or Service(config)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        await svc.start()
        try:
            yield
        finally:
            await svc.stop()

    app = FastAPI(
        title="kinetrack monitoring service",
        version=__version__,
        openapi_url=f"{PREFIX}/openapi.json",
        docs_url=f"{PREFIX}/docs",
        redoc_url=None,
        lifespan=lifespan,
        responses={s: problems.problem_schema() for s in (400, 401, 403, 404, 409, 413, 422, 429, 507)},
    )
    app.state.svc = svc
    problems.install(app)

    @app.get(f"{PREFIX}/health", tags=["health"])
    def health() -> dict:
        return {"status": "ok", "version": __version__}

    # ingest first: its /devices/self must win over /devices/{did}
    for r in (users.router, ingest.router, ingest_ws.router, patients.router, alerts.router, ws.router):
        app.include_router(r, prefix=PREFIX)
    from . import fhir_api  # read-only FHIR R4 export (/api/v1/fhir/...)

    app.include_router(fhir_api.router, prefix=PREFIX)
    try:
        from . import web
    except ImportError:
        web = None
    if web is not None and hasattr(web, "mount"):
        web.mount(app)
    return app
