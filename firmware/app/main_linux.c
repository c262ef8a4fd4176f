/*
 * main_linux.c - the navigation node as a Linux process on SocketCAN:
 *   sins_node [--if vcan0]
 * Lockstep mode steps on the frames; real-time mode on its own tick (hal_time). SIGINT/SIGTERM
 * send a last HEALTH pair and exit 0.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>

#include "hal_can.h"
#include "hal_time.h"
#include "sins_node.h"

static volatile sig_atomic_t stop_requested;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

int main(int argc, char **argv)
{
    const char *ifname = "vcan0";
    for (int i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--if") == 0 && i + 1 < argc) {
            ifname = argv[++i];
        } else {
            fprintf(stderr, "usage: %s [--if CANIF]\n", argv[0]);
            return 1;
        }
    }
    const int rc = hal_can_open(ifname);
    if (rc != 0) {
        fprintf(stderr, "sins_node: cannot open %s: %s (errno %d)\n", ifname, strerror(-rc), -rc);
        if (-rc == EAFNOSUPPORT || -rc == EPROTONOSUPPORT) { /* 97, 93: no AF_CAN here */
            fprintf(stderr, "sins_node: this kernel has no SocketCAN (modules can, can_raw); "
                            "run it in the CAN VM: tools/canvm/canvm.sh -- %s --if %s\n",
                    argv[0], ifname);
        } else if (-rc == ENODEV) { /* 19: no such interface */
            fprintf(stderr, "sins_node: no interface %s; create it: sudo modprobe vcan && "
                            "sudo ip link add dev %s type vcan && sudo ip link set up %s "
                            "(or run it in the CAN VM: tools/canvm/canvm.sh -- %s)\n",
                    ifname, ifname, ifname, argv[0]);
        }
        return 1;
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    static sins_node_t node;
    node_init(&node);
    fprintf(stderr, "sins_node: listening on %s (%s build)\n", ifname, SINS_REAL_NAME);
    int rx_error = 0;
    while (!stop_requested) {
        hal_can_frame_t f;
        int r = 0;
        /* Read the clock first, then take in every frame already queued, then step what is due
         * at that time: a frame that arrived before `now` is in the socket by then, so no stall
         * of this process (anywhere in the loop) turns frames it has not read yet into missing
         * samples. */
        uint64_t now = hal_time_now_us();
        while (!stop_requested && (r = hal_can_recv(&f, 0)) == 1) {
            /* in arrival order: first the ticks that were due before this frame arrived */
            const uint64_t t = f.t_us ? f.t_us : hal_time_now_us();
            (void)node_on_tick(&node, t);
            node_on_frame(&node, &f, t);
            now = (t > now) ? t : now; /* never step back in time */
        }
        if (r < 0) {
            rx_error = r;
            break;
        }
        const uint64_t next = node_on_tick(&node, now);
        int64_t timeout = 100000;
        if (next != UINT64_MAX) {
            timeout = (next > now) ? (int64_t)(next - now) : 0;
        }
        r = hal_can_recv(&f, timeout);
        if (r == 1) {
            const uint64_t t = f.t_us ? f.t_us : hal_time_now_us();
            (void)node_on_tick(&node, t);
            node_on_frame(&node, &f, t);
        } else if (r < 0) {
            rx_error = r;
            break;
        }
    }
    node_send_health(&node);
    hal_can_close();
    if (rx_error < 0) { /* the bus is gone (interface down, removed): not a clean end */
        fprintf(stderr, "sins_node: receive error on %s: %s (errno %d)\n", ifname,
                strerror(-rx_error), -rx_error);
        return 2;
    }
    return 0;
}
