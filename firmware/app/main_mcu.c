/*
 * main_mcu.c - the navigation node on a bare-metal MCU: node_service (sins_node.h) as on Linux,
 * on the port chosen by the build (hal/stm32f4: bxCAN, TIM2); sleeps in WFI (hal_can_wait).
 */
#include <stdint.h>

#include "hal_can.h"
#include "hal_time.h"
#include "sins_node.h"

static sins_node_t node;

int main(void)
{
    static hal_can_filter_t filt[HAL_CAN_FILTERS_MAX]; /* static: not on the budgeted stack */
    const uint32_t nf = node_rx_filters(filt, HAL_CAN_FILTERS_MAX);
    if (hal_can_set_filters(filt, nf) != 0 || hal_can_open("can1") != 0) {
        for (;;) { /* no bus: nothing to do; a watchdog would restart here */
        }
    }
    node_init(&node);
    node_set_bus(&node, 1000000u, 80u); /* bxCAN at 1 Mbit/s (hal_can_bxcan.c) */
    for (;;) { /* the loop is node_service's (sins_node.h); here only the sleep (WFI) */
        const int64_t wait_us = node_service(&node, hal_time_now_us());
        (void)hal_can_wait(wait_us < 0 ? 0 : wait_us);
    }
}
