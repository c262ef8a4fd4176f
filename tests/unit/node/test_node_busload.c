/* test_node_busload.c - INIT_APPLY refuses a real-time configuration the bus cannot carry
 * (sins_node.h, node_set_bus), against the load computed independently in double. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "hal_fake.h"
#include "sins_can.h"
#include "sins_node.h"
#include "test_node_util.h"

static sins_node_t node;

/* Sends CMD and returns the result of its CMD_ACK (99: none). */
static int cmd(uint8_t c) { return node_cmd_ack(&node, c, 0u); }

/* INIT_OPT with the defaults but for rate, real time and decimation. */
static void init_opt(uint16_t rate_hz, int realtime, uint8_t decimate)
{
    uint8_t d[8] = {0};
    const struct sins_can_init_opt_t o = {0, rate_hz, 2u, 1u, 1u, (uint8_t)realtime, decimate};
    (void)sins_can_init_opt_pack(d, &o, 8);
    const hal_can_frame_t f = frame8(SINS_CAN_INIT_OPT_FRAME_ID, d);
    node_on_frame(&node, &f, 0u);
}

static int setup(void **state)
{
    (void)state;
    hal_fake_reset();
    node_init(&node);
    return 0;
}

/* Worst-case load in %, from first principles: 8-byte classic frame with an 11-bit ID is
 * 1+11+1+1+1+4+64+15 = 98 stuffable bits (24 stuff bits at most, one per 4 after the first)
 * + 13 fixed (CRC delimiter, ACK 2, EOF 7, IFS 3); 2 sensor frames a sample, 10 NAV frames a
 * set, 3 HEALTH frames (A, B, C) every 100 sets. */
static double load_pct(double rate_hz, double decimate, double bitrate)
{
    const double bits = 98.0 + floor((98.0 - 1.0) / 4.0) + 13.0;
    const double sets = rate_hz / decimate;
    return 100.0 * bits * (2.0 * rate_hz + 10.0 * sets + 3.0 * sets / 100.0) / bitrate;
}

static void test_full_set_at_1khz_is_refused_on_1mbit(void **state)
{
    (void)state;
    assert_true(load_pct(1000.0, 1.0, 1e6) > 160.0); /* the case: 162 % */
    node_set_bus(&node, 1000000u, 100u);
    init_opt(1000, 1, 1);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_E_BUS_LOAD);
    assert_int_equal(node.configured, 0);
    assert_int_equal(node.c.refused, 1u);
    assert_int_equal(cmd(NODE_CMD_START), NODE_E_NOT_READY); /* nothing was applied */
    init_opt(1000, 1, 2); /* every second set: 95 % */
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    assert_int_equal(node.decimate, 2u);
    node_set_bus(&node, 1000000u, 80u);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_E_BUS_LOAD); /* over an 80 % budget */
    assert_int_equal(node.decimate, 2u); /* the last applied configuration stays */
    init_opt(1000, 1, 5);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK); /* 54 % */
    assert_int_equal(cmd(NODE_CMD_START), NODE_OK);
}

static void test_lockstep_and_unlimited_bus_are_not_refused(void **state)
{
    (void)state;
    init_opt(4000, 1, 1); /* node_init: no bus configured, no limit */
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    node_set_bus(&node, 500000u, 50u);
    init_opt(4000, 0, 1); /* lockstep: the plant waits for each set */
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_OK);
    init_opt(4000, 1, 1);
    assert_int_equal(cmd(NODE_CMD_INIT_APPLY), NODE_E_BUS_LOAD);
}

/* Every rate x decimation x bus x budget of the table in docs/can.md: refused exactly when the
 * load computed in double exceeds the budget (cases within 1e-9 of the boundary skipped). */
static void test_refusal_matches_the_load_everywhere(void **state)
{
    (void)state;
    static const uint16_t rates[] = {50, 100, 200, 250, 400, 500, 1000, 2000, 4000};
    static const uint8_t decs[] = {1, 2, 3, 4, 5, 10, 20, 50, 100, 255};
    static const uint32_t buses[] = {125000u, 250000u, 500000u, 1000000u};
    static const uint32_t budgets[] = {30u, 50u, 70u, 80u, 100u};
    int refused = 0, applied = 0;
    for (size_t r = 0; r < sizeof rates / sizeof rates[0]; ++r) {
        for (size_t d = 0; d < sizeof decs / sizeof decs[0]; ++d) {
            for (size_t b = 0; b < sizeof buses / sizeof buses[0]; ++b) {
                for (size_t m = 0; m < sizeof budgets / sizeof budgets[0]; ++m) {
                    const double pct = load_pct(rates[r], decs[d], (double)buses[b]);
                    if (fabs(pct - (double)budgets[m]) < 1e-9 * pct) {
                        continue;
                    }
                    node_set_bus(&node, buses[b], budgets[m]);
                    init_opt(rates[r], 1, decs[d]);
                    const int res = cmd(NODE_CMD_INIT_APPLY);
                    assert_int_equal(res, pct > (double)budgets[m] ? NODE_E_BUS_LOAD : NODE_OK);
                    refused += (res == NODE_E_BUS_LOAD);
                    applied += (res == NODE_OK);
                }
            }
        }
    }
    assert_true(refused > 100 && applied > 100); /* both sides of the boundary were reached */
}

/* The DBC's value tables (generated _CHOICE macros) name the node's own codes. */
static void test_value_tables_match_the_node(void **state)
{
    (void)state;
    assert_int_equal(SINS_CAN_CMD_COMMAND_START_CHOICE, NODE_CMD_START);
    assert_int_equal(SINS_CAN_CMD_COMMAND_STOP_CHOICE, NODE_CMD_STOP);
    assert_int_equal(SINS_CAN_CMD_COMMAND_RESET_CHOICE, NODE_CMD_RESET);
    assert_int_equal(SINS_CAN_CMD_COMMAND_INIT_APPLY_CHOICE, NODE_CMD_INIT_APPLY);
    assert_int_equal(SINS_CAN_CMD_ACK_ACK_COMMAND_INIT_FRAME_CHOICE, NODE_CMD_INIT_FRAME);
    assert_int_equal(SINS_CAN_CMD_ACK_ACK_RESULT_OK_CHOICE, NODE_OK);
    assert_int_equal(SINS_CAN_CMD_ACK_ACK_RESULT_E_CONFIG_CHOICE, NODE_E_CONFIG);
    assert_int_equal(SINS_CAN_CMD_ACK_ACK_RESULT_E_REFUSED_CHOICE, NODE_E_REFUSED);
    assert_int_equal(SINS_CAN_CMD_ACK_ACK_RESULT_E_NOT_READY_CHOICE, NODE_E_NOT_READY);
    assert_int_equal(SINS_CAN_CMD_ACK_ACK_RESULT_E_UNKNOWN_CHOICE, NODE_E_UNKNOWN);
    assert_int_equal(SINS_CAN_CMD_ACK_ACK_RESULT_E_BUS_LOAD_CHOICE, NODE_E_BUS_LOAD);
    assert_int_equal(SINS_CAN_CMD_ACK_ACK_MODE_NAVIGATING_CHOICE, NODE_NAVIGATING);
    assert_int_equal(SINS_CAN_NAV_STATUS_NAV_MODE_STANDBY_CHOICE, NODE_STANDBY);
    assert_int_equal(SINS_CAN_INIT_OPT_INIT_MODEL_LINEAR_CHOICE, SINS_MODEL_LINEAR);
    assert_int_equal(SINS_CAN_INIT_OPT_INIT_MODEL_STATIC_CHOICE, SINS_MODEL_STATIC);
    assert_int_equal(SINS_CAN_INIT_OPT_INIT_MODEL_DYNAMIC_CHOICE, SINS_MODEL_DYNAMIC);
    assert_int_equal(SINS_CAN_NODE_EVENT_EVENT_CODE_SAMPLE_MISSING_CHOICE, NODE_EVENT_MISSING);
    assert_int_equal(SINS_CAN_NODE_EVENT_EVENT_CODE_FRAME_LATE_CHOICE, NODE_EVENT_LATE);
    assert_int_equal(SINS_CAN_NODE_EVENT_EVENT_CODE_OVERRUN_CHOICE, NODE_EVENT_OVERRUN);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_full_set_at_1khz_is_refused_on_1mbit, setup),
        cmocka_unit_test_setup(test_lockstep_and_unlimited_bus_are_not_refused, setup),
        cmocka_unit_test_setup(test_refusal_matches_the_load_everywhere, setup),
        cmocka_unit_test(test_value_tables_match_the_node),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
