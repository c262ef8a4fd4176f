/*
 * main_linux.c - the navigation node as a Linux process on SocketCAN:
 *   sins_node [--if CANIF] [--bitrate BPS] [--bus-load-max PCT] [--cpu N] [--rt-prio P]
 * (--help: the options). Lockstep mode steps on the frames; real-time mode on its own tick
 * (hal_time). SIGINT/SIGTERM send a last HEALTH pair and exit 0.
 */
#define _GNU_SOURCE /* sched_setaffinity, CPU_SET */
#include <errno.h>
#include <getopt.h>
#include <sched.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <stdio.h>
#include <stdlib.h>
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

#ifndef SINS_VERSION
#define SINS_VERSION "unknown"
#endif

typedef struct {
    const char *ifname;
    uint32_t bitrate_bps;  /* the bus INIT_APPLY checks a real-time configuration against */
    uint32_t load_max_pct;
    int cpu;          /* -1: any CPU */
    uint32_t rt_prio; /* 0: the default scheduler */
} node_args_t;

static void usage(FILE *f)
{
    fprintf(f,
        "usage: sins_node [options]   (%s build)\n"
        "The navigation node on a SocketCAN interface: protocol firmware/proto/sins.dbc,\n"
        "commands CMD/INIT_* from the plant, solutions NAV_* (docs/can.md).\n"
        "\n"
        "Options (--opt VALUE or --opt=VALUE):\n"
        "  -i, --if CANIF           interface (default vcan0; a real adapter: can0)\n"
        "  -b, --bitrate BPS        the bus's bit rate, 0 for no limit (default 1000000)\n"
        "  -l, --bus-load-max PCT   INIT_APPLY refuses a real-time rate and decimation whose\n"
        "                           worst-case bus load (stuffed frames) exceeds PCT %% of\n"
        "                           BPS, ack_result E_BUS_LOAD (default 80; 1..100)\n"
        "  -c, --cpu N              run on CPU N only (sched_setaffinity; 0..1023)\n"
        "  -r, --rt-prio P          real-time scheduling: SCHED_FIFO at priority P (1..99),\n"
        "                           memory locked (mlockall), timer slack 1 ns (needs root\n"
        "                           or CAP_SYS_NICE and CAP_IPC_LOCK)\n"
        "  -h, --help               this text\n"
        "  -V, --version            the version\n"
        "\n"
        "SIGINT/SIGTERM send a last HEALTH pair and exit 0. Exit status 1: bad option or the\n"
        "interface cannot be opened, or --cpu/--rt-prio refused.\n",
        SINS_REAL_NAME);
}

/* A whole number in [lo, hi] filling all of s. */
static int parse_u32(const char *s, unsigned long lo, unsigned long hi, uint32_t *out)
{
    char *end = NULL;
    const unsigned long v = strtoul(s, &end, 10);
    if (end == s || *end != '\0' || s[0] == '-' || v < lo || v > hi) {
        return 0;
    }
    *out = (uint32_t)v;
    return 1;
}

/* Returns 1: run; 0: --help or --version shown (exit 0); -1: bad usage (exit 1). */
static int parse_args(int argc, char **argv, node_args_t *a)
{
    static const struct option longopts[] = {
        {"if", required_argument, NULL, 'i'},
        {"bitrate", required_argument, NULL, 'b'},
        {"bus-load-max", required_argument, NULL, 'l'},
        {"cpu", required_argument, NULL, 'c'},
        {"rt-prio", required_argument, NULL, 'r'},
        {"help", no_argument, NULL, 'h'},
        {"version", no_argument, NULL, 'V'},
        {NULL, 0, NULL, 0},
    };
    a->ifname = "vcan0";
    a->bitrate_bps = 1000000u;
    a->load_max_pct = 80u;
    a->cpu = -1;
    a->rt_prio = 0u;
    int c;
    uint32_t cpu = 0u;
    while ((c = getopt_long(argc, argv, "i:b:l:c:r:hV", longopts, NULL)) != -1) {
        switch (c) {
        case 'i':
            a->ifname = optarg;
            break;
        case 'b':
            if (!parse_u32(optarg, 0ul, 1000000ul, &a->bitrate_bps)) {
                fprintf(stderr, "sins_node: --bitrate needs 0..1000000 bit/s, got '%s'\n", optarg);
                return -1;
            }
            break;
        case 'l':
            if (!parse_u32(optarg, 1ul, 100ul, &a->load_max_pct)) {
                fprintf(stderr, "sins_node: --bus-load-max needs 1..100 %%, got '%s'\n", optarg);
                return -1;
            }
            break;
        case 'c':
            if (!parse_u32(optarg, 0ul, CPU_SETSIZE - 1ul, &cpu)) {
                fprintf(stderr, "sins_node: --cpu needs 0..%d, got '%s'\n", CPU_SETSIZE - 1,
                        optarg);
                return -1;
            }
            a->cpu = (int)cpu;
            break;
        case 'r':
            if (!parse_u32(optarg, 1ul, 99ul, &a->rt_prio)) {
                fprintf(stderr, "sins_node: --rt-prio needs 1..99, got '%s'\n", optarg);
                return -1;
            }
            break;
        case 'h':
            usage(stdout);
            return 0;
        case 'V':
            printf("sins_node %s (%s build)\n", SINS_VERSION, SINS_REAL_NAME);
            return 0;
        default: /* getopt_long has named the option */
            fprintf(stderr, "usage: sins_node [--if CANIF] [--bitrate BPS] [--bus-load-max PCT] "
                            "[--cpu N] [--rt-prio P] (see --help)\n");
            return -1;
        }
    }
    if (optind < argc) {
        fprintf(stderr, "sins_node: unexpected argument '%s' (see --help)\n", argv[optind]);
        return -1;
    }
    return 1;
}

/* --cpu and --rt-prio: a real-time node on a CPU of its own, so that a sample's frames wake it
 * at once (docs/hil.md: the CAN VM's latency figures). 0, or -1 with the cause named. */
static int set_realtime(const node_args_t *a)
{
    if (a->cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET((size_t)a->cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) != 0) {
            fprintf(stderr, "sins_node: --cpu %d: %s\n", a->cpu, strerror(errno));
            return -1;
        }
    }
    if (a->rt_prio > 0u) {
        const struct sched_param sp = {.sched_priority = (int)a->rt_prio};
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0
            || mlockall(MCL_CURRENT | MCL_FUTURE) != 0
            || prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL) != 0) {
            fprintf(stderr, "sins_node: --rt-prio %u: %s\n", (unsigned)a->rt_prio, strerror(errno));
            return -1;
        }
    }
    return 0;
}

int main(int argc, char **argv)
{
    node_args_t args;
    const int pa = parse_args(argc, argv, &args);
    if (pa <= 0) {
        return pa < 0 ? 1 : 0;
    }
    const char *ifname = args.ifname;
    if (set_realtime(&args) != 0) {
        return 1;
    }
    hal_can_filter_t filt[HAL_CAN_FILTERS_MAX];
    const uint32_t nf = node_rx_filters(filt, HAL_CAN_FILTERS_MAX);
    (void)hal_can_set_filters(filt, nf); /* the node's IDs: 2 filters, always accepted */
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
    node_set_bus(&node, args.bitrate_bps, args.load_max_pct);
    fprintf(stderr, "sins_node: listening on %s (%s build)\n", ifname, SINS_REAL_NAME);
    int rx_error = 0;
    while (!stop_requested) { /* the loop is node_service's (sins_node.h); here only the wait */
        const int64_t wait_us = node_service(&node, hal_time_now_us());
        const int r = (wait_us < 0) ? (int)wait_us : hal_can_wait(wait_us);
        if (r < 0) {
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
