/*
 * fuzz_replay_csv.c - libFuzzer target: the replay tool's CSV row and number parsers on any
 * bytes. Checked: a row accepted has exactly the field count asked and only finite values; a
 * number accepted is finite and re-parses from its own printed form.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "replay_csv.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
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
    return 0;
}
