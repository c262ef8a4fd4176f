/*
 * fuzz_step_q.c - libFuzzer target: the fixed-point core on random configurations and samples
 * under UBSan, where a signed overflow (the fixed build's NaN) is an error. Input: 1 byte model,
 * 1 byte rate and options, 12 bytes of coefficient perturbations (bytes 11-13 also set a dry
 * friction on odd values), then records of 6 raw int32 angles (any value, in range or not) and
 * a flag byte: bit 0 missing; bit 1 the raw values (else shifted right by 3: mostly in range,
 * spikes); bit 2 one channel (bits 5-7) at exactly +-angle_max; bits 3-4 the record pushed 1, 2,
 * 4 or 8 times (gaps of any length). Checked: sins_q_init accepts or refuses; nothing overflows;
 * every solution's rate and force are within the plausibility limits; SINS_ST_IMPLAUSIBLE comes
 * with the rejection or the hold; the quaternion is unit to 1e-6 except within two steps of a
 * solution flagged saturated.
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "sins_q.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 14u) {
        return 0;
    }
    sins_q_config_t cfg;
    sins_q_config_default(&cfg);
    cfg.model = (sins_model_t)(data[0] % 3u);
    static const int32_t dt[] = {1374389535, 687194767, 171798692, 68719477, 17179869,
                                 INT32_MAX, 1, 0}; /* 50..4000 Hz, then refused */
    cfg.dt_s = dt[data[1] % 8u];
    cfg.gravity = (data[1] & 8u) ? SINS_GRAVITY_FLAT : SINS_GRAVITY_EARTH;
    cfg.earth_rotation = (data[1] & 16u) ? 0 : 1;
    for (int i = 0; i < 3; ++i) { /* coefficients scaled by 1/2 .. 2 (and some friction) */
        cfg.gyro[i].kC = (int32_t)((int64_t)cfg.gyro[i].kC * (85 + data[2 + i]) / 170);
        cfg.gyro[i].kD = (int32_t)((int64_t)cfg.gyro[i].kD * (85 + data[8 + i]) / 170);
        cfg.accel[i].kY = (int32_t)((int64_t)cfg.accel[i].kY * (85 + data[5 + i]) / 170);
        cfg.accel[i].kF = (data[11 + i] & 1u) ? (int32_t)(data[11 + i] >> 1) << (SINS_Q_KF_FRAC - 5)
                                              : 0; /* friction up to 4 m/s^2 equivalent */
    }
    static sins_q_state_t st;
    if (sins_q_init(&st, &cfg) != SINS_OK) {
        return 0;
    }
    sins_q_solution_t sol;
    const size_t rec = 6u * sizeof(int32_t) + 1u;
    int clean = 0;
    for (size_t off = 14u; off + rec <= size; off += rec) {
        sins_q_sample_t smp;
        int32_t v[6];
        memcpy(v, data + off, sizeof v);
        const uint8_t flag = data[off + rec - 1u];
        for (int j = 0; j < 6; ++j) {
            v[j] = (flag & 2u) ? v[j] : v[j] >> 3; /* mostly in range */
        }
        if (flag & 4u) {
            v[(flag >> 5) % 6] = (flag & 16u) ? -cfg.angle_max_rad : cfg.angle_max_rad;
        }
        for (int j = 0; j < 3; ++j) {
            smp.beta_rad[j] = v[j];
            smp.phi_rad[j] = v[3 + j];
        }
        smp.missing = flag & 1u;
        const int reps = 1 << ((flag >> 3) & 3u);
        int got = 0;
        for (int r = 0; r < reps; ++r) {
            if (sins_q_step(&st, &smp, &sol) == 1) {
                got = 1;
                for (int j = 0; j < 3; ++j) {
                    if (llabs(sol.omega_body_radps[j]) > cfg.omega_max_radps
                        || llabs(sol.W_body_mps2[j]) > cfg.force_max_mps2) {
                        abort();
                    }
                }
                if ((sol.status & SINS_ST_IMPLAUSIBLE)
                    && !(sol.status & (SINS_ST_INPUT_REJECTED | SINS_ST_OMEGA_HELD))) {
                    abort();
                }
                clean = (sol.status & SINS_ST_SATURATED) ? 0 : clean + 1;
            }
        }
        if (!got) {
            continue;
        }
        /* the first-order renormalisation squares the error each step: 2 clean steps after a
         * saturated one (a rotation clamped to 1 rad a step can leave |q| 4e-3 off) */
        if (clean >= 3) {
            int64_t n2 = 0;
            for (int i = 0; i < 4; ++i) {
                n2 += (int64_t)st.q_body2launch[i].v * st.q_body2launch[i].v;
            }
            const int64_t one = INT64_C(1) << 60, tol = INT64_C(1) << 41; /* 1e-6 */
            if (n2 > one + tol || n2 < one - tol) {
                abort();
            }
        }
    }
    (void)sins_q_finish(&st, &sol);
    return 0;
}
