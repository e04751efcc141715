# spacetime: make demo (set up + solve the demo scene), make test (set up + run the tests), make bench
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

BUNDLE := src/spacetime/viz/_viewer.js

.PHONY: demo test bench lint clean viewer browser

# constraints.txt pins every transitive dependency too (regenerate: pip freeze --exclude-editable)
$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q pip==25.3
	$(BIN)/python -m pip install -q -c constraints.txt -e ".[test]"
	touch $(STAMP)

# the viewer's script: three.js (pinned in viewer/package-lock.json) bundled by esbuild
$(BUNDLE): viewer/src/main.js viewer/src/editor.js viewer/package.json viewer/package-lock.json
	cd viewer && npm ci --no-audit --no-fund --loglevel=error && npm run --silent build

viewer: $(BUNDLE)

# the browser tests drive Debian's chromium, headless
browser:
	@command -v chromium >/dev/null || { S=$$([ "$$(id -u)" = 0 ] || echo sudo); \
	  $$S apt-get update -qq && $$S env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; }

demo: $(STAMP) $(BUNDLE)
	$(BIN)/spacetime solve luxo-jump -o out/luxo-jump
	$(BIN)/spacetime check out/luxo-jump
	@echo "open out/luxo-jump/viewer.html in a browser (or: $(BIN)/spacetime view out/luxo-jump)"

test: $(STAMP) $(BUNDLE) browser
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/lint-imports
	$(BIN)/python -m pytest

bench: $(STAMP) $(BUNDLE)
	$(BIN)/python benchmarks/run.py

# the layers run one way (pyproject.toml's [tool.importlinter]; docs/design.md)
lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/lint-imports
	$(BIN)/ruff format --check src tests benchmarks examples

clean:
	rm -rf $(VENV) out viewer/node_modules $(BUNDLE)
