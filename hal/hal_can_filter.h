/*
 * hal_can_filter.h - what every port does alike with the filter list of hal_can_set_filters:
 * validate it, and (a port that filters in software) match an ID against it.
 */
#ifndef HAL_CAN_FILTER_H
#define HAL_CAN_FILTER_H

#include <stdint.h>

#include "hal_can.h"

/* 0 when filters[0..n) is a valid list (n in 1..HAL_CAN_FILTERS_MAX, 11-bit IDs and masks),
 * else -EINVAL (22). */
static inline int hal_can_filters_check(const hal_can_filter_t *filters, uint32_t n)
{
    if (filters == 0 || n == 0u || n > HAL_CAN_FILTERS_MAX) {
        return -22;
    }
    for (uint32_t i = 0; i < n; ++i) {
        if (filters[i].id > 0x7FFu || filters[i].mask > 0x7FFu) {
            return -22;
        }
    }
    return 0;
}

/* 1 when a frame with this ID passes filters[0..n) (n == 0: no list, every frame passes). */
static inline int hal_can_filters_pass(const hal_can_filter_t *filters, uint32_t n, uint32_t id)
{
    for (uint32_t i = 0; i < n; ++i) {
        if ((id & filters[i].mask) == (filters[i].id & filters[i].mask)) {
            return 1;
        }
    }
    return n == 0u;
}

#endif /* HAL_CAN_FILTER_H */
