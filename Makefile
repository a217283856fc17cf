# Set-up and the two README commands. A fresh machine needs only python3 (3.10+; the pinned
# torch wheel needs 3.11 here): every target creates and fills .venv itself.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
PIP     = $(BIN)/python -m pip install --disable-pip-version-check -q -c requirements/constraints.txt

.PHONY: demo test lint install-dev clean gpu-check gpu-check-dry

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# torch + torchvision first, so no other package's requirement picks a different torch build.
$(VENV)/.torch: $(BIN)/python requirements/constraints.txt
	$(PIP) torch torchvision
	touch $@

$(VENV)/.base: $(VENV)/.torch pyproject.toml
	$(PIP) -e .
	touch $@

# imagecorruptions without its opencv-python requirement (opencv-python-headless provides cv2)
$(VENV)/.dev: $(VENV)/.torch pyproject.toml
	$(PIP) -e ".[dev,nuscenes,deploy]"
	$(PIP) --no-deps imagecorruptions
	touch $@ $(VENV)/.base

install-dev: $(VENV)/.dev

## The main job on the embedded default.
demo: $(VENV)/.base
	$(BIN)/bimapper demo --out runs/demo

## The whole test suite: lint + tests (pytest's "no tests collected" fails too), in TEST_WORKERS
## processes of one torch thread each (pytest-xdist; each test file stays in one process, so a file's
## fixtures are built once); TEST_WORKERS=0 runs them in this process.
TEST_WORKERS ?= 2
test: $(VENV)/.dev
	$(BIN)/ruff check src tests
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadfile

## The GPU path in one short run on one GPU (docs/PERFORMANCE.md); gpu-check-dry: every stage on the CPU.
gpu-check: $(VENV)/.dev
	$(BIN)/bimapper gpu-check --work runs/gpu-check --json runs/gpu-check/rows.json

gpu-check-dry: $(VENV)/.dev
	$(BIN)/bimapper gpu-check --dry-run --work runs/gpu-check-dry

clean:
	rm -rf $(VENV) runs .pytest_cache .hypothesis
