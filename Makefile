# Set-up is part of every target: a fresh machine needs only Python 3.11 and make.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.zerotilt-installed

.PHONY: test lint demo install clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,cluster]' -c constraints.txt
	touch $(STAMP)

install: $(STAMP)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy --strict companion sitl_sim benchmarks

test: lint
	$(VENV)/bin/pytest

# One landing: SITL + companion as two processes over loopback MAVLink 2, the authors' published
# wave modes (paper-gazebo) and 7 m/s wind; prints the landing report, exit status 0 only if safe.
demo: $(STAMP)
	$(VENV)/bin/zerotilt sim --scenario paper-gazebo --wind 7 --seed 0 --json logs/demo-report.json

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache
