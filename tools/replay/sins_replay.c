/*
 * sins_replay - host replay tool: instrument angles (CSV on stdin) -> navigation solution (CSV on
 * stdout) through the navigation core. Built three times from the same sources: double
 * (sins_replay), float (sins_replay_f32) and fixed point (sins_replay_q); the build links the
 * core behind replay_core.h. Run with --help for the interface.
 */
#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "replay_core.h"
#include "replay_csv.h"
#include "sins.h"

#define LINE_MAX_CHARS 4096
#define DEG2RAD (3.14159265358979323846 / 180.0)
#define EXIT_BAD_INPUT 2

static const char *const IN_HEADER = "t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z";
static const char *const OUT_HEADER =
    "t,wx,wy,wz,fx,fy,fz,pitch,yaw,roll,vx,vy,vz,x,y,z,lat,lon,h,status";

static void usage(FILE *f)
{
    fprintf(f,
        "usage: sins_replay [options] < angles.csv > solution.csv   (arithmetic: %s)\n"
        "\n"
        "Input (stdin): CSV, header '%s',\n"
        "  t in s, angles in rad, rows at a constant rate taken from t (the first step; snapped\n"
        "  to a whole number of Hz when within 0.05%% of one; 50..4000 Hz). A later step that\n"
        "  differs from the first by more than 1%% is an error. A row 't,,,,,,' (no angles) is a\n"
        "  missing sample: the core extrapolates it and flags the solutions that use it (32).\n"
        "Output (stdout): CSV, header\n"
        "  '%s'\n"
        "  one row per input row, in input order: body rate (rad/s) and specific force (m/s^2) in\n"
        "  body axes, pitch/yaw/roll (rad), velocity (m/s) and position (m) in launch axes, lat/lon\n"
        "  (rad, geocentric) and h (m, along the radius over the triaxial ellipsoid) of the\n"
        "  current position, and status:\n"
        "    1 startup/end (one-sided differences)   2 Newton not converged   4 rate held\n"
        "    8 accelerometer system singular, W held 16 input angle rejected  32 sample missing\n"
        "    64 accelerometer stuck in friction      128 navigation update non-finite, held\n"
        "    256 clamped to its format (fixed point) 512 implausible rate, force or step: the\n"
        "                                                sample rejected (16) or the rate held (4)\n"
        "  Each row's t is the instant it describes; the dynamic model's central differences\n"
        "  need the next sample, so the core runs one sample behind the input (the last row uses\n"
        "  one-sided differences).\n"
        "\n"
        "Options:\n"
        "  --model linear|static|dynamic   inversion model (default dynamic)\n"
        "  --gravity flat|earth            gravity: uniform 9.80665 m/s^2 along -YC, or the triaxial\n"
        "                                  Earth (MacCullagh potential) at the position (default earth)\n"
        "  --earth-rotation on|off         on: the launch frame is Earth-fixed and the gyros sense\n"
        "                                  inertial rate; off: the launch frame is inertial (default on)\n"
        "  --lat DEG --lon DEG --alt M     launch point, geocentric (default 50, 36.25, 0)\n"
        "  --azimuth DEG                   launch azimuth of XC from north (default 0)\n"
        "  --pitch DEG --yaw DEG --roll DEG  initial attitude (default 0)\n"
        "  --vel VX,VY,VZ                  initial velocity, launch axes, m/s (default 0)\n"
        "  --params FILE                   'key = value' lines overriding the defaults; keys\n"
        "                                  Q1..3 H1..3 C1..3 B1..3 b1..3 (gyros), m1..3 L1..3\n"
        "                                  ky1..3 I1..3 kd1..3 Qco1..3 (accelerometers), SI units;\n"
        "                                  '#' starts a comment\n"
        "  --decimate N                    write every N-th row (default 1)\n"
        "  --full-precision                every number with 17 significant digits\n"
        "  --angles-rad                    the angle options above are in radians\n"
        "  --help                          this text\n"
        "\n"
        "Exit status: 0 ok; 1 bad option; 2 malformed input (reported on stderr with its line\n"
        "number, after every row already computed has been written).\n",
        replay_core_name(), IN_HEADER, OUT_HEADER);
}

/* Looks a --params key up: returns a pointer to the parameter or NULL. */
static sins_real_t *param_slot(sins_params_t *p, const char *key)
{
    static const struct {
        const char *name;
        int gyro;
        size_t off;
    } table[] = {
        {"Q", 1, offsetof(sins_gyro_param_t, Q)},    {"H", 1, offsetof(sins_gyro_param_t, H)},
        {"C", 1, offsetof(sins_gyro_param_t, C)},    {"B", 1, offsetof(sins_gyro_param_t, B)},
        {"b", 1, offsetof(sins_gyro_param_t, b)},    {"m", 0, offsetof(sins_accel_param_t, m)},
        {"L", 0, offsetof(sins_accel_param_t, L)},   {"ky", 0, offsetof(sins_accel_param_t, ky)},
        {"I", 0, offsetof(sins_accel_param_t, I)},   {"kd", 0, offsetof(sins_accel_param_t, kd)},
        {"Qco", 0, offsetof(sins_accel_param_t, Qco)},
    };
    const size_t n = strlen(key);
    if (n < 2 || key[n - 1] < '1' || key[n - 1] > '3') {
        return NULL;
    }
    const int idx = key[n - 1] - '1';
    for (size_t i = 0; i < sizeof table / sizeof table[0]; ++i) {
        if (strlen(table[i].name) == n - 1 && strncmp(table[i].name, key, n - 1) == 0) {
            unsigned char *base = table[i].gyro ? (unsigned char *)&p->gyro[idx]
                                                : (unsigned char *)&p->accel[idx];
            return (sins_real_t *)(void *)(base + table[i].off);
        }
    }
    return NULL;
}

static int load_params(const char *path, sins_params_t *p)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(stderr, "sins_replay: cannot open --params file '%s': %s\n", path, strerror(errno));
        return 0;
    }
    char line[LINE_MAX_CHARS];
    int lineno = 0, ok = 1;
    while (ok && fgets(line, sizeof line, f) != NULL) {
        ++lineno;
        char *hash = strchr(line, '#');
        if (hash != NULL) {
            *hash = '\0';
        }
        char key[32];
        char val[256];
        char *eq = strchr(line, '=');
        if (eq == NULL) {
            if (strspn(line, " \t\r\n") != strlen(line)) {
                fprintf(stderr, "%s:%d: expected 'key = value'\n", path, lineno);
                ok = 0;
            }
            continue;
        }
        *eq = '\0';
        if (sscanf(line, " %31s", key) != 1 || sscanf(eq + 1, " %255s", val) != 1) {
            fprintf(stderr, "%s:%d: expected 'key = value'\n", path, lineno);
            ok = 0;
            continue;
        }
        double v;
        sins_real_t *slot = param_slot(p, key);
        if (slot == NULL) {
            fprintf(stderr, "%s:%d: unknown parameter '%s'\n", path, lineno, key);
            ok = 0;
        } else if (!replay_parse_double(val, &v)) {
            fprintf(stderr, "%s:%d: '%s' is not a finite number\n", path, lineno, val);
            ok = 0;
        } else {
            *slot = (sins_real_t)v;
        }
    }
    fclose(f);
    return ok;
}

typedef struct {
    unsigned long decimate;
    unsigned long rows_out;
    int full;
} writer_t;

static void write_row(writer_t *w, double t, const sins_solution_t *s)
{
    if (s->k % w->decimate != 0u) {
        return;
    }
    const double v[19] = {t, (double)s->omega_body_radps[0], (double)s->omega_body_radps[1],
        (double)s->omega_body_radps[2], (double)s->W_body_mps2[0], (double)s->W_body_mps2[1],
        (double)s->W_body_mps2[2], (double)s->pitch_rad, (double)s->yaw_rad, (double)s->roll_rad,
        (double)s->V_launch_mps[0].hi + (double)s->V_launch_mps[0].lo,
        (double)s->V_launch_mps[1].hi + (double)s->V_launch_mps[1].lo,
        (double)s->V_launch_mps[2].hi + (double)s->V_launch_mps[2].lo,
        (double)s->R_launch_m[0].hi + (double)s->R_launch_m[0].lo,
        (double)s->R_launch_m[1].hi + (double)s->R_launch_m[1].lo,
        (double)s->R_launch_m[2].hi + (double)s->R_launch_m[2].lo,
        (double)s->lat_rad, (double)s->lon_rad, (double)s->h_m};
    if (w->full) {
        for (int i = 0; i < 19; ++i) {
            printf("%.17g,", v[i]);
        }
        printf("%u\n", (unsigned)s->status);
    } else {
        printf("%.9f,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.12g,%.12g,%.12g,"
               "%.9f,%.9f,%.9f,%.6f,%.6f,%.6f,%.12g,%.12g,%.4f,%u\n",
               v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11], v[12],
               v[13], v[14], v[15], v[16], v[17], v[18], (unsigned)s->status);
    }
    w->rows_out++;
}

typedef struct {
    sins_config_t cfg;
    unsigned long decimate;
    const char *params_path;
    int full;
    int rad; /* --angles-rad: angle options in radians */
} options_t;

static int opt_value(int argc, char **argv, int *i, double *v)
{
    if (*i + 1 >= argc || !replay_parse_double(argv[*i + 1], v)) {
        fprintf(stderr, "sins_replay: %s needs a finite number\n", argv[*i]);
        return 0;
    }
    ++*i;
    return 1;
}

/* Returns 1 ok, 0 bad option, -1 --help shown. */
static int parse_options(int argc, char **argv, options_t *o)
{
    sins_config_default(&o->cfg);
    o->decimate = 1;
    o->params_path = NULL;
    o->full = 0;
    o->rad = 0;
    for (int i = 1; i < argc; ++i) { /* a units switch applies to every angle option */
        if (strcmp(argv[i], "--angles-rad") == 0) {
            o->rad = 1;
        }
    }
    const double ang = o->rad ? 1.0 : DEG2RAD;
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        const char *next = (i + 1 < argc) ? argv[i + 1] : NULL;
        double v = 0.0;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            return -1;
        } else if (strcmp(a, "--model") == 0 && next != NULL) {
            ++i;
            if (!sins_model_from_name(next, &o->cfg.model)) {
                fprintf(stderr, "sins_replay: --model must be linear, static or dynamic\n");
                return 0;
            }
        } else if (strcmp(a, "--gravity") == 0 && next != NULL) {
            ++i;
            if (strcmp(next, "flat") == 0) {
                o->cfg.gravity = SINS_GRAVITY_FLAT;
            } else if (strcmp(next, "earth") == 0) {
                o->cfg.gravity = SINS_GRAVITY_EARTH;
            } else {
                fprintf(stderr, "sins_replay: --gravity must be flat or earth\n");
                return 0;
            }
        } else if (strcmp(a, "--earth-rotation") == 0 && next != NULL) {
            ++i;
            if (strcmp(next, "on") == 0 || strcmp(next, "off") == 0) {
                o->cfg.earth_rotation = (strcmp(next, "on") == 0);
            } else {
                fprintf(stderr, "sins_replay: --earth-rotation must be on or off\n");
                return 0;
            }
        } else if (strcmp(a, "--lat") == 0) {
            if (!opt_value(argc, argv, &i, &v)) return 0;
            o->cfg.lat_rad = (sins_real_t)(v * ang);
        } else if (strcmp(a, "--lon") == 0) {
            if (!opt_value(argc, argv, &i, &v)) return 0;
            o->cfg.lon_rad = (sins_real_t)(v * ang);
        } else if (strcmp(a, "--alt") == 0) {
            if (!opt_value(argc, argv, &i, &v)) return 0;
            o->cfg.alt_m = (sins_real_t)v;
        } else if (strcmp(a, "--azimuth") == 0) {
            if (!opt_value(argc, argv, &i, &v)) return 0;
            o->cfg.azimuth_rad = (sins_real_t)(v * ang);
        } else if (strcmp(a, "--pitch") == 0) {
            if (!opt_value(argc, argv, &i, &v)) return 0;
            o->cfg.pitch_rad = (sins_real_t)(v * ang);
        } else if (strcmp(a, "--yaw") == 0) {
            if (!opt_value(argc, argv, &i, &v)) return 0;
            o->cfg.yaw_rad = (sins_real_t)(v * ang);
        } else if (strcmp(a, "--roll") == 0) {
            if (!opt_value(argc, argv, &i, &v)) return 0;
            o->cfg.roll_rad = (sins_real_t)(v * ang);
        } else if (strcmp(a, "--vel") == 0 && next != NULL) {
            ++i;
            char buf[256];
            double vel[3];
            snprintf(buf, sizeof buf, "%s", next);
            if (replay_parse_row(buf, vel, 3) != 3) {
                fprintf(stderr, "sins_replay: --vel needs VX,VY,VZ\n");
                return 0;
            }
            for (int j = 0; j < 3; ++j) {
                o->cfg.vel_launch_mps[j] = (sins_real_t)vel[j];
            }
        } else if (strcmp(a, "--angles-rad") == 0) {
            o->rad = 1;
        } else if (strcmp(a, "--full-precision") == 0) {
            o->full = 1;
        } else if (strcmp(a, "--params") == 0 && next != NULL) {
            o->params_path = next;
            ++i;
        } else if (strcmp(a, "--decimate") == 0) {
            if (!opt_value(argc, argv, &i, &v)) return 0;
            if (v < 1.0 || v > 1e9 || v != floor(v)) {
                fprintf(stderr, "sins_replay: --decimate needs a whole number >= 1\n");
                return 0;
            }
            o->decimate = (unsigned long)v;
        } else {
            fprintf(stderr, "sins_replay: unknown option or missing value: %s (see --help)\n", a);
            return 0;
        }
    }
    if (o->params_path != NULL && !load_params(o->params_path, &o->cfg.params)) {
        return 0;
    }
    return 1;
}

static double snap_rate(double dt)
{
    const double hz = 1.0 / dt, whole = floor(hz + 0.5);
    return (fabs(hz - whole) <= 5e-4 * whole) ? 1.0 / whole : dt;
}

static void strip_eol(char *line)
{
    size_t n = strlen(line);
    while (n > 0 && (line[n - 1] == '\n' || line[n - 1] == '\r')) {
        line[--n] = '\0';
    }
}

int main(int argc, char **argv)
{
    options_t o;
    const int po = parse_options(argc, argv, &o);
    if (po <= 0) {
        return po < 0 ? 0 : 1;
    }
    static char line[LINE_MAX_CHARS];
    writer_t w = {o.decimate, 0, o.full};
    sins_solution_t sol;
    sins_sample_t smp = {{0}, {0}, 0};
    double t_first = 0.0, t_prev = 0.0, dt = 0.0, t_pending = 0.0;
    long lineno = 0, rows = 0;
    int rc = 0;
    const char *err = NULL;

    if (fgets(line, sizeof line, stdin) == NULL) {
        fprintf(stderr, "sins_replay: line 1: empty input, expected header '%s'\n", IN_HEADER);
        return EXIT_BAD_INPUT;
    }
    lineno = 1;
    strip_eol(line);
    if (strcmp(line, IN_HEADER) != 0) {
        fprintf(stderr, "sins_replay: line 1: expected header '%s'\n", IN_HEADER);
        return EXIT_BAD_INPUT;
    }
    printf("%s\n", OUT_HEADER);

    double first_row[7] = {0};
    int first_missing = 0;
    while (fgets(line, sizeof line, stdin) != NULL) {
        ++lineno;
        if (strchr(line, '\n') == NULL && !feof(stdin)) {
            err = "line too long";
            break;
        }
        strip_eol(line);
        double v[7] = {0};
        int missing = 0;
        char *comma = strchr(line, ',');
        if (comma != NULL && strcmp(comma, ",,,,,,") == 0) { /* "t,,,,,,": no sample at t */
            *comma = '\0';
            missing = replay_parse_double(line, &v[0]);
        }
        if (!missing && replay_parse_row(line, v, 7) != 7) {
            err = "expected 7 finite numbers t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z";
            break;
        }
        if (rows == 0) { /* may be missing: the core holds the state until a good sample */
            first_missing = missing;
            memcpy(first_row, v, sizeof first_row);
            t_first = t_prev = v[0];
            ++rows;
            continue;
        }
        if (rows == 1) {
            dt = snap_rate(v[0] - t_first);
            o.cfg.dt_s = (sins_real_t)dt;
            const int ir = replay_core_init(&o.cfg);
            if (ir != SINS_OK) {
                fprintf(stderr, "sins_replay: line %ld: %s (rate %.3f Hz)\n", lineno,
                        ir == SINS_E_CONFIG ? "invalid configuration or sample rate outside 50-4000 Hz"
                                            : "unsupported option", 1.0 / (v[0] - t_first));
                return EXIT_BAD_INPUT;
            }
            for (int j = 0; j < 3; ++j) {
                smp.beta_rad[j] = (sins_real_t)first_row[1 + j];
                smp.phi_rad[j] = (sins_real_t)first_row[4 + j];
            }
            smp.missing = first_missing;
            (void)replay_core_step(&smp, &sol); /* primes the differentiator, no solution yet */
            t_pending = t_first;
        } else if (fabs((v[0] - t_prev) - dt) > 0.01 * dt) {
            err = "uneven time step (the rate is taken from the first step)";
            break;
        }
        for (int j = 0; j < 3; ++j) {
            smp.beta_rad[j] = (sins_real_t)v[1 + j];
            smp.phi_rad[j] = (sins_real_t)v[4 + j];
        }
        smp.missing = missing;
        if (replay_core_step(&smp, &sol) == 1) {
            write_row(&w, t_pending, &sol);
        }
        t_pending = v[0];
        t_prev = v[0];
        ++rows;
    }
    if (rows == 1) {
        fprintf(stderr, "sins_replay: line %ld: need at least two rows to take the rate from t\n",
                lineno);
        return EXIT_BAD_INPUT;
    }
    if (rows >= 2 && replay_core_finish(&sol) == 1) {
        write_row(&w, t_pending, &sol);
    }
    if (err != NULL) {
        fflush(stdout);
        fprintf(stderr, "sins_replay: line %ld: %s\n", lineno, err);
        rc = EXIT_BAD_INPUT;
    }
    if (fflush(stdout) != 0) {
        fprintf(stderr, "sins_replay: write error: %s\n", strerror(errno));
        rc = 1;
    }
    return rc;
}
