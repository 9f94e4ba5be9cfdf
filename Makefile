# auv-mpc: the two commands a user needs are `make mission` and `make test` (see README.md).
# Each step redoes its work only when its inputs changed, so a warm run costs seconds.
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
RUN := scripts/ros_env.sh
# colcon itself needs no ROS prefixes; without this it warns that the venv has no local_setup.
COLCON := env AMENT_PREFIX_PATH= colcon
PACKAGES := src auv_msgs_py auv_sim auv_planner auv_tracker
# tf2_msgs/TFMessage (/tf) from its definition: built only when no tf2_msgs is installed (the PyPI wheels
# lack it); a ROS install on AMENT_PREFIX_PATH (other than this workspace's install/) uses its own.
INTERFACES := interfaces/tf2_msgs
TF2_MSGS_INSTALLED := $(firstword $(foreach p,$(subst :, ,$(AMENT_PREFIX_PATH)),$(if $(filter \
	$(CURDIR)/install%,$(p)),,$(wildcard $(p)/share/tf2_msgs/package.xml))))
COLCON_SKIP := $(if $(TF2_MSGS_INSTALLED),--packages-skip tf2_msgs)
CMAKE_PACKAGES := $(if $(TF2_MSGS_INSTALLED),0,1)
VENV_STAMP := $(VENV)/.requirements.stamp
BUILD_STAMP := install/.build.stamp
# With --symlink-install the Python sources are used in place; only the manifests, entry
# points and resource markers need a rebuild.
BUILD_INPUTS := $(wildcard $(addsuffix /package.xml,$(PACKAGES)) $(addsuffix /setup.py,$(PACKAGES)) \
	$(addsuffix /setup.cfg,$(PACKAGES)) $(addsuffix /resource/*,$(PACKAGES)) \
	$(addsuffix /package.xml,$(INTERFACES)) $(addsuffix /CMakeLists.txt,$(INTERFACES)) \
	$(addsuffix /msg/*.msg,$(INTERFACES))) colcon_defaults.yaml colcon.meta

MISSION_ARGS ?=
PYTEST_ARGS ?=
# pytest-xdist workers (0: serial). The modules that run real-time or SCHED_FIFO missions, kill against
# deadlines or time solver budgets run one after another on one worker, as in a serial run; every other
# module runs beside them (test/conftest.py, --dist loadgroup). Serial, the suite took 14-15 min on a
# slow day, over the budget.
PYTEST_WORKERS ?= 2

.PHONY: help setup build mission test lint pytest reproduce bench soak replay clean

help:
	@echo "make mission   run the integrated mission (sim + planner + tracker + recorder) -> out/mission"
	@echo "make test      lint and run the whole test suite"
	@echo "make reproduce paper tables (Section 5.1 / 5.2); make bench  speed benchmarks"
	@echo "make soak      500 random scenes, twice (out/soak: rows + plots); make replay  HTML replay of BAG"

$(VENV_STAMP): requirements/requirements.txt requirements/cluster.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements/requirements.txt
	@touch $@

setup: $(VENV_STAMP)

$(BUILD_STAMP): $(VENV_STAMP) $(BUILD_INPUTS)
	@# A malformed package.xml makes colcon fall back to plain Python silently: refuse that.
	@n=$$($(RUN) $(COLCON) list | grep -c "(ros.ament_python)"); [ "$$n" -eq 5 ] || \
	  { $(RUN) $(COLCON) list; echo "expected 5 ros.ament_python packages, colcon sees $$n"; exit 1; }
	@n=$$($(RUN) $(COLCON) list $(COLCON_SKIP) | grep -c "(ros.ament_cmake)" || true); \
	  [ "$$n" -eq $(CMAKE_PACKAGES) ] || { $(RUN) $(COLCON) list; echo "expected $(CMAKE_PACKAGES) \
	  ros.ament_cmake package (tf2_msgs) to build, colcon sees $$n"; exit 1; }
	@# The build keeps AMENT_PREFIX_PATH (the venv): CMake's ament index finds the wheels' typesupports
	@# there; colcon's one warning about the venv (no local_setup.*, it is not a colcon prefix) is dropped.
	$(RUN) colcon build $(COLCON_SKIP) --event-handlers console_cohesion- summary+ > log-build.txt \
	  2> >(grep -v "AMENT_PREFIX_PATH doesn't contain any 'local_setup" >&2) || { cat log-build.txt; exit 1; }
	@rm -f log-build.txt
	@touch $@

# The solvers' compiled C code (auv_core.casadi_runtime's cache), built here rather than by the first
# mission: scripts/precompile.py builds the planner and tracker every shipped scene and profile gives,
# which fills the cache with the keys the nodes look up. Redone when the core, a scene or a profile
# changes (a changed problem has a new key; the old files stay valid for their own).
CACHE_STAMP := .cache/auv_core/.precompiled.stamp
$(CACHE_STAMP): $(BUILD_STAMP) $(wildcard src/auv_core/*.py src/auv_core/scenes/* src/auv_core/profiles/*)
	@mkdir -p $(dir $@)
	$(RUN) $(PY) scripts/precompile.py --quiet
	@touch $@

# Our sources' bytecode, written here because the environment may set PYTHONDONTWRITEBYTECODE=1 (this
# machine and CI do): every node process would otherwise compile ~40 modules from source at each start
# (~0.1 s CPU per process; docs/PERFORMANCE.md "Start-up"). compileall writes .pyc regardless of that
# variable and rewrites only those older than their source (a stale .pyc is never loaded: Python checks
# the source's mtime and size). --symlink-install runs these trees in place, so their __pycache__ is the
# one the nodes read. Cheap when up to date (a stat per file), so every build/mission/pytest runs it.
BYTECODE_DIRS := src/auv_core auv_msgs_py/auv_msgs_py auv_sim/auv_sim auv_planner/auv_planner \
	auv_tracker/auv_tracker scripts
.PHONY: bytecode
bytecode: $(VENV_STAMP)
	@$(PY) -m compileall -q -j 0 $(BYTECODE_DIRS)

build: $(BUILD_STAMP) $(CACHE_STAMP) bytecode

mission: $(BUILD_STAMP) $(CACHE_STAMP) bytecode
	$(RUN) $(PY) scripts/run_mission.py $(MISSION_ARGS)

# mypy (config: mypy.ini) on explicit paths from the repo root: lint checks the core (strictly) and the
# rest; typecheck-core checks the core alone.
MYPY := $(VENV)/bin/mypy --config-file mypy.ini
MYPY_PATHS := auv_msgs_py/auv_msgs_py auv_sim/auv_sim auv_planner/auv_planner auv_tracker/auv_tracker scripts
MYPY_CORE := src/auv_core

lint: $(VENV_STAMP)
	$(VENV)/bin/ruff check .
	$(MYPY) $(MYPY_CORE) $(MYPY_PATHS)

.PHONY: typecheck-core
typecheck-core: $(VENV_STAMP)
	$(MYPY) $(MYPY_CORE)

pytest: $(BUILD_STAMP) $(CACHE_STAMP) bytecode
	$(RUN) $(PY) -m pytest $(if $(filter-out 0,$(PYTEST_WORKERS)),-n $(PYTEST_WORKERS) --dist loadgroup) $(PYTEST_ARGS)

test: lint pytest

reproduce: $(BUILD_STAMP)
	$(RUN) $(PY) scripts/reproduce_tracking.py
	$(RUN) $(PY) scripts/reproduce_planning.py

bench: $(BUILD_STAMP)
	$(RUN) $(PY) scripts/bench_tracker.py
	$(RUN) $(PY) scripts/bench_planner.py
	$(RUN) $(PY) scripts/bench_mission.py --make

soak: $(BUILD_STAMP)
	$(RUN) $(PY) scripts/soak.py --scenes 500 --json out/soak/default/rows.json
	$(RUN) $(PY) scripts/soak.py --scenes 500 --appearing 0.15 --json out/soak/appearing/rows.json

BAG ?= out/mission/bag
replay: $(BUILD_STAMP)
	$(RUN) $(PY) scripts/replay.py $(BAG) --html $(dir $(BAG))replay.html

clean:
	rm -rf build install log
