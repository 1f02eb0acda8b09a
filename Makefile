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
	$(BIN)/python -m pip install --quiet -e '.[design,vessel,dds,test]'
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
	@mkdir -p $(OUT); : > $(OUT)/bench.log
	@for b in benchmarks/bench_*.py; do \
		echo "== $$b" | tee -a $(OUT)/bench.log; \
		$(BIN)/python $$b > $(OUT)/bench.part 2>&1; rc=$$?; \
		tee -a $(OUT)/bench.log < $(OUT)/bench.part; [ $$rc -eq 0 ] || exit $$rc; \
	done
	@echo "== summary: targets missed in this run"
	@grep 'MISSED$$' $(OUT)/bench.log || echo "none: every target MET"

clean:
	rm -rf $(OUT) .pytest_cache .ruff_cache
