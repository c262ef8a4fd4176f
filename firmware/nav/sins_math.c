/* sins_math.c - the non-inline parts of sins_math.h. */
#include "sins_math.h"

static sins_real_t det3(const sins_m3_t *A)
{
    return A->m[0][0] * (A->m[1][1] * A->m[2][2] - A->m[1][2] * A->m[2][1])
         - A->m[0][1] * (A->m[1][0] * A->m[2][2] - A->m[1][2] * A->m[2][0])
         + A->m[0][2] * (A->m[1][0] * A->m[2][1] - A->m[1][1] * A->m[2][0]);
}

/* Cramer's rule: x_j = det(A with column j replaced by b) / det(A). 3 + 9 cofactors, ~60 flops. */
sins_real_t sins_solve3(const sins_m3_t *A, const sins_real_t b[3], sins_real_t det_min,
                        sins_real_t x[3])
{
    const sins_real_t det = det3(A);
    if (!(SINS_FABS(det) > det_min)) { /* also catches a NaN determinant */
        return det;
    }
    for (int j = 0; j < 3; ++j) {
        sins_m3_t Aj;
        for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c) {
                Aj.m[r][c] = (c == j) ? b[r] : A->m[r][c];
            }
        }
        x[j] = det3(&Aj) / det;
    }
    return det;
}
