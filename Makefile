# The README's two commands: `make run` and `make test`. Each does its own set-up.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
CASE   ?= D1-F2-d20-F
OUT    ?= runs/$(CASE)
STAMP  := $(VENV)/.installed

# Keep every rclpy process's DDS traffic on this machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export RMW_IMPLEMENTATION ?= rmw_fastrtps_cpp

.PHONY: venv run test test-fast lint bench clean

venv: $(STAMP)

$(STAMP): setup.py setup.cfg pyproject.toml package.xml $(wildcard crane_twin/model/core/*)
	@command -v $(CXX) >/dev/null 2>&1 || { echo "make venv: no C++ compiler '$(CXX)' for the model core (crane_twin/model/core): install g++ (Debian: apt-get install g++) or set CXX"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	@echo "installing the dependencies and compiling the C++ model core (about 1-2 min with pip's cache) ..."
	$(BIN)/python -m pip install --quiet -e '.[ros,view,test,dask,optimize]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/crane-twin run --case $(CASE) --out $(OUT)

# Everything: on both cores (each pytest worker leases a ROS domain of its own), then
# the few tests that depend on wall-clock timing alone, so that the other worker's load
# does not decide them.
test: $(STAMP)
	$(BIN)/python -m pytest -n 2 -m "not wallclock"
	$(BIN)/python -m pytest -m wallclock

# The edit loop: every test that starts no ROS and no child process (markers set by
# test/_kinds.py from what each test does), on both cores, after the linter.
test-fast: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -m "not ros and not process" -n 2 -q

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) runs build *.egg-info
