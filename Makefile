# reflexc: `make demo` runs the rover end to end, `make test` runs lint, types and tests.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install browser demo test lint bench bench-slow results clean

$(STAMP): pyproject.toml
	@command -v dot >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
		(apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq graphviz >/dev/null) || \
		echo "note: Graphviz 'dot' not installed; reflexc will write .dot files and skip SVG"; }
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	@touch $(STAMP)

install: $(STAMP)

# The browser test of review.html drives headless Chromium; installed when missing and root.
browser:
	@command -v chromium >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
		(apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) || \
		echo "note: chromium not installed; tests/test_review_browser.py will be skipped"; }

demo: $(STAMP)
	$(VENV)/bin/reflexc demo specs/rover.rfx --transitions 3000 --seed 1 -o build/rover

test: $(STAMP) browser
	$(VENV)/bin/ruff check reflexc tests
	$(VENV)/bin/ruff format --check reflexc tests
	$(VENV)/bin/mypy reflexc
	$(VENV)/bin/pytest -q

results: $(STAMP)
	$(PY) docs/results.py

# Every speed figure with its anchor, in one process, one table (docs/data/bench.json).
bench: $(STAMP)
	$(PY) bench/all.py

# The simulator sweeps kept out of the default test run.
bench-slow: $(STAMP)
	$(VENV)/bin/pytest -q -m slow

clean:
	rm -rf build runs $(VENV)
