"""Print the service's OpenAPI schema as the console's client is generated from it.

Used by `npm run gen:api` and by tests/unit/test_frontend_client.py (the staleness
check), so the snapshot (frontend/openapi.json) is exactly what the app serves.
"""

from __future__ import annotations

import json
from typing import Any


def console_openapi() -> dict[str, Any]:
    from ozmimic.app import create_app

    schema: dict[str, Any] = create_app().openapi()
    return schema


if __name__ == "__main__":
    print(json.dumps(console_openapi(), indent=1, sort_keys=True))
