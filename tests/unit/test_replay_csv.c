/* test_replay_csv.c - the replay tool's input parsing (lines, numbers, the CSV by column names,
 * the --params lines, the time base) on malformed and edge-case input. */
#define _POSIX_C_SOURCE 200809L /* fmemopen */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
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


/* ---- Lines ---------------------------------------------------------------------------------- */

typedef struct {
    int status;
    char text[64];
} line_t;

/* Reads every line of text (size bytes, NULs allowed) with a buffer of cap bytes. */
static int read_all(const char *text, size_t size, size_t cap, line_t *out, int max)
{
    FILE *f = fmemopen((void *)(uintptr_t)text, size, "r");
    assert_non_null(f);
    char buf[8192];
    assert_true(cap <= sizeof buf);
    int n = 0, r;
    size_t len = 0;
    while (n < max && (r = replay_read_line(f, buf, cap, &len)) != REPLAY_LINE_EOF) {
        assert_int_equal(strlen(buf), len); /* no NUL before len, always terminated */
        assert_true(len < cap);
        out[n].status = r;
        const size_t keep = len < sizeof out[n].text - 1u ? len : sizeof out[n].text - 1u;
        memcpy(out[n].text, buf, keep);
        out[n].text[keep] = '\0';
        ++n;
    }
    fclose(f);
    return n;
}

static void test_lines_of_any_length(void **state)
{
    (void)state;
    static char text[3 * 5000];
    line_t l[8];
    /* a comment far longer than the buffer, then a parameter: one line each, never split */
    size_t n = 0;
    text[n++] = '#';
    memset(text + n, 'x', 5000);
    n += 5000;
    n += (size_t)sprintf(text + n, "H1 = 1e-3\nC1 = 2.8 # note\r\nlast");
    int got = read_all(text, n, 64, l, 8);
    assert_int_equal(got, 3);
    assert_int_equal(l[0].status, REPLAY_LINE_OK);
    assert_string_equal(l[0].text, "");
    assert_string_equal(l[1].text, "C1 = 2.8 ");
    assert_string_equal(l[2].text, "last"); /* a last line without its newline */
    /* data longer than the buffer: refused as one line, the next line intact */
    n = 0;
    memset(text, '1', 100);
    n = 100;
    n += (size_t)sprintf(text + n, "\nok\r\n");
    got = read_all(text, n, 64, l, 8);
    assert_int_equal(got, 2);
    assert_int_equal(l[0].status, REPLAY_LINE_TOO_LONG);
    assert_int_equal(l[1].status, REPLAY_LINE_OK);
    assert_string_equal(l[1].text, "ok");
    /* exactly cap - 1 characters fit */
    memset(text, 'a', 63);
    got = read_all(text, 63, 64, l, 8);
    assert_int_equal(got, 1);
    assert_int_equal(l[0].status, REPLAY_LINE_OK);
}

static void test_nul_bytes_are_refused(void **state)
{
    (void)state;
    static const char text[] = "1,2\0junk\n3,4\n5\0"; /* the last without a newline */
    line_t l[4];
    const int got = read_all(text, sizeof text - 1u, 64, l, 4);
    assert_int_equal(got, 3);
    assert_int_equal(l[0].status, REPLAY_LINE_NUL);
    assert_int_equal(l[1].status, REPLAY_LINE_OK);
    assert_int_equal(l[2].status, REPLAY_LINE_NUL);
    static const char in_comment[] = "1 # a\0b\n";
    assert_int_equal(read_all(in_comment, sizeof in_comment - 1u, 64, l, 4), 1);
    assert_int_equal(l[0].status, REPLAY_LINE_NUL);
}

/* ---- --params lines ------------------------------------------------------------------------- */

static int assign(const char *text, char *key, double *v)
{
    char buf[256];
    snprintf(buf, sizeof buf, "%s", text);
    const char *k = NULL;
    const int r = replay_parse_assignment(buf, &k, v);
    if (r == REPLAY_KV_OK) {
        snprintf(key, 32, "%s", k);
    }
    return r;
}

static void test_params_lines(void **state)
{
    (void)state;
    char key[32];
    double v = 0.0;
    assert_int_equal(assign("  H1 = 0.237 ", key, &v), REPLAY_KV_OK);
    assert_string_equal(key, "H1");
    assert_true(v == 0.237);
    assert_int_equal(assign("Qco3=-0\r", key, &v), REPLAY_KV_OK);
    assert_string_equal(key, "Qco3");
    assert_int_equal(assign(" \t ", key, &v), REPLAY_KV_BLANK);
    static const struct {
        const char *text;
        int code;
    } bad[] = {
        {"H1 garbage = 0.3 0.4 junk", REPLAY_KV_NO_EQUALS},
        {"H1 = 0.3 0.4", REPLAY_KV_BAD_VALUE},
        {"H1 = 0.3junk", REPLAY_KV_BAD_VALUE},
        {"H1 = ", REPLAY_KV_BAD_VALUE},
        {"H1 = nan", REPLAY_KV_BAD_VALUE},
        {"H1 = 1e999", REPLAY_KV_BAD_VALUE},
        {"H1 == 1", REPLAY_KV_BAD_VALUE},
        {"H1 0.3", REPLAY_KV_NO_EQUALS},
        {"H1", REPLAY_KV_NO_EQUALS},
        {"= 0.3", REPLAY_KV_NO_KEY},
        {"1H = 0.3", REPLAY_KV_NO_KEY},
        {"H-1 = 0.3", REPLAY_KV_NO_EQUALS},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        const int r = assign(bad[i].text, key, &v);
        if (r != bad[i].code) {
            fail_msg("'%s': got %d, expected %d", bad[i].text, r, bad[i].code);
        }
        assert_non_null(replay_kv_error(r));
    }
}

/* ---- The CSV by column names ---------------------------------------------------------------- */

static int header(const char *text, replay_header_t *h, char *msg)
{
    char buf[512];
    snprintf(buf, sizeof buf, "%s", text);
    return replay_parse_header(buf, h, msg, 160);
}

static int data_row(const char *text, const replay_header_t *h, double v[REPLAY_NCOL],
                    int *missing, char *msg)
{
    char buf[512];
    snprintf(buf, sizeof buf, "%s", text);
    return replay_parse_data_row(buf, h, v, missing, msg, 160);
}

static void test_header_by_names(void **state)
{
    (void)state;
    replay_header_t h;
    char msg[160];
    assert_int_equal(header("t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z", &h, msg), 1);
    assert_int_equal(h.nfields, 7);
    for (int j = 0; j < REPLAY_NCOL; ++j) {
        assert_int_equal(h.index[j], j);
        assert_true(h.scale[j] == 1.0);
    }
    assert_int_equal(h.t_unit_given, 0);
    assert_int_equal(header("\xef\xbb\xbft,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z", &h, msg), 1);
    assert_int_equal(h.index[0], 0);
    assert_int_equal(header(" x , phi_z[mrad], t [ms],beta_x[deg],beta_y , beta_z,phi_x,phi_y,"
                            "y[whatever]", &h, msg), 1);
    assert_int_equal(h.nfields, 9);
    assert_int_equal(h.index[0], 2);
    assert_int_equal(h.index[6], 1);
    assert_int_equal(h.index[1], 3);
    assert_true(h.scale[0] == 1e-3 && h.scale[6] == 1e-3);
    assert_true(fabs(h.scale[1] * 180.0 - 3.14159265358979323846) < 1e-15);
    assert_int_equal(h.t_unit_given, 1);
    /* the row is read through the same map, units applied; the extras are not parsed */
    double v[REPLAY_NCOL];
    int missing = -1;
    assert_int_equal(data_row("abc,2,1500,90,0,0,0,0,zz", &h, v, &missing, msg), 1);
    assert_int_equal(missing, 0);
    assert_true(v[0] == 1.5 && v[6] == 2e-3);
    assert_true(fabs(v[1] - 3.14159265358979323846 / 2.0) < 1e-15);
    assert_int_equal(data_row("abc, ,1500,,,,,,zz", &h, v, &missing, msg), 1);
    assert_int_equal(missing, 1);
    assert_true(v[0] == 1.5 && v[1] == 0.0);
    static const struct {
        const char *text;
        const char *needle;
    } bad_rows[] = {
        {"abc,2,1500,90,0,0,0,0", "8 fields, the header has 9"},
        {"abc,2,1500,90,0,0,0,0,zz,1", "more than the header's 9 fields"},
        {"abc,2,,90,0,0,0,0,zz", "column 3 (t): empty"},
        {"abc,2,1500,,0,0,0,0,zz", "column 4 (beta_x): empty (a missing sample"},
        {"abc,2,1500,x,0,0,0,0,zz", "column 4 (beta_x): 'x' is not one finite number"},
        {"abc,2,1e308,1,0,0,0,0,zz", NULL}, /* 1e308 ms is finite in s */
        {"abc,2,1500,1e308,0,0,0,0,zz", NULL},
    };
    for (size_t i = 0; i < sizeof bad_rows / sizeof bad_rows[0]; ++i) {
        const int ok = data_row(bad_rows[i].text, &h, v, &missing, msg);
        if (bad_rows[i].needle == NULL) {
            assert_int_equal(ok, 1);
            continue;
        }
        if (ok || strstr(msg, bad_rows[i].needle) == NULL) {
            fail_msg("'%s': ok %d, message '%s'", bad_rows[i].text, ok, msg);
        }
    }
    static const struct {
        const char *text;
        const char *needle;
    } bad_headers[] = {
        {"t,beta_x,beta_y,beta_z,phi_x,phi_y", "no column 'phi_z'"},
        {"t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z,t", "column 8: 't' repeats column 1"},
        {"t[min],beta_x,beta_y,beta_z,phi_x,phi_y,phi_z", "column 1 (t): unknown unit 'min'"},
        {"t,beta_x[ms],beta_y,beta_z,phi_x,phi_y,phi_z", "column 2 (beta_x): unknown unit"},
        {"t,beta_x[rad]x,beta_y,beta_z,phi_x,phi_y,phi_z", "column 2"},
        {"t,beta_x[rad,beta_y,beta_z,phi_x,phi_y,phi_z", "column 2"},
        {"T,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z", "no column 't'"},
        {"", "no column 't'"},
    };
    for (size_t i = 0; i < sizeof bad_headers / sizeof bad_headers[0]; ++i) {
        if (header(bad_headers[i].text, &h, msg) || strstr(msg, bad_headers[i].needle) == NULL) {
            fail_msg("'%s': message '%s'", bad_headers[i].text, msg);
        }
    }
    char wide[4 * REPLAY_MAX_FIELDS + 64];
    size_t n = (size_t)sprintf(wide, "t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z");
    for (int i = 0; i < REPLAY_MAX_FIELDS; ++i) {
        n += (size_t)sprintf(wide + n, ",e");
    }
    char big[sizeof wide];
    memcpy(big, wide, n + 1u);
    assert_int_equal(replay_parse_header(big, &h, msg, sizeof msg), 0);
    assert_non_null(strstr(msg, "more than"));
}

/* ---- The time base -------------------------------------------------------------------------- */

static double stamps[REPLAY_RATE_WINDOW];

/* Stamps of rate hz from t0, rounded to a multiple of q seconds (q = 0: exact). */
static void make_stamps(int n, double t0, double hz, double q)
{
    for (int k = 0; k < n; ++k) {
        const double t = t0 + (double)k / hz;
        stamps[k] = (q > 0.0) ? floor(t / q + 0.5) * q : t;
    }
}

static void test_rate_estimate(void **state)
{
    (void)state;
    /* whole rates, exact and printed with 6 decimals, from a non-zero t0 */
    static const double rates[] = {50.0, 100.0, 400.0, 1000.0, 3000.0, 4000.0, 333.0};
    for (size_t i = 0; i < sizeof rates / sizeof rates[0]; ++i) {
        for (int rounded = 0; rounded < 2; ++rounded) {
            make_stamps(REPLAY_RATE_WINDOW, 12.5, rates[i], rounded ? 1e-6 : 0.0);
            const double dt = replay_estimate_period(stamps, REPLAY_RATE_WINDOW, 0.01);
            if (dt != 1.0 / rates[i]) {
                fail_msg("%g Hz (rounded %d): %.17g", rates[i], rounded, 1.0 / dt);
            }
            for (int k = 0; k < REPLAY_RATE_WINDOW; ++k) {
                assert_true(replay_time_on_slot(stamps[0], dt, k, stamps[k], 0.01));
            }
        }
    }
    /* a rate that is no whole number of Hz: within 1e-6 of it from rounded stamps */
    make_stamps(REPLAY_RATE_WINDOW, 0.0, 1000.0 / 1.2, 1e-6);
    double dt = replay_estimate_period(stamps, REPLAY_RATE_WINDOW, 0.01);
    assert_true(fabs(dt * 1000.0 / 1.2 - 1.0) < 1e-6);
    /* the first step 0.9951 ms of a 1 kHz file: 1 kHz (the first step alone gave 1004.9) */
    make_stamps(300, 0.0, 1000.0, 0.0);
    stamps[1] = 0.9951e-3;
    assert_true(replay_estimate_period(stamps, 300, 0.01) == 1e-3);
    /* a dropped row: the slot is counted, the rate stays */
    make_stamps(21, 0.0, 1000.0, 0.0);
    memmove(&stamps[7], &stamps[8], 13u * sizeof stamps[0]);
    assert_true(replay_estimate_period(stamps, 20, 0.01) == 1e-3);
    assert_false(replay_time_on_slot(stamps[0], 1e-3, 7, stamps[7], 0.01));
    /* a drift after 100 rows does not pull the estimate: the check names the first bad row */
    make_stamps(120, 0.0, 1000.0, 0.0);
    for (int j = 1; j < 20; ++j) {
        stamps[100 + j] = 0.1 + (double)j * 1.009e-3;
    }
    dt = replay_estimate_period(stamps, 120, 0.01);
    assert_true(dt == 1e-3);
    int first_bad = -1;
    for (int k = 0; k < 120 && first_bad < 0; ++k) {
        if (!replay_time_on_slot(stamps[0], dt, k, stamps[k], 0.01)) {
            first_bad = k;
        }
    }
    assert_int_equal(first_bad, 102);
    /* not increasing, too few, non-finite */
    make_stamps(10, 0.0, 1000.0, 0.0);
    assert_true(replay_estimate_period(stamps, 1, 0.01) == 0.0);
    for (int k = 0; k < 10; ++k) {
        stamps[k] = 1.0 - (double)k * 1e-3;
    }
    assert_true(replay_estimate_period(stamps, 10, 0.01) == 0.0);
    assert_false(replay_time_on_slot(0.0, 1e-3, 1, NAN, 0.5));
    assert_false(replay_time_on_slot(0.0, 1e-3, 1, INFINITY, 0.5));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_well_formed_rows),
        cmocka_unit_test(test_malformed_rows_are_rejected),
        cmocka_unit_test(test_parse_double_edges),
        cmocka_unit_test(test_lines_of_any_length),
        cmocka_unit_test(test_nul_bytes_are_refused),
        cmocka_unit_test(test_params_lines),
        cmocka_unit_test(test_header_by_names),
        cmocka_unit_test(test_rate_estimate),
    };
    return cmocka_run_group_tests_name("replay_csv", tests, NULL, NULL);
}
