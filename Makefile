# The two set-up commands of the README: `make run` (the main job) and `make test`.
# Each creates .venv when missing. OPENBLAS_NUM_THREADS=1: small matrices on 2 cores.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
export OPENBLAS_NUM_THREADS := 1
OUT ?= out

.PHONY: run test lint bench cross-toolchain clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,hardware]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/gnc verify four-corner --vessel voyager --observer ekf --plots $(OUT)/four_corner \
		--out $(OUT)/four_corner_log.npz

cross-toolchain:
	@bash scripts/ensure_cross_toolchain.sh || echo 'cross toolchain incomplete: the aarch64 parity tests will fail (see above)'

lint: $(STAMP)
	$(BIN)/ruff check .

test: $(STAMP) cross-toolchain lint
	$(BIN)/python -m pytest

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(OUT) .pytest_cache .ruff_cache
