# Two commands on a fresh machine: `make run` and `make test`.
# Everything is installed into the project folder: .tools (uv), .venv (Python),
# frontend/node_modules and frontend/dist (the console bundle).

PYTHON ?= python3
UV_VERSION := 0.13.8
UV := .tools/bin/uv
VENV := .venv
HOST ?= 127.0.0.1
PORT ?= 8000
FRONTEND_SOURCES := $(shell find frontend/src frontend/index.html frontend/package.json frontend/package-lock.json frontend/vite.config.ts frontend/tsconfig.json -type f 2>/dev/null)

.PHONY: run test test-unit setup python frontend browser lint typecheck bench clean help

help:
	@echo "make run    install everything and serve http://$(HOST):$(PORT) (SQLite)"
	@echo "make test   install everything and run every test (TEST_WORKERS=3 in parallel)"
	@echo "make test-unit  the quick loop: unit tests not marked slow (under a minute)"
	@echo "make lint   ruff + mypy + tsc"
	@echo "make bench  run the benchmarks in bench/"

$(UV):
	$(PYTHON) -m venv .tools
	.tools/bin/pip install -q --disable-pip-version-check uv==$(UV_VERSION)

# Bytecode is compiled once, here: with PYTHONDONTWRITEBYTECODE set (as on our CI machines)
# every process would otherwise compile scikit-learn, SciPy, pandas and FastAPI from source
# each time it starts (about 9 of a server's 13 seconds to ready, for every test server).
$(VENV)/.synced: pyproject.toml uv.lock Makefile | $(UV)
	UV_PYTHON_DOWNLOADS=never $(UV) sync --frozen --compile-bytecode --python $(PYTHON)
	@touch $@

python: $(VENV)/.synced
	@$(VENV)/bin/python -m compileall -q -j 0 backend tests bench > /dev/null

frontend/dist/index.html: $(FRONTEND_SOURCES)
	@if [ -f frontend/package.json ]; then \
		cd frontend && npm ci --no-audit --no-fund --loglevel=error && npm run build; \
	else mkdir -p frontend/dist && echo '<!doctype html><title>ozmimic</title>' > $@; fi

frontend: frontend/dist/index.html

browser:
	@bash scripts/ensure-chromium.sh

setup: python frontend

run: setup
	$(VENV)/bin/ozmimic serve --host $(HOST) --port $(PORT)

# Three workers on two cores: much of a test's time is waiting (servers starting, deadlines,
# long-polls). A file stays on one worker (its module fixtures are made once).
TEST_WORKERS ?= 3

test: setup browser
	$(VENV)/bin/pytest -n $(TEST_WORKERS) --dist loadfile $(PYTEST_ARGS)

# The quick loop: no server, no browser, no PostgreSQL, nothing marked slow.
test-unit: python
	$(VENV)/bin/pytest tests/unit -m "not slow" -q

lint: python
	$(VENV)/bin/ruff check backend tests bench
	$(VENV)/bin/mypy
	@if [ -f frontend/package.json ]; then cd frontend && npx tsc --noEmit; fi

bench: setup
	@for b in bench/*.py; do echo "== $$b"; $(VENV)/bin/python $$b || exit 1; done

clean:
	rm -rf .venv .tools frontend/node_modules frontend/dist var
