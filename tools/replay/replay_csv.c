/* replay_csv.c - see replay_csv.h. */
#include "replay_csv.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

int replay_parse_double(const char *s, double *out)
{
    char *end = NULL;
    while (*s == ' ' || *s == '\t') {
        ++s;
    }
    errno = 0;
    const double v = strtod(s, &end);
    if (end == s || errno == ERANGE || !isfinite(v)) {
        return 0;
    }
    while (*end == ' ' || *end == '\t' || *end == '\r' || *end == '\n') {
        ++end;
    }
    if (*end != '\0') {
        return 0;
    }
    *out = v;
    return 1;
}

int replay_parse_row(char *line, double *vals, int n)
{
    int count = 0;
    char *field = line;
    for (;;) {
        char *comma = strchr(field, ',');
        if (comma != NULL) {
            *comma = '\0';
        }
        if (count >= n || !replay_parse_double(field, &vals[count])) {
            return -1;
        }
        ++count;
        if (comma == NULL) {
            break;
        }
        field = comma + 1;
    }
    return (count == n) ? n : -1;
}
