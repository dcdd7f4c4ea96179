"""Every ``import`` of the ozmimic package, read with `ast` (nothing is imported).

Shared by test_import_cycles.py and test_layering.py. Module-level and function-level
imports count alike, absolute and relative, and so do imports under ``if TYPE_CHECKING``:
an import hidden in a function or a type-checking block is still a dependency.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from functools import cache
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parents[2] / "backend" / "ozmimic"
# The top-level package itself (``from ozmimic import __version__``).
ROOT = "ozmimic"


@dataclass(frozen=True)
class Import:
    path: Path  # the importing file
    line: int
    module: str  # absolute dotted name, e.g. "ozmimic.dialogs.codec" or "numpy"

    @property
    def source(self) -> str:
        """The first-level piece of ozmimic the importing file belongs to."""
        return first_level(module_of(self.path))

    @property
    def target(self) -> str | None:
        """The first-level piece of ozmimic imported, or None for another distribution."""
        parts = self.module.split(".")
        if parts[0] != ROOT:
            return None
        return first_level(self.module)

    @property
    def top(self) -> str:
        """The distribution's top-level name: "ozmimic", "fastapi", "numpy", …"""
        return self.module.split(".")[0]

    def __str__(self) -> str:
        return f"{self.path.relative_to(PACKAGE_ROOT.parent)}:{self.line} imports {self.module}"


def module_of(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE_ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def first_level(module: str) -> str:
    """``ozmimic.dialogs.codec`` → ``dialogs``; ``ozmimic.settings`` → ``settings``;
    ``ozmimic`` → ``ozmimic`` (the package's own ``__init__``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ROOT


def _is_module(dotted: str) -> bool:
    relative = Path(*dotted.split(".")[1:]) if "." in dotted else Path()
    base = PACKAGE_ROOT / relative
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def imports_of(path: Path, text: str | None = None) -> list[Import]:
    """The imports of one file of the package (`text`: its source, if not read from disk)."""
    tree = ast.parse(path.read_text() if text is None else text, filename=str(path))
    module = module_of(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[Import] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend(Import(path, node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                name = ".".join([*base, *([node.module] if node.module else [])])
            else:
                name = node.module or ""
            # `from ozmimic import dialogs` / `from ozmimic.cli import db`: the submodule.
            modules: list[str] = []
            for alias in node.names:
                candidate = f"{name}.{alias.name}"
                module = candidate if name.split(".")[0] == ROOT and _is_module(candidate) else name
                if module not in modules:
                    modules.append(module)
            found.extend(Import(path, node.lineno, module) for module in modules)
    return found


@cache
def all_imports() -> tuple[Import, ...]:
    return tuple(found for path in sorted(PACKAGE_ROOT.rglob("*.py")) for found in imports_of(path))


def first_levels() -> list[str]:
    """Every first-level package and module of ozmimic (``dialogs``, ``settings``, …)."""
    names = {
        p.name for p in PACKAGE_ROOT.iterdir() if p.is_dir() and (p / "__init__.py").is_file()
    } | {p.stem for p in PACKAGE_ROOT.glob("*.py") if p.stem != "__init__"}
    return sorted(names)
