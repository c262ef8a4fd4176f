/*
 * canplay - plays a frame schedule onto a SocketCAN interface in real time and records the
 * whole bus, for the soak at rates a Python sender cannot hold inside a TCG VM (sim/hil_bus.py
 * builds the schedule and reads the results; the plant model stays in Python).
 *
 *   canplay [--lockstep STATUS_ID] IFACE SCHEDULE SENT LOG STALE_US [CANDUMP]
 *
 * --lockstep (the lockstep runs, as fast as the node answers): no clock; t_us holds each entry's
 * sample k, and after an entry flagged CANPLAY_WAIT the player waits (2 s at most, else exit 1)
 * for the node's frame STATUS_ID (NAV_STATUS, from the DBC) naming sample k - 1 in its first 4
 * bytes (sample_index, modulo 2^32); SENT then holds each entry's CLOCK_REALTIME send time in ns.
 *
 * SCHEDULE: records of struct canplay_entry below (little-endian, packed), in time order. Each frame is
 * sent at t0 + t_us (t0: when the first frame really left, as the node anchors its ticks there;
 * CLOCK_MONOTONIC, absolute sleeps then a short busy wait); a frame with `fresh` set is dropped
 * instead when it is more than STALE_US late (a sensor
 * does not send a stale sample). SENT: one int64 per entry, its lateness in ns when it was sent,
 * or -1 if dropped. LOG: every frame seen on the bus, its own ones too, as struct canplay_rec with the
 * kernel's receive time (SO_TIMESTAMPNS, CLOCK_REALTIME ns); the first record is a marker
 * (id 0xFFFFFFFF) holding t0 in CLOCK_REALTIME ns; an extended (29-bit) ID is recorded with
 * CAN_EFF_FLAG (bit 31), a remote frame with CAN_RTR_FLAG (bit 30), as Linux's can_id. CANDUMP:
 * the same frames as a `candump -L` text log (8-digit IDs for extended frames). A schedule whose
 * size is not a whole number of entries is refused. Exit status 0, or 1 with a message (every
 * exit frees and closes what it had). Records: canplay_fmt.h.
 *
 * Environment (the CAN VM forwards SINS_*): SINS_CANPLAY_SPIN_US, how long before a frame's time
 * the player stops sleeping and spins (default 300); SINS_CANPLAY_CPU, the one CPU it runs on;
 * SINS_CANPLAY_RT_PRIO, SCHED_FIFO at that priority (1..99) with its memory locked and a 1 ns
 * timer slack (root or CAP_SYS_NICE, CAP_IPC_LOCK; refused with a message otherwise).
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "canplay_fmt.h"

static int64_t now_ns(clockid_t c)
{
    struct timespec ts;
    clock_gettime(c, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static struct canplay_rec *log_buf;
static size_t log_n, log_cap;
static int log_full; /* the bus log could not grow: frames went unrecorded (exit 1) */
/* lockstep: the status frame's ID (-1: none), the sample index awaited, whether it came */
static long status_id = -1;
static uint32_t status_want;
static int status_hit;

/* Reads every frame waiting on the socket into the log (when it cannot grow, log_full). */
static void drain(int fd)
{
    for (;;) {
        struct can_frame f;
        union {
            char buf[CMSG_SPACE(sizeof(struct timespec))];
            struct cmsghdr align;
        } ctrl;
        struct iovec iov = {&f, sizeof f};
        struct msghdr m;
        memset(&m, 0, sizeof m);
        m.msg_iov = &iov;
        m.msg_iovlen = 1;
        m.msg_control = ctrl.buf;
        m.msg_controllen = sizeof ctrl.buf;
        const ssize_t r = recvmsg(fd, &m, MSG_DONTWAIT);
        if (r < (ssize_t)sizeof f) {
            return;
        }
        if (log_n == log_cap) {
            struct canplay_rec *nb = (log_cap > SIZE_MAX / 2u / sizeof *nb)
                                         ? NULL
                                         : realloc(log_buf, 2u * log_cap * sizeof *nb);
            if (nb == NULL) {
                log_full = 1;
                continue; /* keep the socket drained; the run fails at the end */
            }
            log_buf = nb;
            log_cap *= 2u;
        }
        struct canplay_rec *e = &log_buf[log_n++];
        memset(e, 0, sizeof *e);
        e->t_ns = now_ns(CLOCK_REALTIME);
        for (struct cmsghdr *c = CMSG_FIRSTHDR(&m); c != NULL; c = CMSG_NXTHDR(&m, c)) {
            if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_TIMESTAMPNS) {
                struct timespec ts;
                memcpy(&ts, CMSG_DATA(c), sizeof ts);
                e->t_ns = (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
            }
        }
        e->id = canplay_rec_id(f.can_id);
        e->dlc = f.can_dlc;
        e->own = (m.msg_flags & MSG_CONFIRM) != 0;
        memcpy(e->data, f.data, 8);
        if (!e->own && (long)e->id == status_id && f.can_dlc == 8) {
            const uint32_t k = (uint32_t)f.data[0] | (uint32_t)f.data[1] << 8
                               | (uint32_t)f.data[2] << 16 | (uint32_t)f.data[3] << 24;
            status_hit |= (k == status_want);
        }
    }
}

/* The schedule's start: the kernel's timestamp of the first frame (its own copy, as the node
 * stamps what it receives), not when write() returned: a vCPU stalled inside the write once put
 * the player 11 ms behind the node's ticks for a whole run (every frame late to the node). The
 * first frame is due at t0 + its own t_us, so t0 is that stamp less t_us (canplay_anchor_ns).
 * Falls back to the write's return (t0 + late_ns) when the copy does not come within 100 ms. */
static void anchor(int fd, const struct canplay_entry *first, int64_t *t0, int64_t *t0_real,
                   int64_t late_ns)
{
    const int64_t end = now_ns(CLOCK_MONOTONIC) + 100000000;
    while (now_ns(CLOCK_MONOTONIC) < end) {
        drain(fd);
        for (size_t j = 1; j < log_n; ++j) {
            const struct canplay_rec *e = &log_buf[j];
            if (e->own && e->id == first->id && memcmp(e->data, first->data, 8) == 0) {
                const int64_t mono_to_real = now_ns(CLOCK_REALTIME) - now_ns(CLOCK_MONOTONIC);
                *t0_real = canplay_anchor_ns(e->t_ns, first->t_us);
                *t0 = *t0_real - mono_to_real;
                return;
            }
        }
    }
    fprintf(stderr, "canplay: no echo of the first frame within 100 ms: anchored on write()\n");
    *t0 += late_ns;
    *t0_real += late_ns;
}

/* Lockstep: waits until drain() has seen the awaited status frame; 0 after timeout_ns. */
static int wait_status(int fd, int64_t timeout_ns)
{
    const int64_t end = now_ns(CLOCK_MONOTONIC) + timeout_ns;
    for (;;) {
        drain(fd);
        if (status_hit) {
            return 1;
        }
        const int64_t left = end - now_ns(CLOCK_MONOTONIC);
        if (left <= 0) {
            return 0;
        }
        struct pollfd p = {fd, POLLIN, 0};
        (void)poll(&p, 1, left > 100000000 ? 100 : (int)(left / 1000000) + 1);
    }
}

/* A whole number in [lo, hi] from the environment variable `name`; `dflt` when unset or empty;
 * -1 (with a message) when it is not one. */
static long long env_number(const char *name, long long lo, long long hi, long long dflt)
{
    const char *s = getenv(name);
    if (s == NULL || *s == '\0') {
        return dflt;
    }
    char *end = NULL;
    errno = 0;
    const long long v = strtoll(s, &end, 10);
    if (*end != '\0' || errno != 0 || v < lo || v > hi) {
        fprintf(stderr, "canplay: %s '%s': needs %lld..%lld\n", name, s, lo, hi);
        return -1;
    }
    return v;
}

/* SINS_CANPLAY_CPU and SINS_CANPLAY_RT_PRIO (-1: unset): 0, or -1 with the cause named. */
static int set_realtime(long long cpu, long long prio)
{
    if (cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET((size_t)cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) != 0) {
            fprintf(stderr, "canplay: SINS_CANPLAY_CPU %lld: %s\n", cpu, strerror(errno));
            return -1;
        }
    }
    if (prio > 0) {
        const struct sched_param sp = {.sched_priority = (int)prio};
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0 || mlockall(MCL_CURRENT | MCL_FUTURE) != 0
            || prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL) != 0) {
            fprintf(stderr, "canplay: SINS_CANPLAY_RT_PRIO %lld: %s\n", prio, strerror(errno));
            return -1;
        }
    }
    return 0;
}

/* Sends one entry's frame (retrying a full queue, draining the bus meanwhile): 0, or -1. */
static int send_entry(int fd, const struct canplay_entry *e)
{
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = e->id;
    f.can_dlc = e->dlc;
    memcpy(f.data, e->data, 8);
    for (int tries = 0; write(fd, &f, sizeof f) != (ssize_t)sizeof f; ++tries) {
        if (tries > 1000 || (errno != ENOBUFS && errno != EAGAIN)) {
            fprintf(stderr, "canplay: write: %s\n", strerror(errno));
            return -1;
        }
        drain(fd);
    }
    return 0;
}

/* Real time: each entry at t0 + t_us (sleep to spin_ns before it, then spin, draining the bus);
 * a stale `fresh` entry dropped (sent[i] = -1), else its lateness. 0, or -1 on a write error. */
static int play_realtime(int fd, const struct canplay_entry *sch, int64_t *sent, size_t n,
                         int64_t stale_ns, int64_t spin_ns)
{
    int64_t t0 = now_ns(CLOCK_MONOTONIC) + 20000000;
    int64_t t0_real = now_ns(CLOCK_REALTIME) + 20000000;
    log_buf[0].t_ns = t0_real;
    for (size_t i = 0; i < n; ++i) {
        const int64_t target = t0 + (int64_t)sch[i].t_us * 1000;
        int64_t t = now_ns(CLOCK_MONOTONIC);
        if (target - t > spin_ns) {
            const int64_t wake = target - spin_ns;
            struct timespec ts = {(time_t)(wake / 1000000000), (long)(wake % 1000000000)};
            while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
            }
        }
        drain(fd);
        while ((t = now_ns(CLOCK_MONOTONIC)) < target) {
            drain(fd);
        }
        /* the first frame always goes: it starts the schedule (anchor), as it starts the
         * node's clock; dropped as stale, it left the player on its nominal start, up to the
         * staleness limit off the node's ticks (every later frame early or late to the node) */
        if (i > 0 && (sch[i].fresh & CANPLAY_FRESH) && t - target > stale_ns) {
            sent[i] = -1;
            continue;
        }
        if (send_entry(fd, &sch[i]) != 0) {
            return -1;
        }
        sent[i] = now_ns(CLOCK_MONOTONIC) - target;
        if (i == 0) { /* the schedule starts when the first frame really left (the node's too) */
            anchor(fd, &sch[0], &t0, &t0_real, sent[0]);
            log_buf[0].t_ns = t0_real;
            sent[0] = 0;
        }
    }
    return 0;
}

/* Lockstep: each entry as soon as the node answered the one flagged CANPLAY_WAIT before it;
 * sent[i] its CLOCK_REALTIME send time. 0, or -1 (a write error, or no answer in 2 s: the
 * entries not sent keep main's -1). */
static int play_lockstep(int fd, const struct canplay_entry *sch, int64_t *sent, size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        if (sch[i].fresh & CANPLAY_WAIT) { /* armed before the send: the answer may be quick */
            status_want = (uint32_t)(sch[i].t_us - 1u);
            status_hit = 0;
        }
        drain(fd);
        if (send_entry(fd, &sch[i]) != 0) {
            return -1;
        }
        sent[i] = now_ns(CLOCK_REALTIME);
        if ((sch[i].fresh & CANPLAY_WAIT) && !wait_status(fd, 2000000000)) {
            fprintf(stderr, "canplay: lockstep: no solution for sample %u\n", status_want);
            return -1; /* the entries after it stay -1 */
        }
    }
    return 0;
}

/* SENT, LOG and the optional CANDUMP text: 0, or -1 with a message. */
static int write_results(char **argv, int with_candump, const int64_t *sent, size_t n)
{
    int rc = 0;
    FILE *o = fopen(argv[3], "wb");
    FILE *l = fopen(argv[4], "wb");
    if (o == NULL || l == NULL || fwrite(sent, sizeof *sent, n, o) != n
        || fwrite(log_buf, sizeof *log_buf, log_n, l) != log_n) {
        fprintf(stderr, "canplay: cannot write the results\n");
        rc = -1;
    }
    if (o != NULL && fclose(o) != 0) {
        rc = -1;
    }
    if (l != NULL && fclose(l) != 0) {
        rc = -1;
    }
    if (rc == 0 && with_candump) {
        FILE *c = fopen(argv[6], "w");
        if (c == NULL) {
            fprintf(stderr, "canplay: %s: %s\n", argv[6], strerror(errno));
            return -1;
        }
        for (size_t i = 1; i < log_n; ++i) {
            char text[96];
            canplay_candump_line(text, sizeof text, &log_buf[i], argv[1]);
            fprintf(c, "%s\n", text);
        }
        if (fclose(c) != 0) {
            fprintf(stderr, "canplay: %s: cannot write\n", argv[6]);
            rc = -1;
        }
    }
    return rc;
}

/* The schedule file: its entries in a new buffer (*out, *n), or -1 with a message. */
static int read_schedule(const char *path, struct canplay_entry **out, size_t *n)
{
    FILE *sf = fopen(path, "rb");
    if (sf == NULL) {
        fprintf(stderr, "canplay: %s: %s\n", path, strerror(errno));
        return -1;
    }
    const long bytes = (fseek(sf, 0, SEEK_END) == 0) ? ftell(sf) : -1L;
    const long entries = canplay_entries(bytes);
    if (entries < 0 || fseek(sf, 0, SEEK_SET) != 0) {
        fprintf(stderr, "canplay: %s: %ld bytes is not a whole number of %zu-byte entries "
                "(%ld trailing bytes): refused\n", path, bytes, sizeof(struct canplay_entry),
                bytes < 0 ? 0L : bytes % (long)sizeof(struct canplay_entry));
        (void)fclose(sf);
        return -1;
    }
    *n = (size_t)entries;
    *out = malloc(*n * sizeof **out + 1u);
    if (*out == NULL || fread(*out, sizeof **out, *n, sf) != *n) {
        fprintf(stderr, "canplay: cannot read %s\n", path);
        (void)fclose(sf);
        return -1;
    }
    (void)fclose(sf);
    return 0;
}

/* The socket on IFACE: own frames echoed, kernel timestamps, a deep receive queue; -1 with a
 * message. */
static int open_bus(const char *iface)
{
    const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        fprintf(stderr, "canplay: %s: %s\n", iface, strerror(errno));
        return -1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", iface);
    struct sockaddr_can addr;
    memset(&addr, 0, sizeof addr);
    const int one = 1, rcvbuf = 64 << 20;
    if (ioctl(fd, SIOCGIFINDEX, &ifr) < 0
        || setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &one, sizeof one) < 0
        || setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one) < 0) {
        fprintf(stderr, "canplay: %s: %s\n", iface, strerror(errno));
        (void)close(fd);
        return -1;
    }
    if (setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) < 0) {
        (void)setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    }
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        fprintf(stderr, "canplay: bind: %s\n", strerror(errno));
        (void)close(fd);
        return -1;
    }
    return fd;
}

int main(int argc, char **argv)
{
    int lockstep = 0;
    if (argc >= 3 && strcmp(argv[1], "--lockstep") == 0) {
        char *id_end = NULL;
        errno = 0;
        status_id = strtol(argv[2], &id_end, 0);
        if (id_end == argv[2] || *id_end != '\0' || errno != 0 || status_id < 0
            || status_id > (long)CAN_SFF_MASK) {
            fprintf(stderr, "canplay: --lockstep '%s': needs a standard CAN ID\n", argv[2]);
            return 1;
        }
        lockstep = 1;
        argc -= 2;
        argv += 2;
    }
    if (argc != 6 && argc != 7) {
        fprintf(stderr, "usage: canplay [--lockstep STATUS_ID] IFACE SCHEDULE SENT LOG STALE_US "
                "[CANDUMP]\n");
        return 1;
    }
    char *stale_end = NULL;
    errno = 0;
    const long long stale_us = strtoll(argv[5], &stale_end, 10);
    if (stale_end == argv[5] || *stale_end != '\0' || errno != 0 || stale_us < 0
        || stale_us > 1000000000LL) {
        fprintf(stderr, "canplay: STALE_US '%s': needs a whole number of microseconds >= 0\n",
                argv[5]);
        return 1;
    }
    /* How long before a frame's time the player stops sleeping and spins. Spinning longer does
     * not help in a TCG guest on a loaded host: at 1 kHz with 2000 (never sleeping) 6435 of
     * 10000 samples went stale against 633 with 300 in the same VM session, the spinning vCPU
     * taking the node's host time. */
    const long long spin_us = env_number("SINS_CANPLAY_SPIN_US", 0, 1000000, 300);
    const long long cpu = env_number("SINS_CANPLAY_CPU", 0, CPU_SETSIZE - 1, -2);
    const long long prio = env_number("SINS_CANPLAY_RT_PRIO", 1, 99, -2);
    if (spin_us < 0 || cpu == -1 || prio == -1) {
        return 1;
    }
    struct canplay_entry *sch = NULL;
    size_t n = 0;
    if (read_schedule(argv[2], &sch, &n) != 0) {
        free(sch);
        return 1;
    }
    int status = 1;
    int64_t *sent = malloc(n * sizeof *sent + 1u);
    log_cap = 1u << 20;
    log_buf = malloc(log_cap * sizeof *log_buf);
    const int fd = (sent != NULL && log_buf != NULL) ? open_bus(argv[1]) : -1;
    if (sent == NULL || log_buf == NULL) {
        fprintf(stderr, "canplay: out of memory for %zu entries\n", n);
    }
    for (size_t i = 0; sent != NULL && i < n; ++i) {
        sent[i] = -1; /* not sent: what SENT says of an entry a write error left out */
    }
    if (fd >= 0 && set_realtime(cpu, prio) == 0) {
        memset(&log_buf[0], 0, sizeof log_buf[0]);
        log_buf[0].t_ns = now_ns(CLOCK_REALTIME);
        log_buf[0].id = CANPLAY_MARKER_ID;
        log_n = 1;
        const int played = lockstep ? play_lockstep(fd, sch, sent, n)
                                    : play_realtime(fd, sch, sent, n, (int64_t)stale_us * 1000,
                                                    (int64_t)spin_us * 1000);
        /* the node's answers to the last frames, and the lockstep partial record */
        const int64_t end = now_ns(CLOCK_MONOTONIC) + 300000000;
        while ((played == 0 || lockstep) && now_ns(CLOCK_MONOTONIC) < end) {
            drain(fd);
            struct timespec ts = {0, 1000000};
            nanosleep(&ts, NULL);
        }
        if (log_full) {
            fprintf(stderr, "canplay: out of memory for the bus log (%zu frames kept)\n", log_n);
        }
        const int written = (played == 0 || lockstep) ? write_results(argv, argc == 7, sent, n)
                                                      : -1;
        status = (played == 0 && written == 0 && !log_full) ? 0 : 1;
    }
    if (fd >= 0) {
        (void)close(fd);
    }
    free(log_buf);
    free(sent);
    free(sch);
    return status;
}
