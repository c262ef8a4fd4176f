# mk/py.mk - the Python side: venv, pytest, generated code, lint, HIL, accuracy, calibration
# (included by the Makefile; `make help` lists the targets).

$(VENV)/.stamp: requirements.txt
	@tools/deps.sh --check python3 python3-venv
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check -r requirements.txt
	@touch $@

venv: $(VENV)/.stamp  ## create .venv with the pinned Python packages

pytest: venv all $(HOST)/libsins_f64.so  ## Python tests (plant, Earth model, replay tool, acceptance)
	$(PY) -m pytest -q

gen: venv  ## regenerate the generated code: SymPy gyro model, CAN pack/unpack from the DBC
	$(PY) tools/gen_gyro_model.py
	tools/gen_can.sh $(PY) firmware/proto/gen

gen-check: venv  ## fail when generated code is stale
	$(PY) tools/gen_gyro_model.py --check
	@d=$$(mktemp -d) && tools/gen_can.sh $(PY) $$d >/dev/null && diff -r -q $$d firmware/proto/gen \
	  && echo "generated CAN code is fresh" || { echo "stale generated CAN code (run: make gen)"; exit 1; }

lint: venv  ## ruff on the Python code, cppcheck and clang-tidy on the C code
	$(PY) -m ruff check sim tools tests
	@$(MAKE) --no-print-directory static-analysis

hil-test: venv all  ## HIL tests over real SocketCAN (vcan0, or inside the CAN VM)
	$(PY) -m pytest -q tests/hil

hil: venv all  ## the main job: the node on SocketCAN against the plant (lockstep, real time, paper); build/hil/report.md
	$(PY) -m sim.hil

bench-hil: venv all  ## HIL latency and the highest real-time rate the node sustains without loss
	$(PY) -m sim.hil --bench

# 10 minutes of the cruise scenario (it stays inside the DBC's +-2000 km position range; the
# ascent left it after 120 s). SOAK_SCENARIO=ascent SOAK_SECONDS=120 for the rocket.
SOAK_SECONDS ?= 600
SOAK_SCENARIO ?= cruise
soak: venv all  ## fault-injection soak over SocketCAN at 1 kHz, SOAK_SECONDS (600) in real time: build/hil/soak.md
	$(PY) -m sim.hil --soak $(SOAK_SECONDS) --soak-scenario $(SOAK_SCENARIO)

accuracy: venv all  ## every scenario x model x build, rate/noise sweep: build/accuracy/{results.json,report.md,*.png}
	$(PY) -m sim.accuracy

# One instrument draw: table program (190 s of table time), calibration, the 30 s maneuver with
# nominal, identified and true parameters, with the instrument terms (offsets, scale, misalignment)
# in the params files (CALIB_FLAGS= for the physical keys only, the scale folded in).
CALIB_FLAGS ?= --instrument-terms
calibrate: venv $(HOST)/sins_replay  ## draw instruments, run the table program, calibrate, replay: build/calib/report.md
	$(PY) -m sim.campaign --draws 1 --workers 1 --out $(BUILD)/calib --results draws.csv $(CALIB_FLAGS)
