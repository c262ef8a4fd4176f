/*
 * replay_csv.h - the replay tool's input parsing (lines, numbers, the angle CSV by column names,
 * the --params file, the time base), separate so that the unit tests and the fuzzer can drive
 * it without the program around it. No allocation; every buffer is the caller's.
 */
#ifndef REPLAY_CSV_H
#define REPLAY_CSV_H

#include <stddef.h>
#include <stdio.h>

/* Parses a finite number filling the whole of s (surrounding blanks and a line end allowed).
 * Returns 1 and sets *out, or 0 (empty, trailing text, out of range, inf or nan). */
int replay_parse_double(const char *s, double *out);

/* Parses a comma-separated row of exactly n finite numbers into vals, modifying line.
 * Returns n on success, -1 on any malformed field, a field count other than n included. */
int replay_parse_row(char *line, double *vals, int n);

/* ---- Lines ----------------------------------------------------------------------------------- */

enum {
    REPLAY_LINE_EOF = 0,      /* no more input */
    REPLAY_LINE_OK = 1,       /* buf holds the line */
    REPLAY_LINE_TOO_LONG = 2, /* its text before any '#' does not fit: rest consumed, refused */
    REPLAY_LINE_NUL = 3       /* it holds a NUL byte (anywhere, even in a comment): refused */
};

/* Reads one line of f of any length into buf (cap >= 2 bytes) without its "\n" or "\r\n", and
 * without a comment: '#' starts a comment to the end of the line, which is dropped however long
 * it is. The whole physical line is always consumed (one line per call, the last one may lack
 * its "\n"). *len: the length kept (buf is NUL-terminated, no NUL before *len). */
int replay_read_line(FILE *f, char *buf, size_t cap, size_t *len);

/* ---- The --params file: "key = value" ------------------------------------------------------- */

enum {
    REPLAY_KV_BLANK = 0, /* nothing but blanks (a comment line, once read_line dropped it) */
    REPLAY_KV_OK = 1,    /* *key (a name [A-Za-z_][A-Za-z0-9_]*, in line) and *value set */
    REPLAY_KV_NO_KEY = -1,   /* does not start with a name */
    REPLAY_KV_NO_EQUALS = -2,/* the name is not followed by '=' (blanks allowed between) */
    REPLAY_KV_BAD_VALUE = -3 /* after '=' not exactly one finite number */
};

/* Parses exactly `key = number` (blanks around each part allowed, nothing else), modifying
 * line. */
int replay_parse_assignment(char *line, const char **key, double *value);

/* The cause for a REPLAY_KV_* code, for messages. */
const char *replay_kv_error(int code);

/* ---- The angle CSV by column names ----------------------------------------------------------- */

#define REPLAY_NCOL 7          /* t, beta_x, beta_y, beta_z, phi_x, phi_y, phi_z */
#define REPLAY_MAX_FIELDS 256  /* columns of a row, extra ones included */

extern const char *const REPLAY_COLUMN_NAMES[REPLAY_NCOL];

typedef struct {
    int nfields;                  /* fields of every row */
    int index[REPLAY_NCOL];       /* field (0-based) of t, beta_x, ..., phi_z */
    double scale[REPLAY_NCOL];    /* the header's unit: t to s, angles to rad (1 when none) */
    int t_unit_given;             /* the t column names its unit (t[ms], ...) */
} replay_header_t;

/* Parses a header line: comma-separated names, each optionally followed by a unit in brackets
 * ("beta_x[rad]", "t [ms]"); blanks around names are ignored; columns in any order; extra
 * columns ignored (their units too); a leading UTF-8 byte-order mark is skipped. Units: t s|ms|us|ns, angles rad|mrad|urad|deg. Returns 1,
 * or 0 with the cause in msg (column numbers 1-based): a missing or repeated column, an unknown
 * unit, too many fields. Modifies line. */
int replay_parse_header(char *line, replay_header_t *h, char *msg, size_t msg_cap);

/* Parses a data row against h into v (t in the header's unit times h->scale[0], so seconds
 * when the caller has folded --time-scale into it; angles in rad). A row whose six angle fields
 * are all empty is a missing sample: *missing = 1, v[1..6] = 0. Returns 1, or 0 with the cause
 * in msg naming the column: a field count other than the header's, an empty field, a field
 * that is not one finite number. Extra columns are not parsed. Modifies line. */
int replay_parse_data_row(char *line, const replay_header_t *h, double v[REPLAY_NCOL],
                          int *missing, char *msg, size_t msg_cap);

/* ---- The time base --------------------------------------------------------------------------- */

#define REPLAY_RATE_WINDOW 1024 /* rows the rate is estimated from before the run starts */

/* The sample period of the time stamps t[0..n-1] (n <= REPLAY_RATE_WINDOW, seconds): a least
 * squares line t_i - t_0 = a + k_i dt over the rows while they stay on it (k_i the nearest slot,
 * counted from the median step at first, so that rounded stamps, a jittered first row and a
 * dropped row do not bias it; the fit stops at the first row off its slot by more than tol
 * periods once 8 rows are in), then snapped to a whole number of Hz when within the fit's
 * uncertainty of one (2 tol / slots spanned, relative, at most 0.05%).
 * Returns 0 when n < 2 or the stamps do not increase (median step <= 0). */
double replay_estimate_period(const double *t, int n, double tol);

/* 1 if t is within tol periods of its slot t0 + k dt, else 0. */
int replay_time_on_slot(double t0, double dt, long k, double t, double tol);

#endif /* REPLAY_CSV_H */
