# Two commands do everything on a fresh Debian 12 machine with Python 3.11:
#   make run    set up .venv if needed, run the boom-barrier demo scenario, print where the results are
#   make test   set up .venv if needed, run the test suite
#   make fast   the in-process tests only (no DDS, no closed-loop runs, nothing marked slow): under 3 minutes, for the edit-test loop
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SCENARIO ?= barrier_S0
OUT ?= results/$(SCENARIO)
PYTEST_ARGS ?=

# DDS stays on this host; a domain of our own keeps runs apart from other ROS 2 users.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= 42
export MPLBACKEND ?= Agg

.PHONY: run test fast bench venv clean

run: $(STAMP)
	$(VENV)/bin/robust-control run $(SCENARIO) --out $(OUT)

test: $(STAMP)
	$(PY) -m pytest $(PYTEST_ARGS)

fast: $(STAMP)
	$(PY) -m pytest -m "not slow" --ignore=test/integration $(PYTEST_ARGS)

bench: $(STAMP)
	$(VENV)/bin/robust-control bench

venv: $(STAMP)

$(STAMP): requirements.txt constraints.txt setup.py setup.cfg
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || { \
	  echo "python3 -m venv failed; on Debian install it with: apt-get install -y python3-venv"; \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get update -qq && apt-get install -y -qq python3-venv && $(PYTHON) -m venv $(VENV); \
	  else exit 1; fi; }
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt -c constraints.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@# setup.cfg sends scripts to lib/robust_control_ros (where `ros2 run` looks); put them on the venv's PATH too
	@for exe in $(VENV)/lib/robust_control_ros/*; do ln -sf "../lib/robust_control_ros/$$(basename $$exe)" $(VENV)/bin/; done
	@# fill numba's disk cache now, so the first run or test does not compile the kernels (never fails the install)
	@$(PY) -m robust_control_ros.ros.startup_bench --warm 2>/dev/null || echo "numba kernels not cached now; they compile on first use"
	@touch $(STAMP)

clean:
	rm -rf $(VENV) build install log results *.egg-info
