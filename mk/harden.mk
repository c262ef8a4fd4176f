# mk/harden.mk - hardening: fuzzing, sanitizers, static analysis, coverage, mutation
# (included by the Makefile; `make help` lists the targets).

# ---- Hardening: fuzzing (libFuzzer), sanitizers, static analysis, coverage ---------------------
FUZZ    := $(BUILD)/fuzz
CLANG   ?= clang
FUZZ_SECONDS ?= 60
FUZZ_CFLAGS = $(CSTD) -g -O1 $(WARN) -DSINS_ASSERT_ENABLE=1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
              $(INC_HOST)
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
	$(CLANG) $(FUZZ_CFLAGS) $^ -o $@
$(FUZZ)/fuzz_replay_csv: tests/fuzz/fuzz_replay_csv.c tools/replay/replay_csv.c
	@mkdir -p $(FUZZ)
	$(CLANG) $(FUZZ_CFLAGS) $^ -lm -o $@

harden-deps:
	@tools/deps.sh $(HARDEN_DEPS)
harden-check:
	@tools/deps.sh --check $(HARDEN_DEPS)

fuzz: harden-check  ## run every fuzz target FUZZ_SECONDS (default 60) from its committed seeds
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
SAN_FLAGS := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -O1 -g \
             -DSINS_ASSERT_ENABLE=1
define san_variant
$(SAN)/test_%_$(1): tests/unit/test_%.c tools/replay/replay_csv.c $(NAV_SRC)
	@mkdir -p $(SAN)
	$$(CC) $$(CSTD) $$(WARN) $$(SAN_FLAGS) $(2) $(INC_HOST) $$^ -lcmocka -lm -o $$@
$(SAN)/test_node_$(1): tests/unit/node/test_node.c firmware/app/sins_node.c $(CAN_GEN) hal/fake/hal_fake.c $(NAV_SRC)
	@mkdir -p $(SAN)
	$$(CC) $$(CSTD) $$(WARN) $$(SAN_FLAGS) $(2) $(INC_HOST) $$^ -lcmocka -lm -o $$@
$(SAN)/test_node_payload_$(1): tests/unit/node/test_node_payload.c firmware/app/sins_node.c $(CAN_GEN) hal/fake/hal_fake.c $(NAV_SRC)
	@mkdir -p $(SAN)
	$$(CC) $$(CSTD) $$(WARN) $$(SAN_FLAGS) $(2) $(INC_HOST) $$^ -lcmocka -lm -o $$@
$(SAN)/sins_replay_$(1): tools/replay/sins_replay.c tools/replay/replay_csv.c tools/replay/replay_core_real.c $(NAV_SRC)
	@mkdir -p $(SAN)
	$$(CC) $$(CSTD) $$(WARN) $$(SAN_FLAGS) $(2) $(INC_HOST) $$^ -lm -o $$@
endef
$(eval $(call san_variant,f64,-DSINS_REAL_FLOAT=0))
$(eval $(call san_variant,f32,-DSINS_REAL_FLOAT=1))
SAN_BINS = $(foreach n,$(UNIT_NAMES) test_node test_node_payload,$(SAN)/$(n)_f64 $(SAN)/$(n)_f32) \
           $(addprefix $(SAN)/,$(Q_UNIT_NAMES))
$(SAN)/test_q_invariants: tests/unit/fixed/test_q_invariants.c $(Q_SRC)
	@mkdir -p $(SAN)
	$(CC) $(CSTD) $(WARN) $(SAN_FLAGS) $(INC_HOST) $^ -lcmocka -lm -o $@
$(SAN)/test_q%: tests/unit/fixed/test_q%.c $(Q_SRC) $(NAV_SRC)
	@mkdir -p $(SAN)
	$(CC) $(CSTD) $(WARN) $(SAN_FLAGS) -DSINS_REAL_FLOAT=0 $(INC_HOST) $^ -lcmocka -lm -o $@
$(SAN)/sins_replay_q: tools/replay/sins_replay.c tools/replay/replay_csv.c tools/replay/replay_core_q.c $(Q_SRC) $(NAV_SRC)
	@mkdir -p $(SAN)
	$(CC) $(CSTD) $(WARN) $(SAN_FLAGS) -DSINS_REAL_FLOAT=0 $(INC_HOST) $^ -lm -o $@

sanitize: host-check venv  ## unit tests and the replay tool under ASan + UBSan, both builds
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
          $(TEMPLATE_SRC) \
          tools/replay/sins_replay.c tools/replay/replay_csv.c tools/replay/replay_core_real.c \
          tools/replay/replay_core_q.c $(Q_SRC) tools/hil/canplay.c
static-analysis: harden-check mcu-check  ## cppcheck and clang-tidy on the C sources (both must be clean)
	cppcheck --quiet --std=c11 --enable=warning,style,performance,portability --inline-suppr \
	  --error-exitcode=1 --suppressions-list=tools/lint/cppcheck-suppressions.txt \
	  $(INC_HOST) \
	  -DSINS_REAL_FLOAT=0 $(LINT_C)
	cppcheck --quiet --std=c11 --enable=warning,portability --error-exitcode=1 \
	  --suppressions-list=tools/lint/cppcheck-suppressions.txt $(INC) -DSINS_REAL_FLOAT=1 $(NAV_SRC)
	clang-tidy --quiet --config-file=tools/lint/clang-tidy.yaml $(LINT_C) -- $(CSTD) \
	  $(INC_HOST) -DSINS_REAL_FLOAT=0
	@# the MCU port, parsed for the Cortex-M4F (waivers: tools/lint/README.md)
	cppcheck --quiet --std=c11 --enable=warning,style,performance,portability --error-exitcode=1 \
	  --suppressions-list=tools/lint/cppcheck-suppressions.txt --suppress=comparePointers \
	  --suppress=knownConditionTrueFalse:hal/stm32f4/hal_time_tim2.c --suppress=badBitmaskCheck \
	  $(INC) -Ihal/stm32f4 hal/stm32f4/*.c hal/stm32f4/bsp/*.c
	clang-tidy --quiet --config-file=tools/lint/clang-tidy.yaml --checks=-performance-no-int-to-ptr \
	  hal/stm32f4/*.c hal/stm32f4/bsp/*.c tests/mcu/startup_mps2.c -- $(CSTD) --target=thumbv7em-none-eabihf \
	  -mfloat-abi=hard -mfpu=fpv4-sp-d16 -isystem /usr/lib/arm-none-eabi/include $(INC) \
	  -Ihal/stm32f4 -DSINS_REAL_FLOAT=1

# Coverage of firmware/ by the unit tests (gcc --coverage), reported by gcovr.
COV := $(BUILD)/cov
INC_COV := $(addprefix -I$(CURDIR)/,$(INC_DIRS) hal/fake tools/replay)
define cov_variant
$(COV)/test_%_$(1): tests/unit/test_%.c tools/replay/replay_csv.c $(NAV_SRC)
	@mkdir -p $(COV)/$(1)
	cd $(COV)/$(1) && $$(CC) $$(CSTD) -O0 -g --coverage $(2) $(INC_COV) \
	  $$(addprefix $(CURDIR)/,$$^) -lcmocka -lm -o $(CURDIR)/$$@
$(COV)/test_node_$(1): tests/unit/node/test_node.c firmware/app/sins_node.c $(CAN_GEN) hal/fake/hal_fake.c $(NAV_SRC)
	@mkdir -p $(COV)/$(1)n
	cd $(COV)/$(1)n && $$(CC) $$(CSTD) -O0 -g --coverage $(2) $(INC_COV) $$(addprefix $(CURDIR)/,$$^) -lcmocka -lm -o $(CURDIR)/$$@
$(COV)/test_node_payload_$(1): tests/unit/node/test_node_payload.c firmware/app/sins_node.c $(CAN_GEN) hal/fake/hal_fake.c $(NAV_SRC)
	@mkdir -p $(COV)/$(1)p
	cd $(COV)/$(1)p && $$(CC) $$(CSTD) -O0 -g --coverage $(2) $(INC_COV) $$(addprefix $(CURDIR)/,$$^) -lcmocka -lm -o $(CURDIR)/$$@
endef
$(eval $(call cov_variant,f64,-DSINS_REAL_FLOAT=0))
$(eval $(call cov_variant,f32,-DSINS_REAL_FLOAT=1))
COV_BINS = $(foreach n,$(UNIT_NAMES) test_node test_node_payload,$(COV)/$(n)_f64 $(COV)/$(n)_f32) \
           $(addprefix $(COV)/,$(Q_UNIT_NAMES))
$(COV)/test_q_invariants: tests/unit/fixed/test_q_invariants.c $(Q_SRC)
	@mkdir -p $(COV)/qi
	cd $(COV)/qi && $(CC) $(CSTD) -O0 -g --coverage $(INC_COV) $(addprefix $(CURDIR)/,$^) -lcmocka -lm -o $(CURDIR)/$@
$(COV)/test_q%: tests/unit/fixed/test_q%.c $(Q_SRC) $(NAV_SRC)
	@mkdir -p $(COV)/q$*
	cd $(COV)/q$* && $(CC) $(CSTD) -O0 -g --coverage -DSINS_REAL_FLOAT=0 $(INC_COV) $(addprefix $(CURDIR)/,$^) -lcmocka -lm -o $(CURDIR)/$@

coverage: harden-check  ## line and branch coverage of firmware/ by the unit tests: build/cov/index.html
	@rm -rf $(COV) && $(MAKE) --no-print-directory $(COV_BINS)
	@for t in $(COV_BINS); do $$t >/dev/null 2>&1 || { echo "$$t failed"; exit 1; }; done
	gcovr -r . --object-directory $(COV) --filter 'firmware/' --exclude 'firmware/proto/gen/' \
	  --exclude-unreachable-branches --print-summary --html-details $(COV)/index.html \
	  --fail-under-line 90 --fail-under-branch 80

FUZZ_SMOKE_SECONDS ?= 15
fuzz-smoke:
	@$(MAKE) --no-print-directory fuzz FUZZ_SECONDS=$(FUZZ_SMOKE_SECONDS)

# The curated mutants (tools/mutate/mutants.toml), each in a scratch copy against the unit tests
# and the quick pytest files; not part of `make test` (about half an hour). docs/testing.md.
MUTATE_JOBS ?= 2
mutate: venv all  ## mutation check: the curated one-line mutants must all be killed (slow; not in make test)
	$(PY) tools/mutate/mutate.py -j $(MUTATE_JOBS)
