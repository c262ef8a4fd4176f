/*
 * sins_replay - host replay tool: instrument angles (CSV) -> navigation solution (CSV) through
 * the navigation core. Built three times from the same sources: double (sins_replay), float
 * (sins_replay_f32) and fixed point (sins_replay_q); the build links the core behind
 * replay_core.h. Run with --help for the interface.
 */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "replay_core.h"
#include "replay_csv.h"
#include "sins.h"
#include "sins_align.h"

#ifndef SINS_VERSION
#define SINS_VERSION "unknown"
#endif

#define LINE_CAP 65536          /* a data or header line, before any '#' comment */
#define PARAMS_LINE_CAP 4096    /* a --params line, before any '#' comment */
#define DEG2RAD (3.14159265358979323846 / 180.0)
#define EXIT_BAD_OPTION 1
#define EXIT_BAD_INPUT 2
#define EXIT_ALIGN_UNCERTAIN 3
#define MAX_SETTINGS 128
#define TIME_TOL_DEFAULT 0.01

static const char *const OUT_HEADER =
    "t,wx,wy,wz,fx,fy,fz,pitch,yaw,roll,vx,vy,vz,x,y,z,lat,lon,h,status";
static const char *prog = "sins_replay";

static void usage(FILE *f)
{
    fprintf(f,
        "usage: %s [options] [INPUT [OUTPUT]]   (version %s, arithmetic: %s)\n"
        "       %s [options] < angles.csv > solution.csv\n"
        "\n"
        "INPUT (default or '-': stdin): CSV of instrument angles. The first line that is not\n"
        "  blank or a comment is the header; it names the columns t,beta_x,beta_y,beta_z,phi_x,\n"
        "  phi_y,phi_z in any order, blanks around names allowed, extra columns ignored, each\n"
        "  name optionally with a unit in brackets: t[s] t[ms] t[us] t[ns], angles [rad] [mrad]\n"
        "  [urad] [deg] (default s and rad). '#' starts a comment to the end of any line; blank\n"
        "  lines are skipped; a NUL byte anywhere is an error. Every row has the header's number\n"
        "  of fields. A row whose six angle fields are all empty (e.g. 't,,,,,,') is a missing\n"
        "  sample: the core extrapolates it and flags the solutions that use it (32).\n"
        "  Time base: rows are consecutive samples at a constant rate. The rate is --rate, or\n"
        "  is estimated from the first %d rows of the t column (a least-squares line through\n"
        "  t against the slot counted from the median step, over the rows that stay on it;\n"
        "  snapped to a whole number of Hz when within the fit's uncertainty of one, at most\n"
        "  0.05%%; 50..4000 Hz). Then every\n"
        "  row k (counted from 0, missing rows included) must lie within --time-tolerance\n"
        "  periods of its slot t_0 + k dt, t_0 the first row's t (default %.2f): a dropped,\n"
        "  repeated or drifting row is an error naming its line.\n"
        "OUTPUT (default or '-': stdout): CSV, header\n"
        "  '%s'\n"
        "  one row per input row, in input order: t (s, the row's own t), body rate (rad/s) and\n"
        "  specific force (m/s^2) in body axes, pitch/yaw/roll (rad), velocity (m/s) and\n"
        "  position (m) in launch axes, lat/lon (rad, geocentric) and h (m, along the radius\n"
        "  over the triaxial ellipsoid) of the current position, and status:\n"
        "    1 startup/end (one-sided differences)   2 Newton not converged   4 rate held\n"
        "    8 accelerometer system singular, W held 16 input angle rejected  32 sample missing\n"
        "    64 accelerometer stuck in friction      128 navigation update non-finite, held\n"
        "    256 clamped to its format (fixed point) 512 implausible rate, force or step: the\n"
        "                                                sample rejected (16) or the rate held (4)\n"
        "    1024 aligning (--align; bit 10, as 512 is 'implausible')\n"
        "  The dynamic model's central differences need the next sample, so the core runs one\n"
        "  sample behind the input (the last row uses one-sided differences).\n"
        "\n",
        prog, SINS_VERSION, replay_core_name(), prog, REPLAY_RATE_WINDOW, TIME_TOL_DEFAULT,
        OUT_HEADER);
    fprintf(f,
        "Options (also as --opt=value; unambiguous prefixes accepted):\n"
        "  --model linear|static|dynamic   inversion model (default dynamic)\n"
        "  --gravity flat|earth            gravity: uniform 9.80665 m/s^2 along -YC, or the triaxial\n"
        "                                  Earth (MacCullagh potential) at the position (default earth)\n"
        "  --earth-rotation on|off         on: the launch frame is Earth-fixed and the gyros sense\n"
        "                                  inertial rate; off: the launch frame is inertial (default on)\n"
        "  --lat DEG --lon DEG --alt M     launch point, geocentric, |lat| <= 90, |lon| <= 360,\n"
        "                                  -5e6 <= alt <= 1e7 m (default 50, 36.25, 0)\n"
        "  --azimuth DEG                   launch azimuth of XC from north (default 0)\n"
        "  --pitch DEG --yaw DEG --roll DEG  initial attitude, |yaw| <= 90 (default 0)\n"
        "  --vel VX,VY,VZ                  initial velocity, launch axes, m/s (default 0)\n"
        "  --params FILE                   lines 'key = value' overriding the defaults; keys\n"
        "                                  Q1..3 H1..3 C1..3 B1..3 b1..3 (gyros), m1..3 L1..3\n"
        "                                  ky1..3 I1..3 kd1..3 Qco1..3 (accelerometers), SI units,\n"
        "                                  each > 0 (Qco >= 0); instrument terms (default 0,\n"
        "                                  docs/calibration.md): gbias1..3 (rad), gscale1..3,\n"
        "                                  gmis1..3_x/_y/_z (rad) per gyro, abias1..3,\n"
        "                                  ascale1..3, amis1..3_x/_y/_z per accelerometer: the\n"
        "                                  sampled angle is (1 + scale) x + bias, the instrument\n"
        "                                  sees R(mis) v_body (rotation vector, body axes);\n"
        "                                  |scale| < 0.5, |bias| < 1.5, |mis| < 0.1; '#' starts\n"
        "                                  a comment; any other line is an error naming the file\n"
        "                                  and line\n"
        "  --rate HZ                       the sample rate (50..4000), instead of estimating it\n"
        "  --time-scale s|ms|us|ns         unit of the t column (default: the header's, else s;\n"
        "                                  an option that contradicts the header is an error)\n"
        "  --time-tolerance FRAC           distance of a t from its slot allowed, in periods\n"
        "                                  (0 < FRAC <= 0.5, default %.2f)\n"
        "  --decimate N                    write every N-th row (default 1)\n"
        "  --full-precision                every number with 17 significant digits\n"
        "  --angles-rad                    the angle options above are in radians\n"
        "  --align SECONDS                 self-alignment at rest over the first SECONDS (0 < S <= %d,\n"
        "                                  at least 200 samples; docs/alignment.md): levelling from\n"
        "                                  the plumb line, gyrocompassing from the Earth rate at the\n"
        "                                  launch point and azimuth (--lat --lon --alt --azimuth; needs\n"
        "                                  --earth-rotation on); rows in the window carry status 1024,\n"
        "                                  from the window's last row on the aligned attitude (at rest:\n"
        "                                  velocity and position 0). The result goes to stderr as one\n"
        "                                  line 'align: ok|uncertain|refused ...' with the level and\n"
        "                                  heading (about the local vertical, deg) and their 1-sigma\n"
        "                                  uncertainties; 'uncertain' when the azimuth is not resolved\n"
        "                                  (1-sigma > 5 deg; no navigation unless --align-yaw)\n"
        "  --align-yaw DEG                 with --align: the heading of body X about the local vertical\n"
        "                                  is given (from XC's horizontal projection towards ZC's): only\n"
        "                                  level\n"
        "  -h, --help                      this text\n"
        "  -V, --version                   the version and the arithmetic\n",
        TIME_TOL_DEFAULT, SINS_ALIGN_MAX_S);
    fputs(
        "\n"
        "Exit status: 0 ok; 1 bad option, option value, --params file or file that cannot be\n"
        "opened (the option or file line named); 2 malformed input, no samples included (reported\n"
        "on stderr with its line, column and cause, after every row already computed has been\n"
        "written), or --align refused: not at rest (acceleration, rotation, rate), bad input or\n"
        "geometry; 3 --align could not resolve the azimuth ('uncertain') without --align-yaw.\n",
        f);
}

/* ---- Settings: real-valued options and --params entries, checked by the core one by one ---- */

typedef struct {
    char what[192];    /* "--lat 200" or "p.txt:3: H1 = 0", for messages */
    const char *hint;  /* the accepted range */
    size_t off;        /* byte offset of the first sins_real_t in sins_config_t */
    int n;             /* values */
    int angle;         /* degrees unless --angles-rad */
    double v[3];
} setting_t;

typedef struct {
    sins_config_t cfg;
    setting_t set[MAX_SETTINGS];
    int nset;
    unsigned long decimate;
    const char *params_path;
    const char *in_path, *out_path;
    int full;
    int rad;            /* --angles-rad: angle options in radians */
    double rate_hz;     /* 0: estimate from t */
    double time_scale;  /* 0: the header's unit, else seconds per unit of t */
    double time_tol;
    double align_s;     /* --align: window, s (0: no alignment) */
    int have_align_yaw; /* --align-yaw given */
    double align_yaw;   /* as given (deg unless --angles-rad) */
} options_t;

static void apply_setting(sins_config_t *c, const setting_t *s, int rad)
{
    sins_real_t *p = (sins_real_t *)(void *)((unsigned char *)c + s->off);
    const double scale = (s->angle && !rad) ? DEG2RAD : 1.0;
    for (int i = 0; i < s->n; ++i) {
        p[i] = (sins_real_t)(s->v[i] * scale);
    }
}

static setting_t *add_setting(options_t *o, size_t off, int n, int angle, const char *hint)
{
    if (o->nset >= MAX_SETTINGS) {
        fprintf(stderr, "%s: more than %d settings\n", prog, MAX_SETTINGS);
        return NULL;
    }
    setting_t *s = &o->set[o->nset++];
    memset(s, 0, sizeof *s);
    s->off = off;
    s->n = n;
    s->angle = angle;
    s->hint = hint;
    return s;
}

/* The instrument terms (docs/calibration.md "The contract"): gbias{i}, gscale{i},
 * gmis{i}_x/_y/_z per gyro, abias{i}, ascale{i}, amis{i}_x/_y/_z per accelerometer. Returns a
 * pointer into p or NULL. */
static sins_real_t *term_slot(sins_params_t *p, const char *key)
{
    if (key[0] != 'g' && key[0] != 'a') {
        return NULL;
    }
    sins_instr_terms_t *t = (key[0] == 'g') ? p->gyro_terms : p->accel_terms;
    const char *rest = key + 1;
    static const char *const names[] = {"bias", "scale", "mis"};
    for (int n = 0; n < 3; ++n) {
        const size_t len = strlen(names[n]);
        if (strncmp(rest, names[n], len) != 0 || rest[len] < '1' || rest[len] > '3') {
            continue;
        }
        sins_instr_terms_t *ti = &t[rest[len] - '1'];
        const char *tail = rest + len + 1;
        if (n == 0) {
            return (*tail == '\0') ? &ti->bias_rad : NULL;
        }
        if (n == 1) {
            return (*tail == '\0') ? &ti->scale : NULL;
        }
        if (tail[0] == '_' && tail[1] >= 'x' && tail[1] <= 'z' && tail[2] == '\0') {
            return &ti->mis_rad[tail[1] - 'x'];
        }
        return NULL;
    }
    return NULL;
}

/* Looks a --params key up: returns a pointer to the parameter in p or NULL. */
static sins_real_t *param_slot(sins_params_t *p, const char *key)
{
    sins_real_t *term = term_slot(p, key);
    if (term != NULL) {
        return term;
    }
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

static const char *const PARAM_HINT =
    "gyro and accelerometer parameters > 0, Qco >= 0; the fixed-point build also needs the "
    "ratios representable";
static const char *const TERM_HINT =
    "instrument terms finite, |gscale|, |ascale| < 0.5, |gbias|, |abias| < the angle limit "
    "(1.5 rad), |gmis|, |amis| < 0.1 rad per component";

/* Reads the --params file into settings. Returns 1, or 0 after a message naming the line. */
static int load_params(const char *path, options_t *o)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(stderr, "%s: cannot open --params file '%s': %s\n", prog, path, strerror(errno));
        return 0;
    }
    static char line[PARAMS_LINE_CAP];
    long lineno = 0;
    int ok = 1, r;
    size_t len = 0;
    while (ok && (r = replay_read_line(f, line, sizeof line, &len)) != REPLAY_LINE_EOF) {
        ++lineno;
        if (r == REPLAY_LINE_TOO_LONG) {
            fprintf(stderr, "%s: %s:%ld: line longer than %d characters before any '#'\n", prog, path,
                    lineno, PARAMS_LINE_CAP - 1);
            ok = 0;
            break;
        }
        if (r == REPLAY_LINE_NUL) {
            fprintf(stderr, "%s: %s:%ld: NUL byte in the line\n", prog, path, lineno);
            ok = 0;
            break;
        }
        const char *key = NULL;
        double v = 0.0;
        const int kv = replay_parse_assignment(line, &key, &v);
        if (kv == REPLAY_KV_BLANK) {
            continue;
        }
        if (kv != REPLAY_KV_OK) {
            fprintf(stderr, "%s: %s:%ld: %s\n", prog, path, lineno, replay_kv_error(kv));
            ok = 0;
            break;
        }
        sins_real_t *slot = param_slot(&o->cfg.params, key);
        if (slot == NULL) {
            fprintf(stderr, "%s: %s:%ld: unknown parameter '%s' (see --help)\n", prog, path,
                    lineno, key);
            ok = 0;
            break;
        }
        const int is_term = term_slot(&o->cfg.params, key) != NULL;
        setting_t *s = add_setting(o, (size_t)((unsigned char *)slot - (unsigned char *)&o->cfg),
                                   1, 0, is_term ? TERM_HINT : PARAM_HINT);
        if (s == NULL) {
            ok = 0;
            break;
        }
        s->v[0] = v;
        snprintf(s->what, sizeof s->what, "%s:%ld: %s = %.15g", path, lineno, key, v);
    }
    if (ok && ferror(f)) {
        fprintf(stderr, "%s: read error: %s\n", path, strerror(errno));
        ok = 0;
    }
    fclose(f);
    return ok;
}

/* Checks the configuration with the core before any input is read: each setting alone on the
 * defaults, so that a rejected one is named. Returns 1 if the whole configuration is accepted. */
static int check_config(const options_t *o)
{
    sins_config_t base;
    sins_config_default(&base);
    base.model = o->cfg.model;
    base.gravity = o->cfg.gravity;
    base.earth_rotation = o->cfg.earth_rotation;
    base.dt_s = (sins_real_t)(o->rate_hz > 0.0 ? 1.0 / o->rate_hz : 1e-3);
    sins_config_t full = base;
    for (int i = 0; i < o->nset; ++i) {
        apply_setting(&full, &o->set[i], o->rad);
    }
    if (replay_core_init(&full) == SINS_OK) {
        return 1;
    }
    int named = 0;
    for (int i = 0; i < o->nset; ++i) {
        sins_config_t c = base;
        apply_setting(&c, &o->set[i], o->rad);
        if (replay_core_init(&c) != SINS_OK) {
            fprintf(stderr, "%s: %s: not accepted by the %s core (%s)\n", prog, o->set[i].what,
                    replay_core_name(), o->set[i].hint);
            named = 1;
        }
    }
    if (!named) {
        fprintf(stderr, "%s: the options together are not accepted by the %s core\n", prog,
                replay_core_name());
    }
    return 0;
}

/* ---- Options ---------------------------------------------------------------------------------- */

enum {
    OPT_MODEL = 256, OPT_GRAVITY, OPT_EARTH_ROTATION, OPT_LAT, OPT_LON, OPT_ALT, OPT_AZIMUTH,
    OPT_PITCH, OPT_YAW, OPT_ROLL, OPT_VEL, OPT_PARAMS, OPT_DECIMATE, OPT_FULL, OPT_ANGLES_RAD,
    OPT_RATE, OPT_TIME_SCALE, OPT_TIME_TOL, OPT_ALIGN, OPT_ALIGN_YAW
};

static const struct option LONG_OPTS[] = {
    {"model", required_argument, NULL, OPT_MODEL},
    {"gravity", required_argument, NULL, OPT_GRAVITY},
    {"earth-rotation", required_argument, NULL, OPT_EARTH_ROTATION},
    {"lat", required_argument, NULL, OPT_LAT},
    {"lon", required_argument, NULL, OPT_LON},
    {"alt", required_argument, NULL, OPT_ALT},
    {"azimuth", required_argument, NULL, OPT_AZIMUTH},
    {"pitch", required_argument, NULL, OPT_PITCH},
    {"yaw", required_argument, NULL, OPT_YAW},
    {"roll", required_argument, NULL, OPT_ROLL},
    {"vel", required_argument, NULL, OPT_VEL},
    {"params", required_argument, NULL, OPT_PARAMS},
    {"decimate", required_argument, NULL, OPT_DECIMATE},
    {"full-precision", no_argument, NULL, OPT_FULL},
    {"angles-rad", no_argument, NULL, OPT_ANGLES_RAD},
    {"rate", required_argument, NULL, OPT_RATE},
    {"time-scale", required_argument, NULL, OPT_TIME_SCALE},
    {"time-tolerance", required_argument, NULL, OPT_TIME_TOL},
    {"align", required_argument, NULL, OPT_ALIGN},
    {"align-yaw", required_argument, NULL, OPT_ALIGN_YAW},
    {"help", no_argument, NULL, 'h'},
    {"version", no_argument, NULL, 'V'},
    {NULL, 0, NULL, 0},
};

static const char *opt_name(int c)
{
    for (size_t i = 0; LONG_OPTS[i].name != NULL; ++i) {
        if (LONG_OPTS[i].val == c) {
            return LONG_OPTS[i].name;
        }
    }
    return "?";
}

/* A real-valued option: one number (or VX,VY,VZ for --vel) into a setting. */
static int real_option(options_t *o, int c, const char *arg)
{
    static const struct {
        int opt;
        size_t off;
        int n, angle;
        const char *hint;
    } table[] = {
        {OPT_LAT, offsetof(sins_config_t, lat_rad), 1, 1, "|lat| <= 90 deg"},
        {OPT_LON, offsetof(sins_config_t, lon_rad), 1, 1, "|lon| <= 360 deg"},
        {OPT_ALT, offsetof(sins_config_t, alt_m), 1, 0, "-5e6 <= alt <= 1e7 m"},
        {OPT_AZIMUTH, offsetof(sins_config_t, azimuth_rad), 1, 1, "a finite angle"},
        {OPT_PITCH, offsetof(sins_config_t, pitch_rad), 1, 1, "a finite angle"},
        {OPT_YAW, offsetof(sins_config_t, yaw_rad), 1, 1, "|yaw| <= 90 deg"},
        {OPT_ROLL, offsetof(sins_config_t, roll_rad), 1, 1, "a finite angle"},
        {OPT_VEL, offsetof(sins_config_t, vel_launch_mps), 3, 0,
         "finite; the fixed-point build also needs them representable"},
    };
    for (size_t i = 0; i < sizeof table / sizeof table[0]; ++i) {
        if (table[i].opt != c) {
            continue;
        }
        double v[3] = {0};
        char buf[256];
        snprintf(buf, sizeof buf, "%s", arg);
        const int ok = (table[i].n == 1) ? replay_parse_double(buf, &v[0])
                                         : (replay_parse_row(buf, v, 3) == 3);
        if (!ok) {
            fprintf(stderr, "%s: --%s '%s': needs %s\n", prog, opt_name(c), arg,
                    table[i].n == 1 ? "a finite number" : "three finite numbers VX,VY,VZ");
            return 0;
        }
        setting_t *s = add_setting(o, table[i].off, table[i].n, table[i].angle, table[i].hint);
        if (s == NULL) {
            return 0;
        }
        memcpy(s->v, v, sizeof v);
        snprintf(s->what, sizeof s->what, "--%s %s", opt_name(c), arg);
        return 1;
    }
    return 0;
}

static double time_unit(const char *s)
{
    static const struct {
        const char *name;
        double scale;
    } units[] = {{"s", 1.0}, {"ms", 1e-3}, {"us", 1e-6}, {"ns", 1e-9}};
    for (size_t i = 0; i < sizeof units / sizeof units[0]; ++i) {
        if (strcmp(s, units[i].name) == 0) {
            return units[i].scale;
        }
    }
    return 0.0;
}

/* Returns 1 ok, 0 bad option (message printed), -1 --help or --version shown. */
static int parse_options(int argc, char **argv, options_t *o)
{
    memset(o, 0, sizeof *o);
    sins_config_default(&o->cfg);
    o->decimate = 1;
    o->time_tol = TIME_TOL_DEFAULT;
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "hV", LONG_OPTS, NULL)) != -1) {
        double v = 0.0;
        switch (c) {
        case 'h':
            usage(stdout);
            return -1;
        case 'V':
            printf("%s %s (%s core)\n", prog, SINS_VERSION, replay_core_name());
            return -1;
        case OPT_MODEL:
            if (!sins_model_from_name(optarg, &o->cfg.model)) {
                fprintf(stderr, "%s: --model '%s': must be linear, static or dynamic\n", prog,
                        optarg);
                return 0;
            }
            break;
        case OPT_GRAVITY:
            if (strcmp(optarg, "flat") == 0 || strcmp(optarg, "earth") == 0) {
                o->cfg.gravity = (optarg[0] == 'f') ? SINS_GRAVITY_FLAT : SINS_GRAVITY_EARTH;
            } else {
                fprintf(stderr, "%s: --gravity '%s': must be flat or earth\n", prog, optarg);
                return 0;
            }
            break;
        case OPT_EARTH_ROTATION:
            if (strcmp(optarg, "on") == 0 || strcmp(optarg, "off") == 0) {
                o->cfg.earth_rotation = (strcmp(optarg, "on") == 0);
            } else {
                fprintf(stderr, "%s: --earth-rotation '%s': must be on or off\n", prog, optarg);
                return 0;
            }
            break;
        case OPT_LAT: case OPT_LON: case OPT_ALT: case OPT_AZIMUTH: case OPT_PITCH: case OPT_YAW:
        case OPT_ROLL: case OPT_VEL:
            if (!real_option(o, c, optarg)) {
                return 0;
            }
            break;
        case OPT_PARAMS:
            o->params_path = optarg;
            break;
        case OPT_ANGLES_RAD:
            o->rad = 1;
            break;
        case OPT_FULL:
            o->full = 1;
            break;
        case OPT_DECIMATE:
            if (!replay_parse_double(optarg, &v) || v < 1.0 || v > 1e9 || v != floor(v)) {
                fprintf(stderr, "%s: --decimate '%s': needs a whole number >= 1\n", prog, optarg);
                return 0;
            }
            o->decimate = (unsigned long)v;
            break;
        case OPT_RATE:
            if (!replay_parse_double(optarg, &v) || v < 50.0 || v > 4000.0) {
                fprintf(stderr, "%s: --rate '%s': needs a rate in Hz, 50..4000\n", prog, optarg);
                return 0;
            }
            o->rate_hz = v;
            break;
        case OPT_TIME_SCALE:
            o->time_scale = time_unit(optarg);
            if (o->time_scale == 0.0) {
                fprintf(stderr, "%s: --time-scale '%s': must be s, ms, us or ns\n", prog, optarg);
                return 0;
            }
            break;
        case OPT_TIME_TOL:
            if (!replay_parse_double(optarg, &v) || !(v > 0.0) || v > 0.5) {
                fprintf(stderr, "%s: --time-tolerance '%s': needs 0 < FRAC <= 0.5 (periods)\n",
                        prog, optarg);
                return 0;
            }
            o->time_tol = v;
            break;
        case OPT_ALIGN:
            if (!replay_parse_double(optarg, &v) || !(v > 0.0) || v > (double)SINS_ALIGN_MAX_S) {
                fprintf(stderr, "%s: --align '%s': needs a window in seconds, 0 < S <= %d\n", prog,
                        optarg, SINS_ALIGN_MAX_S);
                return 0;
            }
            o->align_s = v;
            break;
        case OPT_ALIGN_YAW:
            if (!replay_parse_double(optarg, &v)) {
                fprintf(stderr, "%s: --align-yaw '%s': needs a finite angle\n", prog, optarg);
                return 0;
            }
            o->have_align_yaw = 1;
            o->align_yaw = v;
            break;
        default: /* getopt_long printed the cause */
            fprintf(stderr, "%s: see --help\n", prog);
            return 0;
        }
    }
    if (optind < argc) {
        o->in_path = argv[optind++];
    }
    if (optind < argc) {
        o->out_path = argv[optind++];
    }
    if (optind < argc) {
        fprintf(stderr, "%s: unexpected argument '%s' (INPUT and OUTPUT given already)\n", prog,
                argv[optind]);
        return 0;
    }
    if (o->have_align_yaw && !(o->align_s > 0.0)) {
        fprintf(stderr, "%s: --align-yaw needs --align SECONDS\n", prog);
        return 0;
    }
    if (o->params_path != NULL && !load_params(o->params_path, o)) {
        return 0;
    }
    if (!check_config(o)) {
        return 0;
    }
    for (int i = 0; i < o->nset; ++i) {
        apply_setting(&o->cfg, &o->set[i], o->rad);
    }
    sins_config_limits_from_params(&o->cfg); /* the plausibility limits follow --params */
    if (sins_config_check(&o->cfg) != SINS_OK) { /* e.g. C/H overflowing: limits inf or 0 */
        fprintf(stderr, "%s: %s: these parameters give plausibility limits out of range "
                "(C/H, C/B or ky/(mL) not finite or zero)\n", prog,
                o->params_path != NULL ? o->params_path : "the configuration");
        return 0;
    }
    return 1;
}

/* ---- Output ----------------------------------------------------------------------------------- */

typedef struct {
    FILE *out;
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
        (double)s->lat_rad + (double)s->lat_lo_rad, (double)s->lon_rad + (double)s->lon_lo_rad,
        (double)s->h_m + (double)s->h_lo_m};
    if (w->full) {
        for (int i = 0; i < 19; ++i) {
            fprintf(w->out, "%.17g,", v[i]);
        }
        fprintf(w->out, "%u\n", (unsigned)s->status);
    } else {
        fprintf(w->out,
                "%.9f,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.12g,%.12g,%.12g,"
                "%.9f,%.9f,%.9f,%.6f,%.6f,%.6f,%.12g,%.12g,%.4f,%u\n",
                v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11], v[12],
                v[13], v[14], v[15], v[16], v[17], v[18], (unsigned)s->status);
    }
    w->rows_out++;
}

/* ---- Input ------------------------------------------------------------------------------------ */

typedef struct {
    FILE *f;
    const char *name;   /* for messages */
    long lineno;        /* physical lines read */
    replay_header_t hdr;
    char msg[320];      /* the cause of the last error */
} input_t;

enum { ROW_EOF = 0, ROW_OK = 1, ROW_ERROR = -1 };

/* The next non-blank line into line. Returns ROW_OK, ROW_EOF or ROW_ERROR (msg set). */
static int next_line(input_t *in, char *line)
{
    for (;;) { /* bounded by the input */
        size_t len = 0;
        const int r = replay_read_line(in->f, line, LINE_CAP, &len);
        if (r == REPLAY_LINE_EOF) {
            if (ferror(in->f)) {
                snprintf(in->msg, sizeof in->msg, "read error: %s", strerror(errno));
                return ROW_ERROR;
            }
            return ROW_EOF;
        }
        ++in->lineno;
        if (r == REPLAY_LINE_TOO_LONG) {
            snprintf(in->msg, sizeof in->msg, "line longer than %d characters before any '#'",
                     LINE_CAP - 1);
            return ROW_ERROR;
        }
        if (r == REPLAY_LINE_NUL) {
            snprintf(in->msg, sizeof in->msg, "NUL byte in the line (not a text file?)");
            return ROW_ERROR;
        }
        if (strspn(line, " \t\r") != len) {
            return ROW_OK;
        }
    }
}

static int next_row(input_t *in, char *line, double v[REPLAY_NCOL], int *missing)
{
    const int r = next_line(in, line);
    if (r != ROW_OK) {
        return r;
    }
    return replay_parse_data_row(line, &in->hdr, v, missing, in->msg, sizeof in->msg) ? ROW_OK
                                                                                        : ROW_ERROR;
}

static void report(const input_t *in, long line, const char *fmt, ...)
{
    fprintf(stderr, "%s: %s line %ld: ", prog, in->name, line);
    va_list ap;
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap); /* NOLINT(clang-analyzer-valist.Uninitialized): tools/lint/README.md */
    va_end(ap);
    fputc('\n', stderr);
}

/* ---- The run ---------------------------------------------------------------------------------- */

/* --align: the alignment over the first rows (docs/alignment.md) */
typedef struct {
    int on;               /* aligning or aligned */
    uint64_t k_end;       /* sample index of the window's last row */
    int done;             /* the window is complete and the result known */
    int stop;             /* refused, or uncertain without --align-yaw: no navigation */
    sins_align_result_t res;
} align_run_t;

#define RAD2DEG (180.0 / 3.14159265358979323846)

/* The one-line report (sim/align.py AlignResult.line()). */
static void align_report(const sins_align_result_t *r)
{
    if (r->status == SINS_ALIGN_REFUSED) {
        const char *why = "";
        switch (r->reason) {
        case SINS_ALIGN_R_BAD_INPUT:
            why = "bad input: a missing or non-finite sample in the window, or too few samples";
            break;
        case SINS_ALIGN_R_ACCELERATION:
            why = "not at rest: the specific force moved or is not the plumb line's";
            break;
        case SINS_ALIGN_R_ROTATION:
            why = "not at rest: the body turned against the Earth";
            break;
        case SINS_ALIGN_R_RATE:
            why = "not at rest (or not at the given launch point): the turn rate against the "
                  "Earth, or the horizontal rate against the Earth's there, is off";
            break;
        case SINS_ALIGN_R_GEOMETRY:
            why = "an external heading needs a finite heading and body X off the vertical";
            break;
        case SINS_ALIGN_R_NONE:
            break;
        }
        fprintf(stderr, "align: refused (%s): %s (value %.4g, limit %.4g, SI units)\n",
                replay_core_align_reason_name(r->reason), why, r->value, r->limit);
        return;
    }
    char head[128];
    if (r->external_heading) {
        snprintf(head, sizeof head, "heading %.3f deg (external)", r->heading_rad * RAD2DEG);
    } else if (r->status == SINS_ALIGN_OK) {
        snprintf(head, sizeof head, "heading %.3f +- %.3f deg", r->heading_rad * RAD2DEG,
                 r->sigma_azimuth_rad * RAD2DEG);
    } else {
        snprintf(head, sizeof head, "heading uncertain (1-sigma %.1f deg > 5.0)",
                 r->sigma_azimuth_rad * RAD2DEG);
    }
    fprintf(stderr, "align: %s T=%g s; level pitch %.5f roll %.5f +- %.2e deg; %s",
            r->status == SINS_ALIGN_OK ? "ok" : "uncertain", r->window_s,
            r->level_pitch_rad * RAD2DEG, r->level_roll_rad * RAD2DEG,
            r->sigma_level_rad * RAD2DEG, head);
    if (r->status == SINS_ALIGN_OK) {
        fprintf(stderr, "; pitch %.4f yaw %.4f roll %.4f deg", r->pitch_rad * RAD2DEG,
                r->yaw_rad * RAD2DEG, r->roll_rad * RAD2DEG);
    }
    fputc('\n', stderr);
}

typedef struct {
    writer_t w;
    sins_solution_t sol;
    long k;            /* rows stepped */
    double t_pending;  /* t of the row the next solution describes */
    align_run_t al;
} run_t;

/* The solution of sample sol.k under --align: ALIGNING in the window, the aligned attitude from
 * its last row on. */
static void align_mark(run_t *r)
{
    if (!r->al.on) {
        return;
    }
    if (r->sol.k < r->al.k_end) {
        r->sol.status |= SINS_ST_ALIGNING;
    } else if (r->sol.k == r->al.k_end && r->al.done && r->al.res.status == SINS_ALIGN_OK) {
        (void)replay_core_align_apply(&r->al.res, &r->sol);
    }
}

static void feed(run_t *r, const double v[REPLAY_NCOL], int missing)
{
    sins_sample_t smp;
    memset(&smp, 0, sizeof smp);
    for (int j = 0; j < 3; ++j) {
        smp.beta_rad[j] = (sins_real_t)v[1 + j];
        smp.phi_rad[j] = (sins_real_t)v[4 + j];
    }
    smp.missing = missing;
    if (r->al.on && !r->al.done && replay_core_align_push(&smp) == 1) {
        replay_core_align_finish(&r->al.res);
        r->al.done = 1;
        align_report(&r->al.res);
        r->al.stop = (r->al.res.status != SINS_ALIGN_OK);
    }
    const int got = replay_core_step(&smp, &r->sol);
    if (r->k > 0 && got == 1) {
        align_mark(r);
        write_row(&r->w, r->t_pending, &r->sol);
    }
    r->t_pending = v[0];
    ++r->k;
}

static double win_v[REPLAY_RATE_WINDOW][REPLAY_NCOL];
static double win_t[REPLAY_RATE_WINDOW];
static int win_missing[REPLAY_RATE_WINDOW];
static long win_line[REPLAY_RATE_WINDOW];

int main(int argc, char **argv)
{
    if (argc > 0 && argv[0] != NULL) {
        const char *slash = strrchr(argv[0], '/');
        prog = (slash != NULL) ? slash + 1 : argv[0];
    }
    static options_t o;
    const int po = parse_options(argc, argv, &o);
    if (po <= 0) {
        return po < 0 ? 0 : EXIT_BAD_OPTION;
    }
    static char line[LINE_CAP];
    input_t in;
    memset(&in, 0, sizeof in);
    in.f = stdin;
    in.name = "stdin";
    if (o.in_path != NULL && strcmp(o.in_path, "-") != 0) {
        in.f = fopen(o.in_path, "r");
        in.name = o.in_path;
        if (in.f == NULL) {
            fprintf(stderr, "%s: cannot open input '%s': %s\n", prog, o.in_path, strerror(errno));
            return EXIT_BAD_OPTION;
        }
    }

    /* the header: the first line that is not blank or a comment */
    int r = next_line(&in, line);
    if (r != ROW_OK) {
        report(&in, r == ROW_EOF ? 1 : in.lineno, "%s", r == ROW_EOF
               ? "empty input (or only blank and comment lines), expected a header naming "
                 "t,beta_x,beta_y,beta_z,phi_x,phi_y,phi_z"
               : in.msg);
        return EXIT_BAD_INPUT;
    }
    const long header_line = in.lineno;
    if (!replay_parse_header(line, &in.hdr, in.msg, sizeof in.msg)) {
        report(&in, header_line, "header: %s", in.msg);
        return EXIT_BAD_INPUT;
    }
    if (o.time_scale > 0.0) {
        if (in.hdr.t_unit_given && in.hdr.scale[0] != o.time_scale) {
            report(&in, header_line, "column %d: the header's unit of t contradicts --time-scale",
                   in.hdr.index[0] + 1);
            return EXIT_BAD_INPUT;
        }
        in.hdr.scale[0] = o.time_scale;
    }

    run_t run;
    memset(&run, 0, sizeof run);
    run.w = (writer_t){stdout, o.decimate, 0, o.full};
    if (o.out_path != NULL && strcmp(o.out_path, "-") != 0) {
        run.w.out = fopen(o.out_path, "w");
        if (run.w.out == NULL) {
            fprintf(stderr, "%s: cannot open output '%s': %s\n", prog, o.out_path,
                    strerror(errno));
            return EXIT_BAD_OPTION;
        }
    }
    fprintf(run.w.out, "%s\n", OUT_HEADER);

    /* the rate window: rows read ahead to estimate the rate from */
    int nwin = 0, err = 0;
    long err_line = 0;
    double v[REPLAY_NCOL];
    int missing = 0;
    while (nwin < REPLAY_RATE_WINDOW && (r = next_row(&in, line, v, &missing)) == ROW_OK) {
        memcpy(win_v[nwin], v, sizeof v);
        win_t[nwin] = v[0];
        win_missing[nwin] = missing;
        win_line[nwin] = in.lineno;
        ++nwin;
    }
    if (nwin < REPLAY_RATE_WINDOW && r == ROW_ERROR) {
        err = 1;
        err_line = in.lineno;
    }
    if (nwin == 0) {
        if (err) {
            report(&in, err_line, "%s", in.msg);
        } else {
            report(&in, in.lineno, "no samples (the header on line %ld, then no rows)",
                   header_line);
        }
        return EXIT_BAD_INPUT;
    }
    double dt = 0.0;
    if (nwin < 2) {
        if (err) {
            report(&in, err_line, "%s", in.msg);
        } else {
            report(&in, in.lineno, "need at least two rows to take the rate from t (and the "
                   "core differentiates the angles)");
        }
        return EXIT_BAD_INPUT;
    }
    if (o.rate_hz > 0.0) {
        dt = 1.0 / o.rate_hz;
    } else {
        dt = replay_estimate_period(win_t, nwin, o.time_tol);
        if (!(dt > 0.0)) {
            report(&in, win_line[1], "column %d (t): the time stamps do not increase",
                   in.hdr.index[0] + 1);
            return EXIT_BAD_INPUT;
        }
    }
    o.cfg.dt_s = (sins_real_t)dt;
    const int ir = replay_core_init(&o.cfg);
    if (ir != SINS_OK) {
        report(&in, win_line[nwin > 1 ? 1 : 0], "%s (rate %.3f Hz from %s)",
               ir == SINS_E_CONFIG ? "sample rate outside 50-4000 Hz or not accepted by the core"
                                   : "unsupported option",
               1.0 / dt, o.rate_hz > 0.0 ? "--rate" : "the t column");
        return EXIT_BAD_INPUT;
    }

    if (o.align_s > 0.0) {
        const double yaw = o.align_yaw * (o.rad ? 1.0 : DEG2RAD);
        if (!o.cfg.earth_rotation) {
            fprintf(stderr, "%s: --align needs --earth-rotation on (it finds the Earth rate)\n",
                    prog);
            return EXIT_BAD_OPTION;
        }
        if (replay_core_align_init(&o.cfg, o.align_s, o.have_align_yaw, yaw) != SINS_OK) {
            fprintf(stderr, "align: refused (bad_input): --align %g s at %.6g Hz is fewer than "
                    "%u samples\n", o.align_s, 1.0 / dt, SINS_ALIGN_MIN_SAMPLES);
            return EXIT_BAD_INPUT;
        }
        run.al.on = 1;
        run.al.k_end = replay_core_align_window_samples() - 1u;
    }
    const double t0 = win_t[0];
    int bad_slot = 0;
    double bad_t = 0.0;
    for (int i = 0; i < nwin && !bad_slot && !run.al.stop; ++i) {
        if (!replay_time_on_slot(t0, dt, i, win_t[i], o.time_tol)) {
            bad_slot = 1;
            err = 1;
            err_line = win_line[i];
            bad_t = win_t[i];
            break;
        }
        feed(&run, win_v[i], win_missing[i]);
    }
    while (!err && !run.al.stop && nwin == REPLAY_RATE_WINDOW) { /* the rest, streamed */
        r = next_row(&in, line, v, &missing);
        if (r == ROW_EOF) {
            break;
        }
        if (r == ROW_ERROR) {
            err = 1;
            err_line = in.lineno;
            break;
        }
        if (!replay_time_on_slot(t0, dt, run.k, v[0], o.time_tol)) {
            bad_slot = 1;
            err = 1;
            err_line = in.lineno;
            bad_t = v[0];
            break;
        }
        feed(&run, v, missing);
    }
    if (run.al.on && !run.al.done && !err) { /* the input ended inside the window */
        fprintf(stderr, "align: refused (bad_input): the input ended after %ld rows, the "
                "--align window needs %u\n", run.k, replay_core_align_window_samples());
        run.al.stop = 1;
        run.al.res.status = SINS_ALIGN_REFUSED;
    }
    if (run.k > 0 && !run.al.stop && replay_core_finish(&run.sol) == 1) {
        align_mark(&run);
        write_row(&run.w, run.t_pending, &run.sol);
    }
    int rc = 0;
    if (fflush(run.w.out) != 0 || ferror(run.w.out)) {
        fprintf(stderr, "%s: write error: %s\n", prog, strerror(errno));
        rc = 1;
    }
    if (err) {
        if (bad_slot) {
            const double t = bad_t;
            report(&in, err_line,
                   "column %d (t): uneven time step: t = %.9g s is %.3g periods from its slot "
                   "t0 + k/rate = %.9g s (row k = %ld, rate %.6g Hz %s; tolerance %.3g periods)",
                   in.hdr.index[0] + 1, t, ((t - t0) - (double)run.k * dt) / dt,
                   t0 + (double)run.k * dt, run.k, 1.0 / dt,
                   o.rate_hz > 0.0 ? "from --rate" : "estimated from the t column", o.time_tol);
        } else {
            report(&in, err_line, "%s", in.msg);
        }
        rc = EXIT_BAD_INPUT;
    }
    if (rc == 0 && run.al.stop) {
        rc = (run.al.res.status == SINS_ALIGN_UNCERTAIN) ? EXIT_ALIGN_UNCERTAIN : EXIT_BAD_INPUT;
    }
    if (run.w.out != stdout) {
        fclose(run.w.out);
    }
    if (in.f != stdin) {
        fclose(in.f);
    }
    return rc;
}
