"""The science packages are plain libraries: they never import the web layers."""

import ast
from pathlib import Path

SCIENCE_PACKAGES = ("domain", "belief", "policy", "learning", "sim")
FORBIDDEN_ROOTS = {"fastapi", "starlette", "sqlalchemy", "alembic", "uvicorn", "psycopg"}
WEB_MODULES = {"settings", "db", "models", "api", "cli", "client", "dialogs", "auth", "events"}
PACKAGE_ROOT = Path(__file__).resolve().parents[2] / "backend" / "ozmimic"


def _imported_modules(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
    return names


def test_science_packages_do_not_import_web_layers() -> None:
    offenders: list[str] = []
    for package in SCIENCE_PACKAGES:
        for path in (PACKAGE_ROOT / package).rglob("*.py"):
            for module in _imported_modules(path):
                parts = module.split(".")
                if parts[0] in FORBIDDEN_ROOTS or (
                    parts[0] == "ozmimic" and len(parts) > 1 and parts[1] in WEB_MODULES
                ):
                    offenders.append(f"{path.relative_to(PACKAGE_ROOT)} imports {module}")
    assert offenders == []
