# spacetime: make demo (set up + solve the demo scene), make test (set up + run the tests), make bench
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint clean

# constraints.txt pins every transitive dependency too (regenerate: pip freeze --exclude-editable)
$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q pip==25.3
	$(BIN)/python -m pip install -q -c constraints.txt -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/spacetime solve luxo-jump -o out/luxo-jump
	$(BIN)/spacetime check out/luxo-jump
	@echo "results in out/luxo-jump/ (summary.json, motion.npz, model.xml, task.toml); the viewer comes with issue 5"

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks examples

clean:
	rm -rf $(VENV) out
