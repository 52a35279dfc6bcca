"""The API's routers, one file per area; `deps` holds authentication and access checks."""
