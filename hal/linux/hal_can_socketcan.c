/* hal_can_socketcan.c - hal_can.h over a Linux raw AF_CAN socket.
 *
 * Arrival stamps: the kernel stamps a received frame on CLOCK_REALTIME only (SIOCGSTAMP,
 * SO_TIMESTAMP(NS), and SO_TIMESTAMPING's software receive stamps alike; hardware stamps are
 * on the controller's clock), so no socket option gives CLOCK_MONOTONIC, the hal_time clock.
 * The stamp is moved onto it by the offset between the two clocks, and guarded against a step
 * of the wall clock (settimeofday, an NTP step) while frames sit in the socket: such a frame
 * was stamped on the old wall clock, and the offset read now would put it seconds in the future
 * (a step back) or the past (a step on). Of the stamp by the offset now and by the offset before
 * the step, the one between the previous frame's stamp and now (frames queue in order and cannot
 * arrive after they are read) is taken (the later if both are), else the stamp is clamped into
 * that interval: never later than the read, never before the previous frame's
 * (hal_can_stamp.h, tested in tests/unit/node/test_node.c).
 *
 * Filters (hal_can_set_filters) are applied here, in software, to every frame read: a frame no
 * filter passes is dropped and counted (rx_filtered), so that the node can report foreign IDs
 * on the bus (the bxCAN port drops them in hardware, uncounted). RX overflows are the kernel's
 * drop counter of the socket (SO_RXQ_OVFL). */
#define _GNU_SOURCE
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <linux/sockios.h>
#include <net/if.h>
#include <poll.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

#include "hal_can.h"
#include "hal_can_filter.h"
#include "hal_can_stamp.h"

static int can_fd = -1;
static int64_t rt_to_mono_us; /* CLOCK_MONOTONIC - CLOCK_REALTIME, the last good reading */
static int64_t rt_to_mono_before_us; /* the offset before its last step (OFFSET_STEP_US) */
static int have_offset;
static int64_t last_stamp_us; /* the previous frame's stamp on CLOCK_MONOTONIC */
static hal_can_filter_t filt[HAL_CAN_FILTERS_MAX];
static uint32_t n_filt; /* 0: every standard data frame passes */
static hal_can_stats_t stats;

int hal_can_set_filters(const hal_can_filter_t *filters, uint32_t n)
{
    if (can_fd >= 0 || hal_can_filters_check(filters, n) != 0) {
        return -EINVAL;
    }
    for (uint32_t i = 0; i < n; ++i) {
        filt[i] = filters[i];
    }
    n_filt = n;
    return 0;
}

void hal_can_stats(hal_can_stats_t *out) { *out = stats; }

#define OFFSET_STEP_US 1000 /* an offset change beyond this is a step of the wall clock */

static int64_t clock_us(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

/* CLOCK_MONOTONIC - CLOCK_REALTIME, read between two monotonic readings at most
 * OFFSET_WINDOW_US apart: a stall of this process between the two clocks (tens of ms in a
 * stalled VM) would shift a frame's stamp by as much and name it a later sample. A reading that
 * is not tight keeps the last good offset (it moves only when the wall clock is set or slewed);
 * 0 on success, -1 when there has never been a tight one. Cost: up to 3 x 3 clock reads. */
#define OFFSET_WINDOW_US 200
static int realtime_offset(int64_t *offset_us)
{
    for (int attempt = 0; attempt < 3; ++attempt) {
        const int64_t m1 = clock_us(CLOCK_MONOTONIC);
        const int64_t rt = clock_us(CLOCK_REALTIME);
        const int64_t m2 = clock_us(CLOCK_MONOTONIC);
        if (m2 - m1 <= OFFSET_WINDOW_US) {
            const int64_t off = (m1 + (m2 - m1) / 2) - rt;
            const int64_t change = off - *offset_us;
            if (!have_offset) {
                rt_to_mono_before_us = off;
            } else if (change > OFFSET_STEP_US || change < -OFFSET_STEP_US) {
                rt_to_mono_before_us = *offset_us; /* the wall clock stepped */
            }
            *offset_us = off;
            have_offset = 1;
            return 0;
        }
    }
    return have_offset ? 0 : -1;
}

int hal_can_open(const char *ifname)
{
    struct ifreq ifr;
    struct sockaddr_can addr;
    if (strlen(ifname) >= sizeof ifr.ifr_name || can_fd >= 0) {
        return -EINVAL;
    }
    memset(&stats, 0, sizeof stats);
    can_fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (can_fd < 0) {
        return -errno;
    }
    memset(&ifr, 0, sizeof ifr);
    memcpy(ifr.ifr_name, ifname, strlen(ifname));
    if (ioctl(can_fd, SIOCGIFINDEX, &ifr) < 0) {
        const int e = errno;
        close(can_fd);
        can_fd = -1;
        return -e;
    }
    const int rcvbuf = 4 << 20; /* room for bursts: the node must not lose frames */
    (void)setsockopt(can_fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    const int ovfl = 1; /* the socket's drop counter with each frame read */
    (void)setsockopt(can_fd, SOL_SOCKET, SO_RXQ_OVFL, &ovfl, sizeof ovfl);
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(can_fd, (struct sockaddr *)&addr, sizeof addr) < 0) {
        const int e = errno;
        close(can_fd);
        can_fd = -1;
        return -e;
    }
    return 0;
}

int hal_can_send(const hal_can_frame_t *frame)
{
    struct can_frame f;
    if (frame->dlc > 8u) {
        return -EINVAL;
    }
    memset(&f, 0, sizeof f);
    f.can_id = frame->id & CAN_SFF_MASK;
    f.can_dlc = frame->dlc;
    memcpy(f.data, frame->data, frame->dlc);
    for (int attempt = 0; attempt < 1000; ++attempt) {
        if (write(can_fd, &f, sizeof f) == (ssize_t)sizeof f) {
            stats.tx_frames++;
            return 0;
        }
        if (errno != ENOBUFS && errno != EAGAIN) {
            stats.tx_errors++;
            return -errno;
        }
        struct pollfd p = {can_fd, POLLOUT, 0};
        (void)poll(&p, 1, 1); /* queue full: wait for room, bounded */
    }
    stats.tx_errors++;
    return -EAGAIN; /* the queue stayed full: hal_can.h's code for it */
}

int hal_can_recv(hal_can_frame_t *frame, int64_t timeout_us)
{
    for (;;) {
        struct pollfd p = {can_fd, POLLIN, 0};
        struct timespec ts = {(time_t)(timeout_us / 1000000), (long)(timeout_us % 1000000) * 1000L};
        const int r = ppoll(&p, 1, (timeout_us < 0) ? NULL : &ts, NULL);
        if (r == 0) {
            return 0;
        }
        if (r < 0) {
            return (errno == EINTR) ? 0 : -errno;
        }
        struct can_frame f;
        struct iovec iov = {&f, sizeof f};
        union {
            char buf[CMSG_SPACE(sizeof(uint32_t))];
            struct cmsghdr align;
        } ctl;
        struct msghdr mh;
        memset(&mh, 0, sizeof mh);
        mh.msg_iov = &iov;
        mh.msg_iovlen = 1;
        mh.msg_control = ctl.buf;
        mh.msg_controllen = sizeof ctl.buf;
        const ssize_t n = recvmsg(can_fd, &mh, 0);
        if (n < 0) {
            return (errno == EINTR || errno == EAGAIN) ? 0 : -errno; /* e.g. ENETDOWN: link down */
        }
        if (n != (ssize_t)sizeof f) {
            return -EIO;
        }
        for (struct cmsghdr *c = CMSG_FIRSTHDR(&mh); c != NULL; c = CMSG_NXTHDR(&mh, c)) {
            if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
                memcpy(&stats.rx_overflows, CMSG_DATA(c), sizeof stats.rx_overflows);
            }
        }
        if (f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) {
            continue;
        }
        if (!hal_can_filters_pass(filt, n_filt, f.can_id & CAN_SFF_MASK)) {
            stats.rx_filtered++;
            continue;
        }
        stats.rx_frames++;
        frame->id = f.can_id & CAN_SFF_MASK;
        frame->dlc = f.can_dlc;
        memcpy(frame->data, f.data, 8);
        /* the kernel's arrival stamp (CLOCK_REALTIME), moved onto CLOCK_MONOTONIC */
        struct timeval tv;
        frame->t_us = 0u;
        if (ioctl(can_fd, SIOCGSTAMP, &tv) == 0 && realtime_offset(&rt_to_mono_us) == 0) {
            const int64_t st_us = (int64_t)tv.tv_sec * 1000000 + tv.tv_usec;
            const int64_t t = hal_can_mono_stamp_us(st_us, rt_to_mono_us, rt_to_mono_before_us,
                                                    last_stamp_us, clock_us(CLOCK_MONOTONIC));
            last_stamp_us = t;
            frame->t_us = (t > 0) ? (uint64_t)t : 0u;
        }
        return 1;
    }
}

int hal_can_wait(int64_t timeout_us)
{
    struct pollfd p = {can_fd, POLLIN, 0};
    struct timespec ts = {(time_t)(timeout_us / 1000000), (long)(timeout_us % 1000000) * 1000L};
    const int r = ppoll(&p, 1, (timeout_us < 0) ? NULL : &ts, NULL);
    if (r < 0) {
        return (errno == EINTR) ? 0 : -errno;
    }
    return (r > 0) ? 1 : 0;
}

void hal_can_close(void)
{
    if (can_fd >= 0) {
        close(can_fd);
        can_fd = -1;
    }
}
