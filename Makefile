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
# One source for the release version: VERSION (C tools print it with --version, pyproject reads it).
SINS_VERSION := $(shell cat VERSION)
CSTD    := -std=c11 -DSINS_VERSION='"$(SINS_VERSION)"'
OPT     ?= -O2 -g
# The include path, once: the core, its fixed-point twin, the generated protocol, the node, the
# HAL contract; a build adds its port (hal/fake and the tools on the host, hal/stm32f4 on the MCU).
INC_DIRS := firmware/nav firmware/nav/fixed firmware/proto/gen firmware/app hal
INC      := $(addprefix -I,$(INC_DIRS))
INC_HOST := $(INC) -Ihal/fake -Itools/replay
CFLAGS_CORE := $(CSTD) $(OPT) $(WARN) $(INC_HOST)
DEPFLAGS = -MMD -MP

NAV_SRC := $(wildcard firmware/nav/*.c)
NAV_HDR := $(wildcard firmware/nav/*.h)
Q_SRC   := $(wildcard firmware/nav/fixed/*.c)
UNIT_SRC := $(wildcard tests/unit/test_*.c)
UNIT_NAMES := $(basename $(notdir $(UNIT_SRC)))
# the fixed-point core's tests: every tests/unit/fixed/test_*.c, in the unit, sanitizer and coverage runs
Q_UNIT_NAMES := $(basename $(notdir $(wildcard tests/unit/fixed/test_*.c)))

# The rules, by subject: host builds and unit tests, the MCU, hardening, the Python side.
include mk/host.mk mk/mcu.mk mk/harden.mk mk/py.mk

-include $(shell find $(HOST) $(MCU) -name '*.d' 2>/dev/null)

.SECONDARY:

.PHONY: all help deps venv test test-serial unit pytest hil-test gen gen-check lint hil bench bench-hil accuracy calibrate clean \
        host-check mcu-check harden-check \
        mcu mcu-deps mcu-test bench-mcu fuzz fuzz-smoke soak harden-deps sanitize static-analysis coverage \
        mutate unit-bins print-unit-bins

all: $(HOST)/sins_replay $(HOST)/sins_replay_f32 $(HOST)/sins_replay_q $(HOST)/sins_node $(HOST)/sins_node_f32 $(HOST)/canplay $(HOST)/libhal_template.a  ## replay tools (double, float, fixed point) and CAN nodes

help:  ## list the targets
	@grep -E '^[a-z][a-z0-9-]*:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | expand -t 12

HOST_DEPS := gcc make libc6-dev libcmocka-dev python3 python3-venv valgrind
# Only `deps` (and `test`, for a fresh CI machine) installs: a build target checks its packages
# and names the missing ones (install them with `make deps`).
deps:  ## install the Debian packages the build and the tests need (apt-get, only if missing)
	@tools/deps.sh $(HOST_DEPS) $(MCU_DEPS) $(HARDEN_DEPS)
host-check:
	@tools/deps.sh --check $(HOST_DEPS)

# `make test`: deps, venv and all first, then two lanes side by side so that both cores work: the
# HIL lane (the CAN VM, booted once for every bus run, then pytest) and the host lane (the other
# stages, one after another, at a lower priority than the VM's sample clock). Each stage's output goes to
# build/test/STAGE.log; its result and time are printed at the end (.ci/lanes.sh).
TEST_FIRST := deps venv all
TEST_LANE_HIL := hil-test pytest
TEST_LANE_HOST := unit gen-check lint sanitize coverage mcu-test fuzz-smoke
test:  ## every test: the HIL VM lane beside the host lane; each stage's time at the end
	@LANES_FIRST="$(TEST_FIRST)" MAKE="$(MAKE)" .ci/lanes.sh $(BUILD)/test "$(TEST_LANE_HIL)" "$(TEST_LANE_HOST)"
	@echo "make test: all passed"

test-serial: deps venv all unit gen-check lint pytest sanitize fuzz-smoke coverage mcu-test hil-test  ## every test, one stage after another
	@echo "make test-serial: all passed"

clean:  ## remove build outputs (keeps .venv)
	rm -rf $(BUILD)
