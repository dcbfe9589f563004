# rig_sim: the two commands.
#   make run   set up if needed, then a live 4-poster session + offline analysis
#   make test  set up if needed, then the whole test suite
SHELL := /bin/bash
.PHONY: setup run test test-fast lint bench soak clean

setup:
	@tools/setup.sh

run: setup
	@source tools/env.sh && tools/run.sh $(ARGS)

# the unit tests (tests/unit) and the live DDS tests (tests/live) in one run, spread over $(TEST_WORKERS) workers
# (longest first: tests/conftest.py orders them; a worker that runs out takes half of what the other has left);
# every live test claims a private ROS domain (tests/conftest.py), so they may run side by side
TEST_WORKERS ?= 2
test: setup
	@source tools/env.sh && python -m pytest -q -n $(TEST_WORKERS) --dist worksteal $(PYTEST_ARGS)

# a developer's quick loop: the unit tests only, no DDS (CI runs them all)
test-fast: setup
	@source tools/env.sh && python -m pytest -q -n $(TEST_WORKERS) --dist worksteal tests/unit $(PYTEST_ARGS)

lint: setup
	@source tools/env.sh && ruff check . && lint-imports

# every benchmark but the 30-minute soak (make soak)
bench: setup
	@source tools/env.sh && for b in bench/bench_*.py; do [ "$$b" = bench/bench_soak.py ] || python $$b; done

soak: setup
	@source tools/env.sh && python bench/bench_soak.py $(ARGS)

clean:
	rm -rf build install log .venv
