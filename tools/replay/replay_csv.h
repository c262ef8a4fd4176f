/*
 * replay_csv.h - the replay tool's CSV field parsing, separate so that the unit tests and the
 * fuzzers can drive it without the program around it.
 */
#ifndef REPLAY_CSV_H
#define REPLAY_CSV_H

/* Parses a finite number filling the whole of s (surrounding blanks and a line end allowed).
 * Returns 1 and sets *out, or 0 (empty, trailing text, out of range, inf or nan). */
int replay_parse_double(const char *s, double *out);

/* Parses a comma-separated row of exactly n finite numbers into vals, modifying line.
 * Returns n on success, -1 on any malformed field, a field count other than n included. */
int replay_parse_row(char *line, double *vals, int n);

#endif /* REPLAY_CSV_H */
