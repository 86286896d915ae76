# Two commands on a fresh clone: `make demo` and `make test` (see README).
PYTHON ?= python3
UV := $(shell command -v uv 2>/dev/null || echo "$(PYTHON) -m uv")

.PHONY: setup demo test lint bench fuzz

setup:
	@$(UV) --version >/dev/null 2>&1 || $(PYTHON) -m pip install --quiet uv
	@# --compile-bytecode: precompiled packages start processes seconds faster where Python
	@# cannot write .pyc files itself (PYTHONDONTWRITEBYTECODE, read-only installs)
	@$(UV) sync --locked --quiet --compile-bytecode

demo: setup
	$(UV) run --locked fourarm demo

test: setup
	$(UV) run --locked pytest

lint: setup
	$(UV) run --locked ruff check .

bench: setup
	$(UV) run --locked fourarm bench

# the full property tests: 10,000 observations per strategy (make test runs 800)
fuzz: setup
	FOURARM_FUZZ_EXAMPLES=500 $(UV) run --locked pytest tests/test_safety_fuzz.py tests/test_bad_input.py -k "fuzz or envelope"
