/*
 * fuzz_step.c - libFuzzer target: the core on random configurations and samples. Input: 1 byte
 * model, 1 byte rate selector and options, 12 bytes of parameter perturbations (bytes 11-13 also
 * set a dry friction Qco > 0 on odd values), then records of 6 floats (raw bytes: any float, NaN
 * and infinities included) and a flag byte: bit 0 missing; bit 1 the floats mapped into the
 * angle range (angle_max sin v: in range but mostly implausible, spikes); bit 2 one channel
 * (bits 5-7) at exactly +-angle_max (saturating the instrument); bits 3-4 the record pushed
 * 1, 2, 4 or 8 times (gaps of any length, held inputs). Checked: sins_init either accepts or
 * refuses; every solution is finite, or its status says which part was held; its rate and force
 * are within the plausibility limits (what the check guarantees); SINS_ST_IMPLAUSIBLE comes
 * with the rejection or the hold; the navigation state never goes non-finite.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "sins.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static int finite3(const sins_real_t v[3])
{
    return SINS_ISFINITE(v[0]) && SINS_ISFINITE(v[1]) && SINS_ISFINITE(v[2]);
}

static void check(const sins_config_t *cfg, const sins_solution_t *s)
{
    for (int j = 0; j < 3; ++j) {
        if (SINS_FABS(s->omega_body_radps[j]) > cfg->omega_max_radps
            || SINS_FABS(s->W_body_mps2[j]) > cfg->force_max_mps2) {
            abort();
        }
    }
    if ((s->status & SINS_ST_IMPLAUSIBLE)
        && !(s->status & (SINS_ST_INPUT_REJECTED | SINS_ST_OMEGA_HELD))) {
        abort();
    }
    if (!finite3(s->omega_body_radps) && !(s->status & SINS_ST_OMEGA_HELD)) {
        abort();
    }
    if (!finite3(s->W_body_mps2) && !(s->status & SINS_ST_ACC_SINGULAR)) {
        abort();
    }
    for (int j = 0; j < 3; ++j) {
        if (!SINS_ISFINITE(s->V_launch_mps[j].hi) || !SINS_ISFINITE(s->R_launch_m[j].hi)) {
            abort();
        }
    }
    if (!SINS_ISFINITE(s->pitch_rad) || !SINS_ISFINITE(s->yaw_rad) || !SINS_ISFINITE(s->roll_rad)) {
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 14u) {
        return 0;
    }
    sins_config_t cfg;
    sins_config_default(&cfg);
    cfg.model = (sins_model_t)(data[0] % 3u);
    static const float rates[] = {50.0f, 100.0f, 400.0f, 1000.0f, 4000.0f, 10.0f, 8000.0f, 0.0f};
    cfg.dt_s = (sins_real_t)(1.0f / rates[data[1] % 8u]); /* 10, 8000 and inf: refused */
    cfg.gravity = (data[1] & 8u) ? SINS_GRAVITY_FLAT : SINS_GRAVITY_EARTH;
    cfg.earth_rotation = (data[1] & 16u) ? 0 : 1;
    for (int i = 0; i < 3; ++i) { /* parameters scaled by 1/2 .. 2 (and some zeroed) */
        const sins_real_t kg = (sins_real_t)(0.5 + data[2 + i] / 170.0);
        const sins_real_t ka = (sins_real_t)(0.5 + data[5 + i] / 170.0);
        cfg.params.gyro[i].C *= kg;
        cfg.params.gyro[i].b *= (data[8 + i] == 255u) ? (sins_real_t)0 : kg;
        cfg.params.accel[i].ky *= ka;
        /* friction up to 4 m/s^2 equivalent (Qco / (m L)): the default is 0, so scaling it
         * never fuzzed friction */
        const sins_real_t mL = cfg.params.accel[i].m * cfg.params.accel[i].L;
        cfg.params.accel[i].Qco = (data[11 + i] & 1u) ? mL * (sins_real_t)(data[11 + i] >> 1) / 32
                                                      : (sins_real_t)0;
    }
    if (!(data[1] & 32u)) { /* the limits follow the perturbed instruments (else the defaults) */
        sins_config_limits_from_params(&cfg);
    }
    static sins_state_t st;
    if (sins_init(&st, &cfg) != SINS_OK) {
        return 0;
    }
    sins_solution_t sol;
    const size_t rec = 6u * sizeof(float) + 1u;
    for (size_t off = 14u; off + rec <= size; off += rec) {
        sins_sample_t smp;
        float v[6];
        memcpy(v, data + off, sizeof v);
        const uint8_t flag = data[off + 6u * sizeof(float)];
        sins_real_t x[6];
        for (int j = 0; j < 6; ++j) {
            x[j] = (sins_real_t)v[j];
            if ((flag & 2u) && SINS_ISFINITE(x[j])) {
                x[j] = cfg.angle_max_rad * SINS_SIN(x[j]);
            }
        }
        if (flag & 4u) {
            const int ch = (flag >> 5) % 6;
            x[ch] = (flag & 16u) ? -cfg.angle_max_rad : cfg.angle_max_rad;
        }
        for (int j = 0; j < 3; ++j) {
            smp.beta_rad[j] = x[j];
            smp.phi_rad[j] = x[3 + j];
        }
        smp.missing = flag & 1u;
        const int reps = 1 << ((flag >> 3) & 3u);
        for (int r = 0; r < reps; ++r) {
            if (sins_step(&st, &smp, &sol) == 1) {
                check(&cfg, &sol);
            }
        }
    }
    if (sins_finish(&st, &sol) == 1) {
        check(&cfg, &sol);
    }
    return 0;
}
