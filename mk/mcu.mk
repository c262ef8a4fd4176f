# mk/mcu.mk - the Cortex-M4F node image and the cores in QEMU (M4F, M3)
# (included by the Makefile; `make help` lists the targets).

# ---- MCU: Cortex-M4F (STM32F405, bxCAN) node image, and the core in QEMU's mps2-an386 ----------
MCU      := $(BUILD)/mcu
ARM_CC   := arm-none-eabi-gcc
MCU_ARCH := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
MCU_OPT  ?= -O3 -fno-math-errno -fconserve-stack  # -O3: 3.3k instead of 4.4k instructions (-O2) per dynamic step
MCU_CFLAGS = $(CSTD) $(MCU_OPT) -g $(WARN) $(MCU_ARCH) -DSINS_REAL_FLOAT=1 -ffunction-sections \
             -fdata-sections -fstack-usage -fcallgraph-info=su $(INC) -Ihal/stm32f4
MCU_NODE_SRC := $(NAV_SRC) firmware/app/sins_node.c firmware/app/main_mcu.c $(CAN_GEN) \
                $(wildcard hal/stm32f4/*.c) $(wildcard hal/stm32f4/bsp/*.c)
MCU_TEST_SRC := $(NAV_SRC) tests/mcu/mcu_replay.c tests/mcu/startup_mps2.c
MCU_DEPS := gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm

# Flash: the code a navigation step runs (MCU_HOT) at MCU_OPT (-O3: speed), the rest of the
# image (alignment, node, protocol, HAL, start-up: per command or per frame) at -Os.
MCU_HOT := firmware/nav/sins.c firmware/nav/sins_inversion.c firmware/nav/sins_math.c \
           firmware/nav/sins_earth.c firmware/nav/sins_policy.c
MCU_COLD_OPT ?= -Os -fno-math-errno -fconserve-stack
$(MCU)/node/%.o: %.c
	@mkdir -p $(dir $@)
	$(ARM_CC) $(MCU_CFLAGS) $(if $(filter $<,$(MCU_HOT)),,$(MCU_COLD_OPT)) $(DEPFLAGS) -c $< -o $@
$(MCU)/test/%.o: %.c $(MCU)/vector.h
	@mkdir -p $(dir $@)
	$(ARM_CC) $(MCU_CFLAGS) -I$(MCU) $(DEPFLAGS) -c $< -o $@

$(MCU)/vector.h: sim/mcu_vector.py $(VENV)/.stamp
	@mkdir -p $(MCU)
	$(PY) -m sim.mcu_vector $@ --scenario maneuver --seconds 5

# The node image: no heap, no stdio (tests/mcu/test_mcu.py checks the image).
$(MCU)/sins_node_stm32f4.elf: $(patsubst %.c,$(MCU)/node/%.o,$(MCU_NODE_SRC)) hal/stm32f4/bsp/stm32f405.ld
	$(ARM_CC) $(MCU_ARCH) -nostartfiles --specs=nano.specs -T hal/stm32f4/bsp/stm32f405.ld \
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
            $(INC) -I$(MCU)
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
# The integer alignment over a rest vector (its own vector.h in $(MCU)/rest), target and host.
$(MCU)/rest/vector.h: sim/mcu_vector.py $(VENV)/.stamp
	@mkdir -p $(MCU)/rest
	$(PY) -m sim.mcu_vector $@ --scenario rest --seconds 10 --rate 1000
$(MCU)/m3q/tests/mcu/mcu_align_q.o: tests/mcu/mcu_align_q.c $(MCU)/rest/vector.h
	@mkdir -p $(dir $@)
	$(ARM_CC) $(CSTD) $(MCU_OPT) -g $(WARN) $(M3_ARCH) -ffunction-sections -fdata-sections \
	  $(INC) -I$(MCU)/rest $(DEPFLAGS) -c $< -o $@
$(MCU)/mcu_align_q_m3.elf: $(M3Q_OBJ) $(MCU)/m3q/tests/mcu/mcu_align_q.o $(MCU)/m3q/tests/mcu/startup_mps2.o
	$(M3_LINK) -Wl,-Map=$(MCU)/mcu_align_q_m3.map $^ -o $@
$(MCU)/mcu_align_q_host: tests/mcu/mcu_align_q.c $(HOST)/libsins_q.a $(MCU)/rest/vector.h
	$(CC) $(CFLAGS_CORE) -I$(MCU)/rest $< $(HOST)/libsins_q.a -o $@
M3_IMAGES := $(MCU)/mcu_replay_q_m3.elf $(MCU)/mcu_replay_f32soft_m3.elf $(MCU)/mcu_replay_q_host \
             $(MCU)/mcu_align_q_m3.elf $(MCU)/mcu_align_q_host

mcu-deps:
	@tools/deps.sh $(MCU_DEPS)
mcu-check:
	@tools/deps.sh --check $(MCU_DEPS)

mcu: mcu-check venv  ## Cortex-M4F node image: build/mcu/*.elf .bin .map, size and stack reports
	@$(MAKE) --no-print-directory $(MCU)/sins_node_stm32f4.elf
	@$(PY) tools/mcu/report.py --elf $(MCU)/sins_node_stm32f4.elf --obj-dir $(MCU)/node \
	  --roots main,CAN1_RX0_IRQHandler,CAN1_TX_IRQHandler,TIM2_IRQHandler | tee $(MCU)/report.txt

mcu-test: mcu  ## the cores in QEMU (M4F float, M3 fixed point and soft float) against the host; image checks, budgets
	@$(MAKE) --no-print-directory $(MCU)/mcu_replay.elf $(MCU)/mcu_replay_host $(M3_IMAGES)
	$(PY) -m pytest -q tests/mcu

bench-mcu: mcu  ## instructions per step: Cortex-M4F float; Cortex-M3 fixed point vs soft float; flash, RAM, stack
	@$(MAKE) --no-print-directory $(MCU)/mcu_replay.elf $(M3_IMAGES)
	@$(PY) tools/mcu/bench.py
