# Set-up and checks. Every target creates .venv and installs what it needs, idempotently.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint venv clean

venv: $(STAMP)

# Reinstall whenever the package metadata changes.
$(STAMP): setup.py setup.cfg package.xml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e '.[ros,mcap,test]'
	touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check p2r_ros test bench setup.py

test: lint
	ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST $(BIN)/python -m pytest -q test

demo: $(STAMP)
	$(BIN)/p2r demo --out out/demo

clean:
	rm -rf $(VENV) build *.egg-info out
