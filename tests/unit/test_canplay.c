/* test_canplay.c - canplay's schedule size check and its bus-log records (tools/hil): a
 * schedule with trailing bytes is refused, an extended ID is never recorded as a standard one. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "../../tools/hil/canplay_fmt.h"

static void test_schedule_size(void **state)
{
    (void)state;
    assert_int_equal(sizeof(struct canplay_entry), 20); /* sim/hil_bus.py _ENTRY */
    assert_int_equal(sizeof(struct canplay_rec), 24);
    assert_int_equal(canplay_entries(0), 0);
    assert_int_equal(canplay_entries(20), 1);
    assert_int_equal(canplay_entries(20 * 1000), 1000);
    for (long extra = 1; extra < 20; ++extra) { /* the old player dropped these silently */
        assert_int_equal(canplay_entries(20 * 3 + extra), -1);
    }
    assert_int_equal(canplay_entries(-1), -1);
}

static void test_extended_ids_stay_extended(void **state)
{
    (void)state;
    /* a 29-bit ID whose low 11 bits equal a standard sensor ID (0x080) */
    const canid_t ext = CAN_EFF_FLAG | 0x12345080u;
    assert_true(canplay_rec_id(ext) != 0x080u);
    assert_int_equal(canplay_rec_id(ext), CAN_EFF_FLAG | 0x12345080u);
    assert_int_equal(canplay_rec_id(0x080u), 0x080u);
    assert_int_equal(canplay_rec_id(CAN_EFF_FLAG | 0x080u), CAN_EFF_FLAG | 0x080u);
    assert_int_equal(canplay_rec_id(CAN_RTR_FLAG | 0x123u), CAN_RTR_FLAG | 0x123u);
    assert_true(canplay_rec_id(CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_EFF_MASK) != CANPLAY_MARKER_ID);
}

static void test_candump_lines(void **state)
{
    (void)state;
    struct canplay_rec e;
    memset(&e, 0, sizeof e);
    e.t_ns = 1700000000123456789LL;
    e.dlc = 3;
    e.data[0] = 0xDE;
    e.data[1] = 0xAD;
    e.data[2] = 0x01;
    char line[96];
    e.id = 0x080u;
    canplay_candump_line(line, sizeof line, &e, "vcan0");
    assert_string_equal(line, "(1700000000.123456) vcan0 080#DEAD01");
    e.id = canplay_rec_id(CAN_EFF_FLAG | 0x12345080u);
    canplay_candump_line(line, sizeof line, &e, "vcan0");
    assert_string_equal(line, "(1700000000.123456) vcan0 12345080#DEAD01");
    e.id = canplay_rec_id(CAN_EFF_FLAG | 0x080u); /* extended, even with a small value */
    canplay_candump_line(line, sizeof line, &e, "vcan0");
    assert_string_equal(line, "(1700000000.123456) vcan0 00000080#DEAD01");
    e.id = canplay_rec_id(CAN_RTR_FLAG | 0x7FFu);
    canplay_candump_line(line, sizeof line, &e, "can0");
    assert_string_equal(line, "(1700000000.123456) can0 7FF#R");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_schedule_size),
        cmocka_unit_test(test_extended_ids_stay_extended),
        cmocka_unit_test(test_candump_lines),
    };
    return cmocka_run_group_tests_name("canplay", tests, NULL, NULL);
}
