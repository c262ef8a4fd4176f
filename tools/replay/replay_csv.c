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

/* ---- Lines ----------------------------------------------------------------------------------- */

int replay_read_line(FILE *f, char *buf, size_t cap, size_t *len)
{
    size_t n = 0;
    int status = REPLAY_LINE_OK, any = 0, comment = 0, c;
    while ((c = getc(f)) != EOF) { /* bounded by the input: one physical line */
        any = 1;
        if (c == '\n') {
            break;
        }
        if (c == '\0') {
            status = REPLAY_LINE_NUL;
        } else if (c == '#') {
            comment = 1;
        } else if (!comment) {
            if (n + 1u < cap) {
                buf[n++] = (char)c;
            } else if (status == REPLAY_LINE_OK) {
                status = REPLAY_LINE_TOO_LONG;
            }
        }
    }
    if (n > 0u && buf[n - 1u] == '\r' && !comment) {
        --n;
    }
    buf[n] = '\0';
    *len = n;
    return any ? status : REPLAY_LINE_EOF;
}

/* ---- The --params file ---------------------------------------------------------------------- */

static int is_blank(char c) { return c == ' ' || c == '\t' || c == '\r'; }
static int is_name0(char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_'; }
static int is_name(char c) { return is_name0(c) || (c >= '0' && c <= '9'); }

int replay_parse_assignment(char *line, const char **key, double *value)
{
    char *p = line;
    while (is_blank(*p)) {
        ++p;
    }
    if (*p == '\0') {
        return REPLAY_KV_BLANK;
    }
    if (!is_name0(*p)) {
        return REPLAY_KV_NO_KEY;
    }
    char *k = p;
    while (is_name(*p)) {
        ++p;
    }
    char *key_end = p;
    while (is_blank(*p)) {
        ++p;
    }
    if (*p != '=') {
        return REPLAY_KV_NO_EQUALS;
    }
    double v = 0.0;
    if (!replay_parse_double(p + 1, &v)) { /* exactly one finite number, blanks around */
        return REPLAY_KV_BAD_VALUE;
    }
    *key_end = '\0';
    *key = k;
    *value = v;
    return REPLAY_KV_OK;
}

const char *replay_kv_error(int code)
{
    switch (code) {
    case REPLAY_KV_NO_KEY: return "expected 'key = value' (the key is not a name)";
    case REPLAY_KV_NO_EQUALS: return "expected 'key = value' (no '=' right after the key)";
    case REPLAY_KV_BAD_VALUE: return "expected 'key = value' (the value is not one finite number)";
    default: return "expected 'key = value'";
    }
}

/* ---- The angle CSV by column names ----------------------------------------------------------- */

const char *const REPLAY_COLUMN_NAMES[REPLAY_NCOL] = {
    "t", "beta_x", "beta_y", "beta_z", "phi_x", "phi_y", "phi_z"};

/* Trims blanks at both ends of s in place; returns the new start. */
static char *trim(char *s)
{
    while (is_blank(*s)) {
        ++s;
    }
    size_t n = strlen(s);
    while (n > 0u && is_blank(s[n - 1u])) {
        s[--n] = '\0';
    }
    return s;
}

/* The factor of a unit to s (t) or rad (angles), 0 if unknown. */
static double unit_scale(const char *u, int is_time)
{
    static const struct {
        const char *name;
        double scale;
    } time_units[] = {{"s", 1.0}, {"ms", 1e-3}, {"us", 1e-6}, {"\xc2\xb5s", 1e-6}, {"ns", 1e-9}},
      angle_units[] = {{"rad", 1.0}, {"mrad", 1e-3}, {"urad", 1e-6},
                       {"deg", 3.14159265358979323846 / 180.0}};
    const size_t n = is_time ? sizeof time_units / sizeof time_units[0]
                             : sizeof angle_units / sizeof angle_units[0];
    for (size_t i = 0; i < n; ++i) {
        const char *name = is_time ? time_units[i].name : angle_units[i].name;
        if (strcmp(u, name) == 0) {
            return is_time ? time_units[i].scale : angle_units[i].scale;
        }
    }
    return 0.0;
}

int replay_parse_header(char *line, replay_header_t *h, char *msg, size_t msg_cap)
{
    for (int j = 0; j < REPLAY_NCOL; ++j) {
        h->index[j] = -1;
        h->scale[j] = 1.0;
    }
    h->t_unit_given = 0;
    h->nfields = 0;
    char *field = line;
    if (strncmp(field, "\xef\xbb\xbf", 3) == 0) { /* a UTF-8 byte-order mark (spreadsheets) */
        field += 3;
    }
    for (int col = 0; field != NULL; ++col) {
        if (col >= REPLAY_MAX_FIELDS) {
            snprintf(msg, msg_cap, "more than %d columns", REPLAY_MAX_FIELDS);
            return 0;
        }
        char *comma = strchr(field, ',');
        if (comma != NULL) {
            *comma = '\0';
        }
        char *name = trim(field);
        char *unit = NULL;
        char *open = strchr(name, '[');
        if (open != NULL) {
            char *close = strchr(open, ']');
            if (close == NULL || *trim(close + 1) != '\0') {
                snprintf(msg, msg_cap, "column %d '%.40s': a unit is written [unit] at the end",
                         col + 1, name);
                return 0;
            }
            *close = '\0';
            *open = '\0';
            unit = trim(open + 1);
            name = trim(name);
        }
        for (int j = 0; j < REPLAY_NCOL; ++j) {
            if (strcmp(name, REPLAY_COLUMN_NAMES[j]) != 0) {
                continue;
            }
            if (h->index[j] >= 0) {
                snprintf(msg, msg_cap, "column %d: '%s' repeats column %d", col + 1, name,
                         h->index[j] + 1);
                return 0;
            }
            h->index[j] = col;
            if (unit != NULL) {
                h->scale[j] = unit_scale(unit, j == 0);
                if (h->scale[j] == 0.0) {
                    snprintf(msg, msg_cap, "column %d (%s): unknown unit '%.20s' (%s)", col + 1,
                             name, unit, j == 0 ? "s, ms, us or ns" : "rad, mrad, urad or deg");
                    return 0;
                }
                h->t_unit_given |= (j == 0);
            }
        }
        h->nfields = col + 1;
        field = (comma != NULL) ? comma + 1 : NULL;
    }
    for (int j = 0; j < REPLAY_NCOL; ++j) {
        if (h->index[j] < 0) {
            snprintf(msg, msg_cap,
                     "no column '%s' (the header names t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z "
                     "in any order, comma-separated, extra columns allowed)",
                     REPLAY_COLUMN_NAMES[j]);
            return 0;
        }
    }
    return 1;
}

int replay_parse_data_row(char *line, const replay_header_t *h, double v[REPLAY_NCOL],
                          int *missing, char *msg, size_t msg_cap)
{
    const char *fields[REPLAY_MAX_FIELDS];
    int n = 0;
    char *field = line;
    while (field != NULL) {
        if (n >= h->nfields) {
            snprintf(msg, msg_cap, "more than the header's %d fields", h->nfields);
            return 0;
        }
        char *comma = strchr(field, ',');
        if (comma != NULL) {
            *comma = '\0';
        }
        fields[n++] = field;
        field = (comma != NULL) ? comma + 1 : NULL;
    }
    if (n != h->nfields) {
        snprintf(msg, msg_cap, "%d fields, the header has %d", n, h->nfields);
        return 0;
    }
    int empty = 0;
    for (int j = 1; j < REPLAY_NCOL; ++j) {
        const char *s = fields[h->index[j]];
        empty += (s[strspn(s, " \t\r")] == '\0');
    }
    *missing = (empty == REPLAY_NCOL - 1);
    for (int j = 0; j < REPLAY_NCOL; ++j) {
        const int col = h->index[j];
        const char *s = fields[col];
        if (j > 0 && *missing) {
            v[j] = 0.0;
            continue;
        }
        if (s[strspn(s, " \t\r")] == '\0') {
            snprintf(msg, msg_cap, "column %d (%s): empty%s", col + 1, REPLAY_COLUMN_NAMES[j],
                     j > 0 ? " (a missing sample leaves all six angles empty)" : "");
            return 0;
        }
        double x = 0.0;
        if (!replay_parse_double(s, &x)) {
            snprintf(msg, msg_cap, "column %d (%s): '%.40s' is not one finite number", col + 1,
                     REPLAY_COLUMN_NAMES[j], s);
            return 0;
        }
        v[j] = x * h->scale[j];
        if (!isfinite(v[j])) {
            snprintf(msg, msg_cap, "column %d (%s): '%.40s' overflows in the column's unit",
                     col + 1, REPLAY_COLUMN_NAMES[j], s);
            return 0;
        }
    }
    return 1;
}

/* ---- The time base --------------------------------------------------------------------------- */

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

double replay_estimate_period(const double *t, int n, double tol)
{
    static double steps[REPLAY_RATE_WINDOW];
    if (n < 2 || n > REPLAY_RATE_WINDOW) {
        return 0.0;
    }
    for (int i = 1; i < n; ++i) {
        steps[i - 1] = t[i] - t[i - 1];
    }
    qsort(steps, (size_t)(n - 1), sizeof steps[0], cmp_double);
    const double median = steps[(n - 1) / 2];
    if (!(median > 0.0) || !isfinite(median)) {
        return 0.0;
    }
    /* least squares t_i - t_0 = a + k_i dt over the rows while they stay on the line: k_i the
     * nearest slot under the fit so far (the median step before two slots are known); the fit
     * stops at the first row off its slot by more than 1/4 period, or by more than tol periods
     * once 8 rows are in (then the check of every row names that one) */
    double sk = 0.0, st = 0.0, skk = 0.0, skt = 0.0, a = 0.0, dt = median, k_max = 1.0;
    int used = 0;
    for (int i = 0; i < n; ++i) {
        const double span = t[i] - t[0];
        const double k = floor((span - a) / dt + 0.5);
        const double r = span - (a + k * dt);
        if (!isfinite(r) || fabs(r) > 0.25 * dt || (used >= 8 && fabs(r) > tol * dt)) {
            break;
        }
        sk += k;
        st += span;
        skk += k * k;
        skt += k * span;
        ++used;
        k_max = fmax(k_max, k);
        const double den = (double)used * skk - sk * sk;
        if (den > 0.0) {
            const double b = ((double)used * skt - sk * st) / den;
            if (b > 0.0 && isfinite(b)) {
                dt = b;
                a = (st - dt * sk) / (double)used;
            }
        }
    }
    /* snap within the fit's own uncertainty: every row lies within tol periods of the line, so
     * the slope is known to about 2 tol / k_max (relative), and never more loosely than 0.05% */
    const double hz = 1.0 / dt, whole = floor(hz + 0.5);
    const double snap = fmin(5e-4, 2.0 * tol / k_max);
    return (whole >= 1.0 && fabs(hz - whole) <= snap * whole) ? 1.0 / whole : dt;
}

int replay_time_on_slot(double t0, double dt, long k, double t, double tol)
{
    const double err = (t - t0) - (double)k * dt;
    return isfinite(err) && fabs(err) <= tol * dt;
}
