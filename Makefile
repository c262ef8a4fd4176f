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
CFLAGS_CORE := $(CSTD) $(OPT) $(WARN) -Ifirmware/nav -Ifirmware/nav/fixed -Ifirmware/proto/gen -Ifirmware/app -Ihal -Ihal/fake
DEPFLAGS = -MMD -MP

NAV_SRC := $(wildcard firmware/nav/*.c)
NAV_HDR := $(wildcard firmware/nav/*.h)
Q_SRC   := $(wildcard firmware/nav/fixed/*.c)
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

REPLAY_OBJ = $(HOST)/obj_$(1)/tools/replay/sins_replay.o $(HOST)/obj_$(1)/tools/replay/replay_csv.o \
             $(HOST)/obj_$(1)/tools/replay/replay_core_real.o

$(HOST)/sins_replay: $(call REPLAY_OBJ,f64) $(HOST)/libsins_f64.a
	$(CC) $^ -lm -o $@
$(HOST)/sins_replay_f32: $(call REPLAY_OBJ,f32) $(HOST)/libsins_f32.a
	$(CC) $^ -lm -o $@

# The soak's frame player (a C pacer for rates a Python sender cannot hold in a TCG VM).
$(HOST)/canplay: tools/hil/canplay.c tools/hil/canplay_fmt.h
	@mkdir -p $(HOST)
	$(CC) -std=c11 -O2 -Wall -Wextra -Werror -Wshadow $< -o $@

# The fixed-point twin of the core (firmware/nav/fixed/): integer only, no SINS_REAL_FLOAT.
$(HOST)/libsins_q.a: $(patsubst %.c,$(HOST)/obj_f64/%.o,$(Q_SRC))
	$(AR) rcs $@ $^
# Its replay tool: the same interface, the double tool's parser, the fixed core behind replay_core.h.
$(HOST)/sins_replay_q: $(HOST)/obj_f64/tools/replay/sins_replay.o $(HOST)/obj_f64/tools/replay/replay_csv.o \
		$(HOST)/obj_f64/tools/replay/replay_core_q.o $(HOST)/libsins_q.a $(HOST)/libsins_f64.a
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
# The node's bus-load refusal (INIT_APPLY against node_set_bus).
$(HOST)/test_node_busload_%: $(HOST)/obj_%/tests/unit/node/test_node_busload.o $(call NODE_OBJ,%) $(HOST)/obj_%/hal/fake/hal_fake.o $(HOST)/libsins_%.a
	$(CC) $^ -lcmocka -lm -o $@
# The node's payloads decoded from the DBC and judged against the core (the shorter stem wins).
$(HOST)/test_node_payload_%: $(HOST)/obj_%/tests/unit/node/test_node_payload.o $(call NODE_OBJ,%) $(HOST)/obj_%/hal/fake/hal_fake.o $(HOST)/libsins_%.a
	$(CC) $^ -lcmocka -lm -o $@

$(HOST)/sins_bench_%: $(HOST)/obj_%/tools/bench/sins_bench.o $(HOST)/libsins_%.a
	$(CC) $^ -lm -o $@
# The fixed-point core on the same samples (sins_q_step): tools/bench/sins_bench.c -DSINS_BENCH_Q.
$(HOST)/obj_f64/tools/bench/sins_bench_q.o: tools/bench/sins_bench.c | $(HOST)/obj_f64
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_CORE) -DSINS_REAL_FLOAT=0 -DSINS_BENCH_Q $(DEPFLAGS) -c $< -o $@
$(HOST)/sins_bench_q: $(HOST)/obj_f64/tools/bench/sins_bench_q.o $(HOST)/libsins_q.a $(HOST)/libsins_f64.a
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

# ---- Cortex-M3 (no FPU, soft float): the fixed-point core and the float core side by side ----
M3_ARCH   := -mcpu=cortex-m3 -mthumb -mfloat-abi=soft
M3_CFLAGS = $(CSTD) $(MCU_OPT) -g $(WARN) $(M3_ARCH) -ffunction-sections -fdata-sections \
            -Ifirmware/nav -Ifirmware/nav/fixed -I$(MCU)
M3Q_OBJ   := $(patsubst %.c,$(MCU)/m3q/%.o,$(Q_SRC))
M3F_OBJ   := $(patsubst %.c,$(MCU)/m3f/%.o,$(NAV_SRC))
$(MCU)/m3q/%.o: %.c $(MCU)/vector.h
	@mkdir -p $(dir $@)
	$(ARM_CC) $(M3_CFLAGS) $(DEPFLAGS) -c $< -o $@
$(MCU)/m3f/%.o: %.c $(MCU)/vector.h
	@mkdir -p $(dir $@)
	$(ARM_CC) $(M3_CFLAGS) -DSINS_REAL_FLOAT=1 $(DEPFLAGS) -c $< -o $@
M3_LINK = $(ARM_CC) $(M3_ARCH) -nostartfiles --specs=nano.specs --specs=rdimon.specs \
          -T tests/mcu/mps2_an386.ld -Wl,--gc-sections
# The fixed core on mps2-an385 (its memory map is the an386's), and the float core in soft float.
$(MCU)/mcu_replay_q_m3.elf: $(M3Q_OBJ) $(MCU)/m3q/tests/mcu/mcu_replay_q.o $(MCU)/m3q/tests/mcu/startup_mps2.o
	$(M3_LINK) -Wl,-Map=$(MCU)/mcu_replay_q_m3.map $^ -o $@
$(MCU)/mcu_replay_f32soft_m3.elf: $(M3F_OBJ) $(MCU)/m3f/tests/mcu/mcu_replay.o $(MCU)/m3f/tests/mcu/startup_mps2.o
	$(M3_LINK) -Wl,-Map=$(MCU)/mcu_replay_f32soft_m3.map $^ -lm -o $@
# The fixed harness on the host: the target must print the same lines, bit for bit.
$(MCU)/mcu_replay_q_host: tests/mcu/mcu_replay_q.c $(HOST)/libsins_q.a $(MCU)/vector.h
	$(CC) $(CFLAGS_CORE) -I$(MCU) $< $(HOST)/libsins_q.a -o $@
M3_IMAGES := $(MCU)/mcu_replay_q_m3.elf $(MCU)/mcu_replay_f32soft_m3.elf $(MCU)/mcu_replay_q_host

mcu-deps:
	@tools/deps.sh $(MCU_DEPS)

mcu: mcu-deps venv  ## Cortex-M4F node image: build/mcu/*.elf .bin .map, size and stack reports
	@$(MAKE) --no-print-directory $(MCU)/sins_node_stm32f4.elf
	@$(PY) tools/mcu/report.py --elf $(MCU)/sins_node_stm32f4.elf --obj-dir $(MCU)/node \
	  --roots main,CAN1_RX0_IRQHandler,CAN1_TX_IRQHandler,TIM2_IRQHandler | tee $(MCU)/report.txt

mcu-test: mcu  ## the cores in QEMU (M4F float, M3 fixed point and soft float) against the host; image checks, budgets
	@$(MAKE) --no-print-directory $(MCU)/mcu_replay.elf $(MCU)/mcu_replay_host $(M3_IMAGES)
	$(PY) -m pytest -q tests/mcu

bench-mcu: mcu  ## instructions per step: Cortex-M4F float; Cortex-M3 fixed point vs soft float; flash, RAM, stack
	@$(MAKE) --no-print-directory $(MCU)/mcu_replay.elf $(M3_IMAGES)
	@$(PY) tools/mcu/bench.py

# ---- Hardening: fuzzing (libFuzzer), sanitizers, static analysis, coverage ---------------------
FUZZ    := $(BUILD)/fuzz
CLANG   ?= clang
FUZZ_SECONDS ?= 60
FUZZ_CFLAGS = $(CSTD) -g -O1 $(WARN) -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
              -Ifirmware/nav -Ifirmware/proto/gen -Ifirmware/app -Ihal -Ihal/fake -Itools/replay
FUZZ_TARGETS := fuzz_node fuzz_step_f64 fuzz_step_f32 fuzz_step_q fuzz_replay_csv
HARDEN_DEPS := clang libclang-rt-14-dev cppcheck clang-tidy gcovr

$(FUZZ)/fuzz_node: tests/fuzz/fuzz_node.c firmware/app/sins_node.c $(CAN_GEN) hal/fake/hal_fake.c $(NAV_SRC)
	@mkdir -p $(FUZZ)
	$(CLANG) $(FUZZ_CFLAGS) -DSINS_REAL_FLOAT=0 $^ -lm -o $@
$(FUZZ)/fuzz_step_f64: tests/fuzz/fuzz_step.c $(NAV_SRC)
	@mkdir -p $(FUZZ)
	$(CLANG) $(FUZZ_CFLAGS) -DSINS_REAL_FLOAT=0 $^ -lm -o $@
$(FUZZ)/fuzz_step_f32: tests/fuzz/fuzz_step.c $(NAV_SRC)
	@mkdir -p $(FUZZ)
	$(CLANG) $(FUZZ_CFLAGS) -DSINS_REAL_FLOAT=1 $^ -lm -o $@
$(FUZZ)/fuzz_step_q: tests/fuzz/fuzz_step_q.c $(Q_SRC)
	@mkdir -p $(FUZZ)
	$(CLANG) $(FUZZ_CFLAGS) -Ifirmware/nav/fixed $^ -o $@
$(FUZZ)/fuzz_replay_csv: tests/fuzz/fuzz_replay_csv.c tools/replay/replay_csv.c
	@mkdir -p $(FUZZ)
	$(CLANG) $(FUZZ_CFLAGS) $^ -lm -o $@

harden-deps:
	@tools/deps.sh $(HARDEN_DEPS)

fuzz: harden-deps  ## run every fuzz target FUZZ_SECONDS (default 60) from its committed seeds
	@$(MAKE) --no-print-directory $(addprefix $(FUZZ)/,$(FUZZ_TARGETS))
	@# the fuzzer's own exit status (PIPESTATUS: not the filter's) and every failure artifact
	@# (crash, leak, timeout, oom) fail the target; its whole output stays in $(FUZZ)/$$t.log
	@set -o pipefail; for t in $(FUZZ_TARGETS); do \
	  seeds=tests/fuzz/corpus/$${t%_f??}; work=$(FUZZ)/corpus/$$t; mkdir -p $$work; rm -f $(FUZZ)/$$t-*; \
	  echo "== $$t ($(FUZZ_SECONDS) s, seeds $$seeds)"; \
	  $(FUZZ)/$$t -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 -artifact_prefix=$(FUZZ)/$$t- \
	    $$work $$seeds 2>&1 | tee $(FUZZ)/$$t.log \
	    | { grep -E 'stat::number_of_executed_units|stat::peak_rss|cov:|ERROR|SUMMARY' || true; } | tail -4; \
	  rc=$${PIPESTATUS[0]}; \
	  test $$rc -eq 0 || { echo "$$t: the fuzzer exited $$rc (log: $(FUZZ)/$$t.log)"; exit 1; }; \
	  art="$$(ls $(FUZZ)/$$t-crash-* $(FUZZ)/$$t-leak-* $(FUZZ)/$$t-timeout-* $(FUZZ)/$$t-oom-* 2>/dev/null)"; \
	  test -z "$$art" || { echo "$$t: failure artifact: $$art"; exit 1; }; \
	done

# The unit tests and the replay tool under AddressSanitizer and UndefinedBehaviorSanitizer.
SAN     := $(BUILD)/san
SAN_FLAGS := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -O1 -g
define san_variant
$(SAN)/test_%_$(1): tests/unit/test_%.c tools/replay/replay_csv.c $(NAV_SRC)
	@mkdir -p $(SAN)
	$$(CC) $$(CSTD) $$(WARN) $$(SAN_FLAGS) $(2) -Ifirmware/nav -Itools/replay $$^ -lcmocka -lm -o $$@
$(SAN)/test_node_$(1): tests/unit/node/test_node.c firmware/app/sins_node.c $(CAN_GEN) hal/fake/hal_fake.c $(NAV_SRC)
	@mkdir -p $(SAN)
	$$(CC) $$(CSTD) $$(WARN) $$(SAN_FLAGS) $(2) -Ifirmware/nav -Ifirmware/proto/gen -Ifirmware/app -Ihal -Ihal/fake $$^ -lcmocka -lm -o $$@
$(SAN)/test_node_payload_$(1): tests/unit/node/test_node_payload.c firmware/app/sins_node.c $(CAN_GEN) hal/fake/hal_fake.c $(NAV_SRC)
	@mkdir -p $(SAN)
	$$(CC) $$(CSTD) $$(WARN) $$(SAN_FLAGS) $(2) -Ifirmware/nav -Ifirmware/proto/gen -Ifirmware/app -Ihal -Ihal/fake $$^ -lcmocka -lm -o $$@
$(SAN)/sins_replay_$(1): tools/replay/sins_replay.c tools/replay/replay_csv.c tools/replay/replay_core_real.c $(NAV_SRC)
	@mkdir -p $(SAN)
	$$(CC) $$(CSTD) $$(WARN) $$(SAN_FLAGS) $(2) -Ifirmware/nav -Itools/replay $$^ -lm -o $$@
endef
$(eval $(call san_variant,f64,-DSINS_REAL_FLOAT=0))
$(eval $(call san_variant,f32,-DSINS_REAL_FLOAT=1))
SAN_BINS = $(foreach n,$(UNIT_NAMES) test_node test_node_payload,$(SAN)/$(n)_f64 $(SAN)/$(n)_f32) $(SAN)/test_qmath \
           $(SAN)/test_q_invariants
$(SAN)/test_q_invariants: tests/unit/fixed/test_q_invariants.c $(Q_SRC)
	@mkdir -p $(SAN)
	$(CC) $(CSTD) $(WARN) $(SAN_FLAGS) -Ifirmware/nav -Ifirmware/nav/fixed $^ -lcmocka -lm -o $@
$(SAN)/test_qmath: tests/unit/fixed/test_qmath.c $(Q_SRC) $(NAV_SRC)
	@mkdir -p $(SAN)
	$(CC) $(CSTD) $(WARN) $(SAN_FLAGS) -DSINS_REAL_FLOAT=0 -Ifirmware/nav -Ifirmware/nav/fixed $^ -lcmocka -lm -o $@
$(SAN)/sins_replay_q: tools/replay/sins_replay.c tools/replay/replay_csv.c tools/replay/replay_core_q.c $(Q_SRC) $(NAV_SRC)
	@mkdir -p $(SAN)
	$(CC) $(CSTD) $(WARN) $(SAN_FLAGS) -DSINS_REAL_FLOAT=0 -Ifirmware/nav -Ifirmware/nav/fixed -Itools/replay $^ -lm -o $@

sanitize: deps venv  ## unit tests and the replay tool under ASan + UBSan, both builds
	@$(MAKE) --no-print-directory $(SAN_BINS) $(SAN)/sins_replay_f64 $(SAN)/sins_replay_f32 $(SAN)/sins_replay_q
	@$(PY) -m sim.gen maneuver --out $(SAN) --duration 3 >/dev/null
	@fail=0; for t in $(SAN_BINS); do echo "== $$t"; $$t >/dev/null 2>$(SAN)/last.err || { cat $(SAN)/last.err; fail=1; }; done; \
	for r in $(SAN)/sins_replay_f64 $(SAN)/sins_replay_f32 $(SAN)/sins_replay_q; do \
	  for m in linear static dynamic; do echo "== $$r --model $$m"; \
	    $$r --model $$m < $(SAN)/maneuver_angles.csv > /dev/null || fail=1; \
	  done; \
	  printf 't,beta_x\n0,1\nx,y,z\n' | $$r >/dev/null 2>&1; test $$? -eq 2 || { echo "$$r: bad input not refused"; fail=1; }; \
	done; exit $$fail

# Static analysis: cppcheck and clang-tidy, configurations in tools/lint/ (waivers documented there).
LINT_C := $(NAV_SRC) firmware/app/sins_node.c firmware/app/main_linux.c firmware/app/main_mcu.c \
          hal/linux/hal_can_socketcan.c hal/linux/hal_time_posix.c hal/fake/hal_fake.c \
          tools/replay/sins_replay.c tools/replay/replay_csv.c tools/replay/replay_core_real.c \
          tools/replay/replay_core_q.c $(Q_SRC)
static-analysis: harden-deps mcu-deps  ## cppcheck and clang-tidy on the C sources (both must be clean)
	cppcheck --quiet --std=c11 --enable=warning,style,performance,portability --inline-suppr \
	  --error-exitcode=1 --suppressions-list=tools/lint/cppcheck-suppressions.txt \
	  -Ifirmware/nav -Ifirmware/nav/fixed -Ifirmware/proto/gen -Ifirmware/app -Ihal -Ihal/fake -Itools/replay \
	  -DSINS_REAL_FLOAT=0 $(LINT_C)
	cppcheck --quiet --std=c11 --enable=warning,portability --error-exitcode=1 \
	  --suppressions-list=tools/lint/cppcheck-suppressions.txt -Ifirmware/nav -DSINS_REAL_FLOAT=1 $(NAV_SRC)
	clang-tidy --quiet --config-file=tools/lint/clang-tidy.yaml $(LINT_C) -- $(CSTD) \
	  -Ifirmware/nav -Ifirmware/nav/fixed -Ifirmware/proto/gen -Ifirmware/app -Ihal -Ihal/fake -Itools/replay -DSINS_REAL_FLOAT=0
	@# the MCU port, parsed for the Cortex-M4F (waivers: tools/lint/README.md)
	cppcheck --quiet --std=c11 --enable=warning,style,performance,portability --error-exitcode=1 \
	  --suppressions-list=tools/lint/cppcheck-suppressions.txt --suppress=comparePointers \
	  --suppress=knownConditionTrueFalse:hal/stm32f4/hal_time_tim2.c --suppress=badBitmaskCheck \
	  -Ihal -Ihal/stm32f4 -Ifirmware/proto/gen hal/stm32f4/*.c
	clang-tidy --quiet --config-file=tools/lint/clang-tidy.yaml --checks=-performance-no-int-to-ptr \
	  hal/stm32f4/*.c tests/mcu/startup_mps2.c -- $(CSTD) --target=thumbv7em-none-eabihf \
	  -mfloat-abi=hard -mfpu=fpv4-sp-d16 -isystem /usr/lib/arm-none-eabi/include -Ifirmware/nav \
	  -Ifirmware/proto/gen -Ifirmware/app -Ihal -Ihal/stm32f4 -DSINS_REAL_FLOAT=1

# Coverage of firmware/ by the unit tests (gcc --coverage), reported by gcovr.
COV := $(BUILD)/cov
define cov_variant
$(COV)/test_%_$(1): tests/unit/test_%.c tools/replay/replay_csv.c $(NAV_SRC)
	@mkdir -p $(COV)/$(1)
	cd $(COV)/$(1) && $$(CC) $$(CSTD) -O0 -g --coverage $(2) -I$(CURDIR)/firmware/nav -I$(CURDIR)/tools/replay \
	  $$(addprefix $(CURDIR)/,$$^) -lcmocka -lm -o $(CURDIR)/$$@
$(COV)/test_node_$(1): tests/unit/node/test_node.c firmware/app/sins_node.c $(CAN_GEN) hal/fake/hal_fake.c $(NAV_SRC)
	@mkdir -p $(COV)/$(1)n
	cd $(COV)/$(1)n && $$(CC) $$(CSTD) -O0 -g --coverage $(2) -I$(CURDIR)/firmware/nav -I$(CURDIR)/firmware/proto/gen \
	  -I$(CURDIR)/firmware/app -I$(CURDIR)/hal -I$(CURDIR)/hal/fake $$(addprefix $(CURDIR)/,$$^) -lcmocka -lm -o $(CURDIR)/$$@
$(COV)/test_node_payload_$(1): tests/unit/node/test_node_payload.c firmware/app/sins_node.c $(CAN_GEN) hal/fake/hal_fake.c $(NAV_SRC)
	@mkdir -p $(COV)/$(1)p
	cd $(COV)/$(1)p && $$(CC) $$(CSTD) -O0 -g --coverage $(2) -I$(CURDIR)/firmware/nav -I$(CURDIR)/firmware/proto/gen \
	  -I$(CURDIR)/firmware/app -I$(CURDIR)/hal -I$(CURDIR)/hal/fake $$(addprefix $(CURDIR)/,$$^) -lcmocka -lm -o $(CURDIR)/$$@
endef
$(eval $(call cov_variant,f64,-DSINS_REAL_FLOAT=0))
$(eval $(call cov_variant,f32,-DSINS_REAL_FLOAT=1))
COV_BINS = $(foreach n,$(UNIT_NAMES) test_node test_node_payload,$(COV)/$(n)_f64 $(COV)/$(n)_f32) $(COV)/test_qmath \
           $(COV)/test_q_invariants
$(COV)/test_q_invariants: tests/unit/fixed/test_q_invariants.c $(Q_SRC)
	@mkdir -p $(COV)/qi
	cd $(COV)/qi && $(CC) $(CSTD) -O0 -g --coverage -I$(CURDIR)/firmware/nav \
	  -I$(CURDIR)/firmware/nav/fixed $(addprefix $(CURDIR)/,$^) -lcmocka -lm -o $(CURDIR)/$@
$(COV)/test_qmath: tests/unit/fixed/test_qmath.c $(Q_SRC) $(NAV_SRC)
	@mkdir -p $(COV)/q
	cd $(COV)/q && $(CC) $(CSTD) -O0 -g --coverage -DSINS_REAL_FLOAT=0 -I$(CURDIR)/firmware/nav \
	  -I$(CURDIR)/firmware/nav/fixed $(addprefix $(CURDIR)/,$^) -lcmocka -lm -o $(CURDIR)/$@

coverage: harden-deps  ## line and branch coverage of firmware/ by the unit tests: build/cov/index.html
	@rm -rf $(COV) && $(MAKE) --no-print-directory $(COV_BINS)
	@for t in $(COV_BINS); do $$t >/dev/null 2>&1 || { echo "$$t failed"; exit 1; }; done
	gcovr -r . --object-directory $(COV) --filter 'firmware/' --exclude 'firmware/proto/gen/' \
	  --exclude-unreachable-branches --print-summary --html-details $(COV)/index.html \
	  --fail-under-line 90 --fail-under-branch 80

-include $(shell find $(HOST) $(MCU) -name '*.d' 2>/dev/null)

.SECONDARY:

.PHONY: all help deps venv test unit pytest hil-test gen gen-check lint hil bench bench-hil accuracy calibrate clean \
        mcu mcu-deps mcu-test bench-mcu fuzz fuzz-smoke soak harden-deps sanitize static-analysis coverage \
        mutate unit-bins print-unit-bins

all: $(HOST)/sins_replay $(HOST)/sins_replay_f32 $(HOST)/sins_replay_q $(HOST)/sins_node $(HOST)/sins_node_f32 $(HOST)/canplay  ## replay tools (double, float, fixed point) and CAN nodes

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

UNIT_BINS = $(foreach n,$(UNIT_NAMES) test_node test_node_busload test_node_payload,$(HOST)/$(n)_f64 $(HOST)/$(n)_f32) \
            $(HOST)/test_qmath $(HOST)/test_q_invariants
# The fixed-point core against 128-bit integers, libm and the double core.
$(HOST)/test_qmath: $(HOST)/obj_f64/tests/unit/fixed/test_qmath.o $(HOST)/libsins_q.a $(HOST)/libsins_f64.a
	$(CC) $^ -lcmocka -lm -o $@
# Properties of the fixed core its accuracy tests cannot see (bias, convergence order).
$(HOST)/test_q_invariants: $(HOST)/obj_f64/tests/unit/fixed/test_q_invariants.o $(HOST)/libsins_q.a $(HOST)/libsins_f64.a
	$(CC) $^ -lcmocka -lm -o $@
unit-bins: $(UNIT_BINS)
print-unit-bins:
	@echo $(UNIT_BINS)
unit: deps $(UNIT_BINS)  ## CMocka unit tests (core, Earth, node on the fake HAL), both builds
	@fail=0; for t in $(UNIT_BINS); do \
	  echo "== $$t"; $$t || fail=1; done; exit $$fail

# The curated mutants (tools/mutate/mutants.toml), each in a scratch copy against the unit tests
# and the quick pytest files; not part of `make test` (about half an hour). docs/testing.md.
MUTATE_JOBS ?= 2
mutate: venv all  ## mutation check: the curated one-line mutants must all be killed (slow; not in make test)
	$(PY) tools/mutate/mutate.py -j $(MUTATE_JOBS)

pytest: venv all $(HOST)/libsins_f64.so  ## Python tests (plant, Earth model, replay tool, acceptance)
	$(PY) -m pytest -q tests/py tests/sim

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

FUZZ_SMOKE_SECONDS ?= 15
fuzz-smoke:
	@$(MAKE) --no-print-directory fuzz FUZZ_SECONDS=$(FUZZ_SMOKE_SECONDS)

test: deps venv all unit gen-check lint pytest sanitize fuzz-smoke coverage mcu-test hil-test  ## every test
	@echo "make test: all passed"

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

bench: deps $(HOST)/sins_bench_f64 $(HOST)/sins_bench_f32 $(HOST)/sins_bench_q all  ## ns and instructions per step, steps/s, replay samples/s, each model and build
	@tools/bench.sh $(HOST)

clean:  ## remove build outputs (keeps .venv)
	rm -rf $(BUILD)
