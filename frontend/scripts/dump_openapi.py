"""Print the service's OpenAPI schema as the console's client is generated from it.

The demo router is included here if the app factory does not mount it yet, so the
snapshot (frontend/openapi.json) is the same either way. Used by `npm run gen:api` and by
tests/unit/test_frontend_client.py (the staleness check).
"""

from __future__ import annotations

import json
from typing import Any


def console_openapi() -> dict[str, Any]:
    from ozmimic.app import create_app
    from ozmimic.demo import router as demo_router

    app = create_app()
    paths = {getattr(r, "path", "") for r in app.routes}
    if "/api/v1/demo/visitors" not in paths:
        app.include_router(demo_router)
        app.openapi_schema = None
    return app.openapi()


if __name__ == "__main__":
    print(json.dumps(console_openapi(), indent=1, sort_keys=True))
