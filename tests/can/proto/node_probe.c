/* node_probe.c - the node on the fake HAL, driven over stdin/stdout for tests/can/proto: each
 * input line "ID HEX16" is one received frame (then node_service at 1 ms steps); every frame
 * the node sends is printed as "ID HEX16". Built by the test against a regenerated DBC. */
#include <inttypes.h>
#include <stdio.h>

#include "hal_fake.h"
#include "sins_node.h"

static sins_node_t node;

int main(void)
{
    hal_fake_reset();
    node_init(&node);
    unsigned id;
    char hex[17];
    uint64_t t_us = 1000u;
    while (scanf("%x %16s", &id, hex) == 2) {
        hal_can_frame_t f = {0};
        f.id = id;
        f.dlc = 8u;
        for (int j = 0; j < 8; ++j) {
            unsigned b = 0;
            (void)sscanf(hex + 2 * j, "%2x", &b);
            f.data[j] = (uint8_t)b;
        }
        hal_fake_set_time_us(t_us);
        (void)hal_fake_inject(&f);
        (void)node_service(&node, t_us);
        t_us += 1000u;
        hal_can_frame_t o;
        while (hal_fake_pop_sent(&o) == 1) {
            printf("%03" PRIx32 " ", o.id);
            for (int j = 0; j < 8; ++j) {
                printf("%02x", o.data[j]);
            }
            printf("\n");
        }
    }
    return 0;
}
