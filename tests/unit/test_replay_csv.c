/* test_replay_csv.c - the replay tool's CSV field parser on malformed and edge-case rows. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "../../tools/replay/replay_csv.h"

static int parse(const char *text, double *vals, int n)
{
    char buf[256];
    strncpy(buf, text, sizeof buf - 1);
    buf[sizeof buf - 1] = '\0';
    return replay_parse_row(buf, vals, n);
}

static void test_well_formed_rows(void **state)
{
    (void)state;
    double v[7];
    assert_int_equal(parse("0.001,1e-3,-2.5,0,3,4,5\n", v, 7), 7);
    assert_true(v[0] == 0.001 && v[1] == 1e-3 && v[2] == -2.5 && v[6] == 5.0);
    assert_int_equal(parse(" 1 , 2 ,3,4,5,6,7\r\n", v, 7), 7);
    assert_true(v[0] == 1.0 && v[1] == 2.0);
}

static void test_malformed_rows_are_rejected(void **state)
{
    (void)state;
    static const char *const bad[] = {
        "",                      /* empty line */
        "1,2,3,4,5,6",           /* too few fields */
        "1,2,3,4,5,6,7,8",       /* too many fields */
        "1,2,,4,5,6,7",          /* empty field */
        "1,2,x,4,5,6,7",         /* not a number */
        "1,2,3abc,4,5,6,7",      /* trailing garbage */
        "1,2,nan,4,5,6,7",       /* not finite */
        "1,2,inf,4,5,6,7",
        "1,2,1e999,4,5,6,7",     /* overflows */
        "1,2,3,4,5,6,7,",        /* trailing comma */
        "1;2;3;4;5;6;7",         /* wrong separator */
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        double v[7];
        if (parse(bad[i], v, 7) != -1) {
            fail_msg("accepted malformed row '%s'", bad[i]);
        }
    }
}

static void test_parse_double_edges(void **state)
{
    (void)state;
    double x = 0;
    assert_int_equal(replay_parse_double("  -0.5e-3 \n", &x), 1);
    assert_true(x == -0.5e-3);
    assert_int_equal(replay_parse_double("0x10", &x), 1); /* strtod accepts hex floats */
    assert_true(x == 16.0);
    assert_int_equal(replay_parse_double("- 1", &x), 0);
    assert_int_equal(replay_parse_double("1 2", &x), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_well_formed_rows),
        cmocka_unit_test(test_malformed_rows_are_rejected),
        cmocka_unit_test(test_parse_double_edges),
    };
    return cmocka_run_group_tests_name("replay_csv", tests, NULL, NULL);
}
