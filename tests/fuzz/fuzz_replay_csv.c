/*
 * fuzz_replay_csv.c - libFuzzer target: the replay tool's input parsing on any bytes: the number
 * and row parsers on the first line, then the whole input as a file through the line reader
 * (lines of any length, NULs, comments), each line as a --params assignment, the first as a
 * header by column names and the rest as data rows against it, and the time base from the rows
 * accepted. Checked: a row accepted has exactly the field count asked and only finite values;
 * a number accepted is finite and re-parses from its own printed form; a line read holds no
 * NUL and fits its buffer; an assignment accepted has a name and a finite value; a header
 * accepted maps the seven columns to distinct fields with positive units; a data row accepted
 * is finite; a period estimated is 0 or positive and finite.
 */
#define _POSIX_C_SOURCE 200809L /* fmemopen */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "replay_csv.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void check_number_and_rows(const uint8_t *data, size_t size)
{
    char line[512];
    const size_t n = size < sizeof line - 1u ? size : sizeof line - 1u;
    memcpy(line, data, n);
    line[n] = '\0';
    double v;
    if (replay_parse_double(line, &v)) {
        if (!isfinite(v)) {
            abort();
        }
        char buf[64];
        snprintf(buf, sizeof buf, "%.17g", v);
        double w;
        if (!replay_parse_double(buf, &w) || w != v) {
            abort();
        }
    }
    for (int fields = 1; fields <= 7; fields += 6) {
        char copy[512];
        memcpy(copy, line, n + 1u);
        double vals[7];
        const int got = replay_parse_row(copy, vals, fields);
        if (got != -1 && got != fields) {
            abort();
        }
        for (int i = 0; got == fields && i < fields; ++i) {
            if (!isfinite(vals[i])) {
                abort();
            }
        }
    }
}

static int is_name_char(char c)
{
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
}

static void check_assignment(const char *line)
{
    char copy[4096];
    snprintf(copy, sizeof copy, "%s", line);
    const char *key = NULL;
    double v = 0.0;
    const int r = replay_parse_assignment(copy, &key, &v);
    if (r == REPLAY_KV_OK) {
        if (key == NULL || key[0] == '\0' || (key[0] >= '0' && key[0] <= '9') || !isfinite(v)) {
            abort();
        }
        for (const char *p = key; *p != '\0'; ++p) {
            if (!is_name_char(*p)) {
                abort();
            }
        }
    } else if (r != REPLAY_KV_BLANK && replay_kv_error(r) == NULL) {
        abort();
    }
}

static double t_rows[REPLAY_RATE_WINDOW];

static void check_file(const uint8_t *data, size_t size, size_t cap)
{
    if (size == 0u) {
        return;
    }
    FILE *f = fmemopen((void *)(uintptr_t)data, size, "r");
    if (f == NULL) {
        return;
    }
    static char line[4096];
    replay_header_t h;
    int have_header = 0, nt = 0, r;
    size_t len = 0;
    char msg[320];
    for (int lines = 0; lines < 4096 && (r = replay_read_line(f, line, cap, &len)) != REPLAY_LINE_EOF;
         ++lines) {
        if (len >= cap || strlen(line) != len
            || (r != REPLAY_LINE_OK && r != REPLAY_LINE_TOO_LONG && r != REPLAY_LINE_NUL)) {
            abort();
        }
        if (r != REPLAY_LINE_OK) {
            continue;
        }
        check_assignment(line);
        if (!have_header) {
            have_header = replay_parse_header(line, &h, msg, sizeof msg);
            if (have_header) {
                for (int j = 0; j < REPLAY_NCOL; ++j) {
                    if (h.index[j] < 0 || h.index[j] >= h.nfields || !(h.scale[j] > 0.0)) {
                        abort();
                    }
                    for (int i = 0; i < j; ++i) {
                        if (h.index[i] == h.index[j]) {
                            abort();
                        }
                    }
                }
            }
            continue;
        }
        double v[REPLAY_NCOL];
        int missing = -1;
        msg[0] = '\0';
        if (replay_parse_data_row(line, &h, v, &missing, msg, sizeof msg)) {
            for (int j = 0; j < REPLAY_NCOL; ++j) {
                if (!isfinite(v[j]) || (missing && j > 0 && v[j] != 0.0)) {
                    abort();
                }
            }
            if (missing != 0 && missing != 1) {
                abort();
            }
            if (nt < REPLAY_RATE_WINDOW) {
                t_rows[nt++] = v[0];
            }
        } else if (msg[0] == '\0') {
            abort();
        }
    }
    fclose(f);
    const double dt = replay_estimate_period(t_rows, nt, 0.01);
    if (!(dt == 0.0 || (dt > 0.0 && isfinite(dt)))) {
        abort();
    }
    for (int k = 0; dt > 0.0 && k < nt; ++k) {
        (void)replay_time_on_slot(t_rows[0], dt, k, t_rows[k], 0.01);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    check_number_and_rows(data, size);
    check_file(data, size, 4096u); /* the --params buffer */
    check_file(data, size, 48u);   /* short: lines of any length against a small buffer */
    return 0;
}
