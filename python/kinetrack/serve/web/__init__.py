"""The clinician web app of `kinetrack serve`: static pages that read the JSON API.

The pages are plain HTML files with ES-module scripts in `static/`; they fetch the versioned
REST API and open its WebSockets on the same origin, so the server renders no patient data
into HTML at all (the scripts insert every value as text, never as markup). Third-party
JavaScript (three.js, uPlot, qrcode-generator) is vendored with its licence under
`static/vendor/` and ships in the wheel, so `pip install kinetrack` alone gives a working app
and nothing is fetched from a CDN at run time.

`mount(app)` adds the pages, the static files and the few API endpoints the pages need beyond
the core API (`serve/web_api.py`: today's sparkline figures, trends with the baseline band) to
the FastAPI application:
`/` redirects to `/app/`, `/app/` is the patient list, `/app/login`, `/app/patients/{id}`,
`/app/alerts`, `/app/admin`, and `/app/static/...` the assets. Every page answers with a
strict Content-Security-Policy (scripts, styles, connections and images from this origin only).
"""

from __future__ import annotations

from pathlib import Path

from starlette.responses import FileResponse, RedirectResponse
from starlette.staticfiles import StaticFiles

STATIC_DIR = Path(__file__).resolve().parent / "static"
APP_PREFIX = "/app"
API_PREFIX = "/api/v1"

# URL path under APP_PREFIX -> page file in STATIC_DIR. The patient page takes the id from the URL.
PAGES: dict[str, str] = {
    "/": "patients.html",
    "/login": "login.html",
    "/patients/{patient_id}": "patient.html",
    "/alerts": "alerts.html",
    "/admin": "admin.html",
}

SECURITY_HEADERS: dict[str, str] = {
    "Content-Security-Policy": (
        "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
        "connect-src 'self'; object-src 'none'; base-uri 'none'; frame-ancestors 'none'; form-action 'self'"
    ),
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "same-origin",
    "Cache-Control": "no-store",
}


def _page(filename: str):
    path = STATIC_DIR / filename

    async def endpoint(request) -> FileResponse:  # noqa: ARG001 - Starlette passes the request
        return FileResponse(path, media_type="text/html; charset=utf-8", headers=SECURITY_HEADERS)

    endpoint.__name__ = f"webapp_{filename.removesuffix('.html')}"
    return endpoint


async def _to_app(request) -> RedirectResponse:  # noqa: ARG001
    return RedirectResponse(APP_PREFIX + "/", status_code=307)


def mount(app) -> None:
    """Add the web app's pages and static assets to a Starlette/FastAPI `app` (same origin as the API)."""
    missing = [name for name in set(PAGES.values()) if not (STATIC_DIR / name).is_file()]
    if missing:
        raise FileNotFoundError(f"web app pages missing from the package: {sorted(missing)} in {STATIC_DIR}")
    from ..web_api import router

    app.include_router(router, prefix=API_PREFIX)
    app.mount(APP_PREFIX + "/static", StaticFiles(directory=STATIC_DIR), name="webapp-static")
    for route, filename in PAGES.items():
        app.add_route(APP_PREFIX + route, _page(filename), methods=["GET"], include_in_schema=False)
    app.add_route(APP_PREFIX, _to_app, methods=["GET"], include_in_schema=False)
    app.add_route("/", _to_app, methods=["GET"], include_in_schema=False)
