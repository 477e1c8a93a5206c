# rolling-contacts: two commands set everything up on a fresh machine.
#   make demo   creates .venv, installs, runs the paper's scenario end to end
#   make test   creates .venv, installs with the dev extra (and Debian's chromium for the
#               browser tests, when missing), runs the whole suite
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-dev

.PHONY: demo test install browser bench openapi serve lint mutate clean contract

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/python -m examples.demo

# The browser tests (offline /docs, the /viewer page) drive Debian's headless chromium.
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	    echo "installing Debian's chromium for the browser tests (needs root)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; }

# Two xdist workers, and beside them, in a pytest process of their own, the modules that
# mostly wait on a real server's timers (tests/run_suite.py says which and why).
test: $(STAMP) browser
	$(BIN)/python tests/run_suite.py

bench: $(STAMP)
	$(BIN)/python -m bench.bare_plan
	$(BIN)/python -m bench.bench_cold_start
	$(BIN)/python -m bench.bench_planner
	$(BIN)/python -m bench.bench_backends
	$(BIN)/python -m bench.bench_scaling
	$(BIN)/python -m bench.bench_simulate
	$(BIN)/python -m bench.bench_service
	$(BIN)/python -m bench.bench_encoding
	$(BIN)/python -m bench.bench_agreement --seed 1
	$(BIN)/python -m bench.bench_cvxpy_thin
	$(BIN)/python -m bench.bench_clearance
	$(BIN)/python -m bench.bench_branch
	$(BIN)/python -m bench.bench_contact_general
	$(BIN)/python -m bench.bench_animate
	$(BIN)/python -m bench.bench_cli_error

openapi: $(STAMP)
	$(BIN)/python -m service.openapi_dump openapi/openapi.json

# The API contract in full: schemathesis, every check, seeds 1-3, 200 examples per operation.
contract: $(STAMP)
	CONTRACT_EXAMPLES=200 $(BIN)/python -m pytest -q -p no:randomly tests/service/test_service_contract.py

serve: $(STAMP)
	$(BIN)/rolling-contacts serve

lint: $(STAMP)
	$(BIN)/ruff check planner service controller tests bench examples
	$(BIN)/mypy

# Mutation testing of the planner's physics modules ([tool.mutmut] in pyproject.toml):
# CPU-heavy (about half an hour on 2 cores), never part of `make test`.
mutate: $(STAMP)
	$(BIN)/mutmut run --max-children 2
	$(BIN)/python -m bench.mutation_report

# The controller's physics modules ([tool.mutmut.controller], bench/mutate_controller.py):
# a fresh run, one child, then the kill rates before/after the new tests and the survivors.
.PHONY: mutate-controller
mutate-controller: $(STAMP)
	$(BIN)/python -m bench.mutate_controller run --max-children $(or $(MUTATE_CHILDREN),1)

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis out mutants
