# grasp_nodes: every target sets up what is still missing (venv, pinned
# dependencies, the grasp_msgs interface package), idempotently.
PY ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
DEPS := $(VENV)/.deps.stamp
MSGS := $(VENV)/.grasp_msgs.stamp

.PHONY: setup demo test test-slow bench eval-objects eval-everyday eval-scans eval-others lint clean

setup: $(MSGS)

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

$(DEPS): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e ".[interfaces,dev]"
	touch $@

$(MSGS): $(DEPS) $(wildcard msgs/*.xml msgs/*.txt msgs/msg/* msgs/srv/* msgs/action/*)
	tools/build_msgs.sh $(VENV)

demo: setup
	$(BIN)/grasp plan --bag bags/demo.mcap --json bags/demo.json --png bags/demo.png

test: setup
	$(BIN)/python -m pytest -q

test-slow: setup
	# pytest exits 5 when no test carries the marker: not a failure; -s shows the load figures
	$(BIN)/python -m pytest -m slow -s -q; s=$$?; if [ $$s -eq 5 ]; then exit 0; else exit $$s; fi

bench: setup
	$(BIN)/python -m bench

# Plan on 104 pybullet_data meshes (the wheel is downloaded once into build/cache) with
# `grasp batch`'s engine on a local Ray instance of EVAL_JOBS (2) workers, then check every
# plan independently; the table goes to build/eval_objects/RESULTS.md.
EVAL_JOBS ?= 2
eval-objects: setup
	$(BIN)/python -m bench.eval_objects --jobs $(EVAL_JOBS)

# The same on 66 everyday items at their true sizes (mugs, a glass, jars, bowls, cans, boxes, fruit,
# balls, tools, ...), made with trimesh; the table goes to build/eval_everyday/RESULTS.md.
eval-everyday: setup
	$(BIN)/python -m bench.eval_objects --everyday --jobs $(EVAL_JOBS)

# The same on those everyday items as a scanner gives them back (cut into triangles of at most
# 8 mm, every vertex moved 0.2 mm along its normal: thousands of triangles each, none coplanar);
# the table goes to build/eval_scans/RESULTS.md.
eval-scans: setup
	$(BIN)/python -m bench.eval_objects --scans --jobs $(EVAL_JOBS)

# The same on every other .obj of pybullet_data (106 robot links, toys and props; the open ones
# are refused with their edge); the table goes to build/eval_others/RESULTS.md.
eval-others: setup
	$(BIN)/python -m bench.eval_objects --others --jobs $(EVAL_JOBS)

# ruff over everything, mypy over the pure core (grasp_nodes/core, see [tool.mypy]).
lint: setup
	$(BIN)/ruff check grasp_nodes tests bench tools
	$(BIN)/mypy

clean:
	rm -rf build $(VENV)
