# SINS: navigation core, host tools, tests. `make help` lists the targets.
SHELL := /bin/bash
.DEFAULT_GOAL := all

BUILD   := build
HOST    := $(BUILD)/host
VENV    := .venv
PY      := $(VENV)/bin/python
CC      ?= cc

WARN    := -Wall -Wextra -Werror -Wconversion -Wdouble-promotion -Wshadow -Wpedantic -Wvla \
           -Wstrict-prototypes -Wmissing-prototypes -Wcast-qual -Wundef
CSTD    := -std=c11
OPT     ?= -O2 -g
CFLAGS_CORE := $(CSTD) $(OPT) $(WARN) -Ifirmware/nav -Ifirmware/proto/gen -Ifirmware/app -Ihal -Ihal/fake
DEPFLAGS = -MMD -MP

NAV_SRC := $(wildcard firmware/nav/*.c)
NAV_HDR := $(wildcard firmware/nav/*.h)
UNIT_SRC := $(wildcard tests/unit/test_*.c)
UNIT_NAMES := $(basename $(notdir $(UNIT_SRC)))

# Two builds of the same sources: f64 (double) and f32 (float).
define build_variant
$(HOST)/obj_$(1)/%.o: %.c | $(HOST)/obj_$(1)
	@mkdir -p $$(dir $$@)
	$$(CC) $$(CFLAGS_CORE) $(2) $$(DEPFLAGS) -c $$< -o $$@

$(HOST)/libsins_$(1).a: $(patsubst %.c,$(HOST)/obj_$(1)/%.o,$(NAV_SRC))
	$$(AR) rcs $$@ $$^

$(HOST)/obj_$(1):
	@mkdir -p $$@

$(HOST)/test_%_$(1): $(HOST)/obj_$(1)/tests/unit/test_%.o $(HOST)/obj_$(1)/tools/replay/replay_csv.o $(HOST)/libsins_$(1).a
	$$(CC) $$^ -lcmocka -lm -o $$@
endef
$(eval $(call build_variant,f64,-DSINS_REAL_FLOAT=0))
$(eval $(call build_variant,f32,-DSINS_REAL_FLOAT=1))

REPLAY_OBJ = $(HOST)/obj_$(1)/tools/replay/sins_replay.o $(HOST)/obj_$(1)/tools/replay/replay_csv.o

$(HOST)/sins_replay: $(call REPLAY_OBJ,f64) $(HOST)/libsins_f64.a
	$(CC) $^ -lm -o $@
$(HOST)/sins_replay_f32: $(call REPLAY_OBJ,f32) $(HOST)/libsins_f32.a
	$(CC) $^ -lm -o $@

# The CAN node: protocol generated from the DBC, node logic, Linux HAL port.
CAN_GEN := firmware/proto/gen/sins_can.c
NODE_OBJ = $(HOST)/obj_$(1)/firmware/app/sins_node.o $(HOST)/obj_$(1)/$(CAN_GEN:.c=.o)
$(HOST)/sins_node: $(call NODE_OBJ,f64) $(HOST)/obj_f64/firmware/app/main_linux.o \
		$(HOST)/obj_f64/hal/linux/hal_can_socketcan.o $(HOST)/obj_f64/hal/linux/hal_time_posix.o $(HOST)/libsins_f64.a
	$(CC) $^ -lm -o $@
$(HOST)/sins_node_f32: $(call NODE_OBJ,f32) $(HOST)/obj_f32/firmware/app/main_linux.o \
		$(HOST)/obj_f32/hal/linux/hal_can_socketcan.o $(HOST)/obj_f32/hal/linux/hal_time_posix.o $(HOST)/libsins_f32.a
	$(CC) $^ -lm -o $@
# The node's unit tests link the fake HAL port.
$(HOST)/test_node_%: $(HOST)/obj_%/tests/unit/node/test_node.o $(call NODE_OBJ,%) $(HOST)/obj_%/hal/fake/hal_fake.o $(HOST)/libsins_%.a
	$(CC) $^ -lcmocka -lm -o $@

$(HOST)/sins_bench_%: $(HOST)/obj_%/tools/bench/sins_bench.o $(HOST)/libsins_%.a
	$(CC) $^ -lm -o $@

# Shared double build of the core, for the Python tests that put it beside outside libraries.
$(HOST)/libsins_f64.so: $(NAV_SRC) $(NAV_HDR)
	@mkdir -p $(HOST)
	$(CC) $(CFLAGS_CORE) -DSINS_REAL_FLOAT=0 -fPIC -shared $(NAV_SRC) -lm -o $@

# ---- MCU: Cortex-M4F (STM32F405, bxCAN) node image, and the core in QEMU's mps2-an386 ----------
MCU      := $(BUILD)/mcu
ARM_CC   := arm-none-eabi-gcc
MCU_ARCH := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
MCU_OPT  ?= -O3 -fno-math-errno  # -O3: 3.2k instead of 4.2k instructions per dynamic step
MCU_CFLAGS = $(CSTD) $(MCU_OPT) -g $(WARN) $(MCU_ARCH) -DSINS_REAL_FLOAT=1 -ffunction-sections \
             -fdata-sections -fstack-usage -fcallgraph-info=su -Ifirmware/nav -Ifirmware/proto/gen \
             -Ifirmware/app -Ihal -Ihal/stm32f4
MCU_NODE_SRC := $(NAV_SRC) firmware/app/sins_node.c firmware/app/main_mcu.c $(CAN_GEN) \
                $(wildcard hal/stm32f4/*.c)
MCU_TEST_SRC := $(NAV_SRC) tests/mcu/mcu_replay.c tests/mcu/startup_mps2.c
MCU_DEPS := gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm

$(MCU)/node/%.o: %.c
	@mkdir -p $(dir $@)
	$(ARM_CC) $(MCU_CFLAGS) $(DEPFLAGS) -c $< -o $@
$(MCU)/test/%.o: %.c $(MCU)/vector.h
	@mkdir -p $(dir $@)
	$(ARM_CC) $(MCU_CFLAGS) -I$(MCU) $(DEPFLAGS) -c $< -o $@

$(MCU)/vector.h: sim/mcu_vector.py $(VENV)/.stamp
	@mkdir -p $(MCU)
	$(PY) -m sim.mcu_vector $@ --scenario maneuver --seconds 5

# The node image: no heap, no stdio (checked by tests/mcu/check_image.sh).
$(MCU)/sins_node_stm32f4.elf: $(patsubst %.c,$(MCU)/node/%.o,$(MCU_NODE_SRC)) hal/stm32f4/stm32f405.ld
	$(ARM_CC) $(MCU_ARCH) -nostartfiles --specs=nano.specs -T hal/stm32f4/stm32f405.ld \
	  -Wl,--gc-sections -Wl,-Map=$(MCU)/sins_node_stm32f4.map $(filter %.o,$^) -lm -o $@
	arm-none-eabi-objcopy -O binary $@ $(MCU)/sins_node_stm32f4.bin

# The test image: the core and the replay harness over the built-in vector, semihosted stdio.
$(MCU)/mcu_replay.elf: $(patsubst %.c,$(MCU)/test/%.o,$(MCU_TEST_SRC)) tests/mcu/mps2_an386.ld
	$(ARM_CC) $(MCU_ARCH) -nostartfiles --specs=nano.specs --specs=rdimon.specs \
	  -T tests/mcu/mps2_an386.ld -Wl,--gc-sections -Wl,-Map=$(MCU)/mcu_replay.map \
	  $(filter %.o,$^) -lm -o $@
# The same harness on the host, float build: what the target must reproduce.
$(MCU)/mcu_replay_host: tests/mcu/mcu_replay.c $(HOST)/libsins_f32.a $(MCU)/vector.h
	$(CC) $(CFLAGS_CORE) -DSINS_REAL_FLOAT=1 -I$(MCU) $< $(HOST)/libsins_f32.a -lm -o $@

mcu-deps:
	@tools/deps.sh $(MCU_DEPS)

mcu: mcu-deps venv  ## Cortex-M4F node image: build/mcu/*.elf .bin .map, size and stack reports
	@$(MAKE) --no-print-directory $(MCU)/sins_node_stm32f4.elf
	@$(PY) tools/mcu/report.py --elf $(MCU)/sins_node_stm32f4.elf --obj-dir $(MCU)/node \
	  --roots main,CAN1_RX0_IRQHandler,CAN1_TX_IRQHandler,TIM2_IRQHandler | tee $(MCU)/report.txt

mcu-test: mcu  ## the core on the Cortex-M4F in QEMU against the host float build; image checks and budgets
	@$(MAKE) --no-print-directory $(MCU)/mcu_replay.elf $(MCU)/mcu_replay_host
	$(PY) -m pytest -q tests/mcu

bench-mcu: mcu  ## instructions per step on the Cortex-M4F (QEMU insn plugin), flash, RAM, stack
	@$(MAKE) --no-print-directory $(MCU)/mcu_replay.elf
	@$(PY) tools/mcu/bench.py

-include $(shell find $(HOST) $(MCU) -name '*.d' 2>/dev/null)

.SECONDARY:

.PHONY: all help deps venv test unit pytest hil-test gen gen-check lint hil bench bench-hil accuracy clean \
        mcu mcu-deps mcu-test bench-mcu

all: $(HOST)/sins_replay $(HOST)/sins_replay_f32 $(HOST)/sins_node $(HOST)/sins_node_f32  ## replay tools and CAN nodes (double, float)

help:  ## list the targets
	@grep -E '^[a-z][a-z0-9-]*:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | expand -t 12

deps:  ## install the Debian packages the build and the tests need (apt-get, only if missing)
	@tools/deps.sh gcc make libc6-dev libcmocka-dev python3 python3-venv valgrind

$(VENV)/.stamp: requirements.txt
	@$(MAKE) --no-print-directory deps
	python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check -r requirements.txt
	@touch $@

venv: $(VENV)/.stamp  ## create .venv with the pinned Python packages

UNIT_BINS = $(foreach n,$(UNIT_NAMES) test_node,$(HOST)/$(n)_f64 $(HOST)/$(n)_f32)
unit: deps $(UNIT_BINS)  ## CMocka unit tests (core, Earth, node on the fake HAL), both builds
	@fail=0; for t in $(UNIT_BINS); do \
	  echo "== $$t"; $$t || fail=1; done; exit $$fail

pytest: venv all $(HOST)/libsins_f64.so  ## Python tests (plant, Earth model, replay tool, acceptance)
	$(PY) -m pytest -q tests/py tests/sim

gen: venv  ## regenerate the generated code: SymPy gyro model, CAN pack/unpack from the DBC
	$(PY) tools/gen_gyro_model.py
	tools/gen_can.sh $(PY) firmware/proto/gen

gen-check: venv  ## fail when generated code is stale
	$(PY) tools/gen_gyro_model.py --check
	@d=$$(mktemp -d) && tools/gen_can.sh $(PY) $$d >/dev/null && diff -r -q $$d firmware/proto/gen \
	  && echo "generated CAN code is fresh" || { echo "stale generated CAN code (run: make gen)"; exit 1; }

lint: venv  ## ruff on the Python code
	$(PY) -m ruff check sim tools tests

hil-test: venv all  ## HIL tests over real SocketCAN (vcan0, or inside the CAN VM)
	$(PY) -m pytest -q tests/hil

test: deps venv all unit gen-check lint pytest hil-test  ## every test
	@echo "make test: all passed"

hil: venv all  ## the main job: the node on SocketCAN against the plant (lockstep, real time, paper); build/hil/report.md
	$(PY) -m sim.hil

bench-hil: venv all  ## HIL latency and the highest real-time rate the node sustains without loss
	$(PY) -m sim.hil --bench

accuracy: venv all  ## every scenario x model x build, rate/noise sweep: build/accuracy/{results.json,report.md,*.png}
	$(PY) -m sim.accuracy

bench: deps $(HOST)/sins_bench_f64 $(HOST)/sins_bench_f32  ## ns and instructions per step, each model and build
	@tools/bench.sh $(HOST)

clean:  ## remove build outputs (keeps .venv)
	rm -rf $(BUILD)
