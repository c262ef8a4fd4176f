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
 * size is not a whole number of entries is refused. Exit status 0, or 1 with a message.
 * Records: canplay_fmt.h.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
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
/* lockstep: the status frame's ID (-1: none), the sample index awaited, whether it came */
static long status_id = -1;
static uint32_t status_want;
static int status_hit;

/* Reads every frame waiting on the socket into the log. */
static void drain(int fd)
{
    for (;;) {
        struct can_frame f;
        char ctrl[CMSG_SPACE(sizeof(struct timespec))];
        struct iovec iov = {&f, sizeof f};
        struct msghdr m = {0};
        m.msg_iov = &iov;
        m.msg_iovlen = 1;
        m.msg_control = ctrl;
        m.msg_controllen = sizeof ctrl;
        const ssize_t r = recvmsg(fd, &m, MSG_DONTWAIT);
        if (r < (ssize_t)sizeof f) {
            return;
        }
        if (log_n == log_cap) {
            log_cap = log_cap ? 2 * log_cap : 1u << 16;
            struct canplay_rec *nb = realloc(log_buf, log_cap * sizeof *nb);
            if (nb == NULL) {
                fprintf(stderr, "canplay: out of memory for the bus log\n");
                exit(1);
            }
            log_buf = nb;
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
 * the player 11 ms behind the node's ticks for a whole run (every frame late to the node). Falls
 * back to the write's return (t0 + late_ns) when the copy does not come within 100 ms. */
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
                *t0_real = e->t_ns;
                *t0 = e->t_ns - mono_to_real;
                return;
            }
        }
    }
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
    FILE *sf = fopen(argv[2], "rb");
    if (sf == NULL) {
        fprintf(stderr, "canplay: %s: %s\n", argv[2], strerror(errno));
        return 1;
    }
    const long bytes = (fseek(sf, 0, SEEK_END) == 0) ? ftell(sf) : -1L;
    const long entries = canplay_entries(bytes);
    if (entries < 0 || fseek(sf, 0, SEEK_SET) != 0) {
        fprintf(stderr, "canplay: %s: %ld bytes is not a whole number of %zu-byte entries "
                "(%ld trailing bytes): refused\n", argv[2], bytes, sizeof(struct canplay_entry),
                bytes < 0 ? 0L : bytes % (long)sizeof(struct canplay_entry));
        return 1;
    }
    const size_t n = (size_t)entries;
    struct canplay_entry *sch = malloc(n * sizeof *sch + 1);
    int64_t *sent = malloc(n * sizeof *sent + 1);
    if (sch == NULL || sent == NULL || fread(sch, sizeof *sch, n, sf) != n) {
        fprintf(stderr, "canplay: cannot read %s\n", argv[2]);
        return 1;
    }
    fclose(sf);
    char *stale_end = NULL;
    errno = 0;
    const long long stale_us = strtoll(argv[5], &stale_end, 10);
    if (stale_end == argv[5] || *stale_end != '\0' || errno != 0 || stale_us < 0 || stale_us > 1000000000LL) {
        fprintf(stderr, "canplay: STALE_US '%s': needs a whole number of microseconds >= 0\n",
                argv[5]);
        return 1;
    }
    const int64_t stale_ns = (int64_t)stale_us * 1000;
    /* How long before a frame's time the player stops sleeping and spins (SINS_CANPLAY_SPIN_US,
     * which the CAN VM forwards; default 300). Spinning longer does not help in a TCG guest on a
     * loaded host: at 1 kHz with 2000 (never sleeping) 6435 of 10000 samples went stale against
     * 633 with 300 in the same VM session, the spinning vCPU taking the node's host time. */
    int64_t spin_ns = 300000;
    const char *spin_env = getenv("SINS_CANPLAY_SPIN_US");
    if (spin_env != NULL && *spin_env != '\0') {
        char *spin_end = NULL;
        errno = 0;
        const long long spin_us = strtoll(spin_env, &spin_end, 10);
        if (*spin_end != '\0' || errno != 0 || spin_us < 0 || spin_us > 1000000LL) {
            fprintf(stderr, "canplay: SINS_CANPLAY_SPIN_US '%s': needs 0..1000000 us\n", spin_env);
            return 1;
        }
        spin_ns = (int64_t)spin_us * 1000;
    }

    const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", argv[1]);
    if (fd < 0 || ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
        fprintf(stderr, "canplay: %s: %s\n", argv[1], strerror(errno));
        return 1;
    }
    const int one = 1, rcvbuf = 64 << 20;
    setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &one, sizeof one);
    setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &one, sizeof one);
    if (setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) < 0) {
        setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    }
    struct sockaddr_can addr = {0};
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        fprintf(stderr, "canplay: bind: %s\n", strerror(errno));
        return 1;
    }

    int64_t t0 = now_ns(CLOCK_MONOTONIC) + 20000000;
    int64_t t0_real = now_ns(CLOCK_REALTIME) + 20000000;
    log_cap = 1u << 20;
    log_buf = malloc(log_cap * sizeof *log_buf);
    if (log_buf == NULL) {
        return 1;
    }
    memset(&log_buf[0], 0, sizeof log_buf[0]);
    log_buf[0].t_ns = t0_real;
    log_buf[0].id = 0xFFFFFFFFu;
    log_n = 1;
    int status = 0;
    for (size_t i = 0; i < n && !lockstep; ++i) {
        const int64_t target = t0 + (int64_t)sch[i].t_us * 1000;
        int64_t t = now_ns(CLOCK_MONOTONIC);
        if (target - t > spin_ns) { /* sleep to spin_ns before, then spin, draining the bus */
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
        struct can_frame f;
        memset(&f, 0, sizeof f);
        f.can_id = sch[i].id;
        f.can_dlc = sch[i].dlc;
        memcpy(f.data, sch[i].data, 8);
        for (int tries = 0; write(fd, &f, sizeof f) != (ssize_t)sizeof f; ++tries) {
            if (tries > 1000 || (errno != ENOBUFS && errno != EAGAIN)) {
                fprintf(stderr, "canplay: write: %s\n", strerror(errno));
                return 1;
            }
            drain(fd);
        }
        sent[i] = now_ns(CLOCK_MONOTONIC) - target;
        if (i == 0) { /* the schedule starts when the first frame really left (the node's too) */
            anchor(fd, &sch[0], &t0, &t0_real, sent[0]);
            log_buf[0].t_ns = t0_real;
            sent[0] = 0;
        }
    }
    for (size_t i = 0; i < n && lockstep && status == 0; ++i) {
        struct can_frame f;
        memset(&f, 0, sizeof f);
        f.can_id = sch[i].id;
        f.can_dlc = sch[i].dlc;
        memcpy(f.data, sch[i].data, 8);
        if (sch[i].fresh & CANPLAY_WAIT) { /* armed before the send: the answer may be quick */
            status_want = (uint32_t)(sch[i].t_us - 1u);
            status_hit = 0;
        }
        drain(fd);
        for (int tries = 0; write(fd, &f, sizeof f) != (ssize_t)sizeof f; ++tries) {
            if (tries > 1000 || (errno != ENOBUFS && errno != EAGAIN)) {
                fprintf(stderr, "canplay: write: %s\n", strerror(errno));
                return 1;
            }
            drain(fd);
        }
        sent[i] = now_ns(CLOCK_REALTIME);
        if ((sch[i].fresh & CANPLAY_WAIT) && !wait_status(fd, 2000000000)) {
            fprintf(stderr, "canplay: lockstep: no solution for sample %u\n", status_want);
            for (size_t j = i + 1; j < n; ++j) {
                sent[j] = -1;
            }
            status = 1;
        }
    }
    const int64_t end = now_ns(CLOCK_MONOTONIC) + 300000000;
    while (now_ns(CLOCK_MONOTONIC) < end) {
        drain(fd);
        struct timespec ts = {0, 1000000};
        nanosleep(&ts, NULL);
    }
    FILE *o = fopen(argv[3], "wb");
    FILE *l = fopen(argv[4], "wb");
    if (o == NULL || l == NULL || fwrite(sent, sizeof *sent, n, o) != n
        || fwrite(log_buf, sizeof *log_buf, log_n, l) != log_n) {
        fprintf(stderr, "canplay: cannot write the results\n");
        return 1;
    }
    fclose(o);
    fclose(l);
    if (argc == 7) {
        FILE *c = fopen(argv[6], "w");
        if (c == NULL) {
            fprintf(stderr, "canplay: %s: %s\n", argv[6], strerror(errno));
            return 1;
        }
        for (size_t i = 1; i < log_n; ++i) {
            char text[96];
            canplay_candump_line(text, sizeof text, &log_buf[i], argv[1]);
            fprintf(c, "%s\n", text);
        }
        fclose(c);
    }
    close(fd);
    return status;
}
