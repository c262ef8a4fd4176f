# mk/host.mk - host builds: the core (double, float, fixed point, checked), replay tools, CAN nodes, unit tests, benchmarks
# (included by the Makefile; `make help` lists the targets).

# Two builds of the same sources: f64 (double) and f32 (float).
define build_variant
$(HOST)/obj_$(1)/%.o: %.c | $(HOST)/obj_$(1)
	@mkdir -p $$(dir $$@)
	$$(CC) $$(CFLAGS_CORE) $(2) $$(DEPFLAGS) -c $$< -o $$@

$(HOST)/libsins_$(1).a: $(patsubst %.c,$(HOST)/obj_$(1)/%.o,$(NAV_SRC))
	$$(AR) rcs $$@ $$^

$(HOST)/obj_$(1):
	@mkdir -p $$@

$(HOST)/test_%_$(1): $(HOST)/obj_$(1)/tests/unit/test_%.o $(HOST)/obj_$(1)/tools/replay/replay_csv.o $(HOST)/libsins_$(1)_chk.a
	$$(CC) $$^ -lcmocka -lm -o $$@

# The same core with its internal invariants checked (SINS_ASSERT), for the unit tests.
$(HOST)/chk_$(1)/%.o: %.c
	@mkdir -p $$(dir $$@)
	$$(CC) $$(CFLAGS_CORE) $(2) -DSINS_ASSERT_ENABLE=1 $$(DEPFLAGS) -c $$< -o $$@
$(HOST)/libsins_$(1)_chk.a: $(patsubst %.c,$(HOST)/chk_$(1)/%.o,$(NAV_SRC))
	$$(AR) rcs $$@ $$^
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
	$(CC) -std=c11 -O2 $(WARN) $< -o $@

# The fixed-point twin of the core (firmware/nav/fixed/): integer only, its own objects (obj_q;
# chk_q: SINS_ASSERT on, for the unit tests). The type-independent policy both cores share
# (firmware/nav/sins_policy.c) is in both libraries.
Q_SRC += firmware/nav/sins_policy.c
$(HOST)/obj_q/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_CORE) -DSINS_REAL_FLOAT=0 $(DEPFLAGS) -c $< -o $@
$(HOST)/chk_q/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_CORE) -DSINS_REAL_FLOAT=0 -DSINS_ASSERT_ENABLE=1 $(DEPFLAGS) -c $< -o $@
$(HOST)/libsins_q.a: $(patsubst %.c,$(HOST)/obj_q/%.o,$(Q_SRC))
	$(AR) rcs $@ $^
$(HOST)/libsins_q_chk.a: $(patsubst %.c,$(HOST)/chk_q/%.o,$(Q_SRC))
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
$(HOST)/test_node_%: $(HOST)/obj_%/tests/unit/node/test_node.o $(call NODE_OBJ,%) $(HOST)/obj_%/hal/fake/hal_fake.o $(HOST)/libsins_%_chk.a
	$(CC) $^ -lcmocka -lm -o $@
# The node's bus-load refusal (INIT_APPLY against node_set_bus).
$(HOST)/test_node_busload_%: $(HOST)/obj_%/tests/unit/node/test_node_busload.o $(call NODE_OBJ,%) $(HOST)/obj_%/hal/fake/hal_fake.o $(HOST)/libsins_%_chk.a
	$(CC) $^ -lcmocka -lm -o $@
# The node's payloads decoded from the DBC and judged against the core (the shorter stem wins).
$(HOST)/test_node_payload_%: $(HOST)/obj_%/tests/unit/node/test_node_payload.o $(call NODE_OBJ,%) $(HOST)/obj_%/hal/fake/hal_fake.o $(HOST)/libsins_%_chk.a
	$(CC) $^ -lcmocka -lm -o $@

$(HOST)/sins_bench_%: $(HOST)/obj_%/tools/bench/sins_bench.o $(HOST)/libsins_%.a
	$(CC) $^ -lm -o $@
# The fixed-point core on the same samples (sins_q_step): tools/bench/sins_bench.c -DSINS_BENCH_Q.
$(HOST)/obj_f64/tools/bench/sins_bench_q.o: tools/bench/sins_bench.c | $(HOST)/obj_f64
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS_CORE) -DSINS_REAL_FLOAT=0 -DSINS_BENCH_Q $(DEPFLAGS) -c $< -o $@
$(HOST)/sins_bench_q: $(HOST)/obj_f64/tools/bench/sins_bench_q.o $(HOST)/libsins_q.a $(HOST)/libsins_f64.a
	$(CC) $^ -lm -o $@

# The template port (hal/template/): compiled with every build so that it keeps to hal_can.h.
TEMPLATE_SRC := hal/template/hal_can_template.c hal/template/hal_time_template.c
$(HOST)/libhal_template.a: $(patsubst %.c,$(HOST)/obj_f64/%.o,$(TEMPLATE_SRC))
	$(AR) rcs $@ $^

# Shared double build of the core, for the Python tests that put it beside outside libraries.
$(HOST)/libsins_f64.so: $(NAV_SRC) $(NAV_HDR)
	@mkdir -p $(HOST)
	$(CC) $(CFLAGS_CORE) -DSINS_REAL_FLOAT=0 -fPIC -shared $(NAV_SRC) -lm -o $@

UNIT_BINS = $(foreach n,$(UNIT_NAMES) test_node test_node_busload test_node_payload,$(HOST)/$(n)_f64 $(HOST)/$(n)_f32) \
            $(addprefix $(HOST)/,$(Q_UNIT_NAMES))
# The fixed-point helpers against 128-bit integers and libm; the whole core against the double core.
$(HOST)/test_qmath: $(HOST)/obj_f64/tests/unit/fixed/test_qmath.o $(HOST)/libsins_q_chk.a $(HOST)/libsins_f64_chk.a
	$(CC) $^ -lcmocka -lm -o $@
$(HOST)/test_q_core: $(HOST)/obj_f64/tests/unit/fixed/test_q_core.o $(HOST)/libsins_q_chk.a $(HOST)/libsins_f64_chk.a
	$(CC) $^ -lcmocka -lm -o $@
# The integer alignment against the double one (sins_q_align.h, issue 14).
$(HOST)/test_q_align: $(HOST)/obj_f64/tests/unit/fixed/test_q_align.o $(HOST)/libsins_q_chk.a $(HOST)/libsins_f64_chk.a
	$(CC) $^ -lcmocka -lm -o $@
# Properties of the fixed core its accuracy tests cannot see (bias, convergence order).
$(HOST)/test_q_invariants: $(HOST)/obj_f64/tests/unit/fixed/test_q_invariants.o $(HOST)/libsins_q_chk.a $(HOST)/libsins_f64_chk.a
	$(CC) $^ -lcmocka -lm -o $@
unit-bins: $(UNIT_BINS)
print-unit-bins:
	@echo $(UNIT_BINS)
unit: host-check $(UNIT_BINS)  ## CMocka unit tests (core, Earth, node on the fake HAL), both builds
	@fail=0; for t in $(UNIT_BINS); do \
	  echo "== $$t"; $$t || fail=1; done; exit $$fail

bench: host-check $(HOST)/sins_bench_f64 $(HOST)/sins_bench_f32 $(HOST)/sins_bench_q all  ## ns and instructions per step, steps/s, replay samples/s, each model and build
	@tools/bench.sh $(HOST)
