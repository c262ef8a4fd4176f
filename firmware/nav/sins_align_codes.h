/* sins_align_codes.h - the alignment's status and refusal codes (issue 14), one definition for
 * the float/double alignment (sins_align.h) and the integer one (fixed/sins_q_align.h); the
 * reason is also the node's ALIGN_RESULT code. No arithmetic type here. */
#ifndef SINS_ALIGN_CODES_H
#define SINS_ALIGN_CODES_H

typedef enum {
    SINS_ALIGN_OK = 0,
    SINS_ALIGN_UNCERTAIN = 1,   /* azimuth not resolved (1-sigma > 5 deg): level only, no M */
    SINS_ALIGN_REFUSED = 2
} sins_align_status_t;

/* Refusal reasons in the contract's order (0: none). Also the node's ALIGN_RESULT code. */
typedef enum {
    SINS_ALIGN_R_NONE = 0,
    SINS_ALIGN_R_BAD_INPUT = 1,
    SINS_ALIGN_R_ACCELERATION = 2,
    SINS_ALIGN_R_ROTATION = 3,
    SINS_ALIGN_R_RATE = 4,
    SINS_ALIGN_R_GEOMETRY = 5
} sins_align_reason_t;

#endif /* SINS_ALIGN_CODES_H */
