# Two commands on a fresh machine with Python 3.11 and pip:  make run   and   make test
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# make test spreads the suite over this many processes (pytest-xdist); TEST_WORKERS=0 runs it in one
TEST_WORKERS ?= 2

.PHONY: run test test-flightgear test-realtime bench paper linear clean

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "Python 3.11 or newer is needed (found " + sys.version.split()[0] + ")")'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

run: $(STAMP)
	$(BIN)/mpbft flight-test

test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS)

# Starts a real FlightGear 2020.3 headless (Xvfb + D-Bus) and checks what it shows; needs
#   apt-get install flightgear xvfb dbus imagemagick
test-flightgear: $(STAMP)
	$(BIN)/python -m pytest -q --flightgear -m flightgear -s

# Wall-clock assertions (the paced FlightGear stream's rate and jitter); run on an idle machine.
test-realtime: $(STAMP)
	$(BIN)/python -m pytest -q --realtime -m realtime -s

bench: $(STAMP)
	$(BIN)/mpbft bench

paper: $(STAMP)
	$(BIN)/mpbft paper

linear: $(STAMP)
	$(BIN)/mpbft linear

clean:
	rm -rf $(VENV) runs .pytest_cache *.egg-info
