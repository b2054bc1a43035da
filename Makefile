# The two commands of the quick start: `make run` and `make test`.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

VENV_FLAGS ?=  # the Dockerfile's CUDA image: --system-site-packages (its own PyTorch)

.PHONY: install run test lint bench demo clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV_FLAGS) $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check -e '.[dev]'
	@touch $(STAMP)

# what `make run` and `make test` install first (the Dockerfile installs with it too)
install: $(STAMP)

# The server on the simulated robot (floor 3); it prints the URL to open, token included.
run: $(STAMP)
	$(BIN)/smil serve --robot sim --map floor3 --data data

demo: $(STAMP)
	$(BIN)/smil sim demo --map floor3 --out data/demo

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/pytest

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/smil bench

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
