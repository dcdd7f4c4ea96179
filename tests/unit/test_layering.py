"""Which ozmimic package may import which: an allow-list, one entry per first-level piece.

The science packages (domain, belief, policy, learning, sim) are plain libraries: they
import each other only downwards (domain ← belief ← policy ← learning ← sim), never a web
layer, and never FastAPI, SQLAlchemy, Alembic, uvicorn or psycopg. The web areas import
the science, the foundation (errors, settings, db, orm) and the areas below them; `app`
and `cli` assemble the process and may import anything. Every import counts: module or
function level, absolute or relative (see import_graph.py).

A new first-level package needs an entry here; an import the list does not allow is
either a design change (change the list, and say why in the commit) or a mistake.
"""

from __future__ import annotations

from tests.unit.import_graph import ROOT, all_imports, first_levels

SCIENCE = ("domain", "belief", "policy", "learning", "sim")
FORBIDDEN_IN_SCIENCE = {"fastapi", "starlette", "sqlalchemy", "alembic", "uvicorn", "psycopg"}
ANYTHING = None  # the assembling layers

FOUNDATION = {"errors", "settings", "db", "orm"}
ALL_SCIENCE = set(SCIENCE)

ALLOWED: dict[str, set[str] | None] = {
    # science, bottom to top
    "domain": set(),
    "belief": {"domain"},
    "policy": {"domain", "belief"},
    "learning": {"domain", "belief", "policy"},
    "sim": {"domain", "belief", "policy", "learning"},
    # foundation
    "errors": set(),
    "settings": set(),
    "db": {"settings", "errors"},
    "orm": {"db"},
    # the live-event bus (publish/subscribe, long-poll waiters, PostgreSQL relay)
    "bus": {"db", "settings"},
    # web areas, roughly bottom to top
    "auth": FOUNDATION | {"bus"},
    "registry": FOUNDATION | ALL_SCIENCE | {"auth", "bus"},
    "ops": FOUNDATION | ALL_SCIENCE | {"auth", "registry"},
    "dialogs": FOUNDATION | ALL_SCIENCE | {"auth", "bus", "registry"},
    "retraining": FOUNDATION | ALL_SCIENCE | {"auth", "registry", "dialogs", "ops"},
    "review": FOUNDATION | ALL_SCIENCE | {"auth", "bus", "registry", "dialogs", "retraining"},
    "events": FOUNDATION | {"auth", "bus", "dialogs"},
    "demo": FOUNDATION | ALL_SCIENCE | {"auth", "bus", "registry", "dialogs"},
    "domain_api": FOUNDATION | ALL_SCIENCE | {"auth"},
    # the robots' HTTP client: the wire schemas and the observation codec only
    "client": {"dialogs", "errors"},
    # the process: the application factory, the runtime, background services; the CLI
    "app": ANYTHING,
    "cli": ANYTHING,
    "__main__": {"cli"},
    ROOT: set(),
}


def test_every_first_level_package_has_an_entry() -> None:
    missing = sorted(set(first_levels()) - set(ALLOWED))
    assert missing == [], f"add these to ALLOWED in {__file__}: {missing}"


def test_every_import_is_allowed() -> None:
    offenders: list[str] = []
    for found in all_imports():
        target = found.target
        if target is None or target == found.source or target == ROOT:
            continue
        allowed = ALLOWED.get(found.source, set())
        if allowed is not ANYTHING and target not in allowed:
            offenders.append(f"{found}  ({found.source} may not import {target})")
    assert offenders == [], "imports the layering does not allow:\n" + "\n".join(offenders)


def test_science_packages_import_no_web_framework() -> None:
    offenders = [
        str(found)
        for found in all_imports()
        if found.source in SCIENCE and found.top in FORBIDDEN_IN_SCIENCE
    ]
    assert offenders == [], "science packages importing web frameworks:\n" + "\n".join(offenders)


def test_the_allow_list_admits_no_cycle() -> None:
    """Whatever is imported within the list, no two packages can come to need each other."""
    assert all(
        allowed is not ANYTHING and not allowed & {"app", "cli"}
        for name, allowed in ALLOWED.items()
        if name not in ("app", "cli", "__main__")
    ), "only __main__ may import the assembling layers"
    done: set[str] = set()

    def visit(name: str, path: tuple[str, ...]) -> None:
        assert name not in path, f"the allow-list admits the cycle {' → '.join((*path, name))}"
        if name in done:
            return
        for target in sorted(ALLOWED[name] or ()):
            visit(target, (*path, name))
        done.add(name)

    for name, allowed in ALLOWED.items():
        if allowed is not ANYTHING:
            visit(name, ())
