/*
 * main_mcu.c - the navigation node on a bare-metal MCU: the same loop as main_linux.c, on the
 * port chosen by the build (hal/stm32f4: bxCAN, TIM2). Sleeps in WFI between frames and ticks.
 */
#include <stdint.h>

#include "hal_can.h"
#include "hal_time.h"
#include "sins_node.h"

static sins_node_t node;

int main(void)
{
    if (hal_can_open("can1") != 0) {
        for (;;) { /* no bus: nothing to do; a watchdog would restart here */
        }
    }
    node_init(&node);
    node_set_bus(&node, 1000000u, 80u); /* bxCAN at 1 Mbit/s (hal_can_bxcan.c) */
    for (;;) {
        hal_can_frame_t f;
        while (hal_can_recv(&f, 0) == 1) { /* in arrival order, ticks due before each */
            (void)node_on_tick(&node, f.t_us);
            node_on_frame(&node, &f, f.t_us);
        }
        const uint64_t now = hal_time_now_us();
        const uint64_t next = node_on_tick(&node, now);
        const int64_t timeout = (next == UINT64_MAX) ? 100000 : (next > now) ? (int64_t)(next - now) : 0;
        if (hal_can_recv(&f, timeout) == 1) {
            (void)node_on_tick(&node, f.t_us);
            node_on_frame(&node, &f, f.t_us);
        }
    }
}
