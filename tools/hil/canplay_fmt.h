/*
 * canplay_fmt.h - canplay's schedule check and its bus-log records, header-only so that
 * tests/unit/test_canplay.c checks them without a CAN interface.
 */
#ifndef CANPLAY_FMT_H
#define CANPLAY_FMT_H

#include <linux/can.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

/* One schedule entry (little-endian, packed, 20 bytes): sent at t0 + t_us (in lockstep: t_us is
 * the entry's sample); `fresh` holds flags: CANPLAY_FRESH, dropped instead when stale; in
 * lockstep CANPLAY_WAIT, the player waits after it for the solution of sample t_us - 1. t_us is
 * 64 bits (32 wrapped at 71.6 min; sim/hil_faults.py ENTRY). */
#define CANPLAY_FRESH 1u
#define CANPLAY_WAIT 2u
struct __attribute__((packed)) canplay_entry {
    uint64_t t_us;
    uint16_t id;
    uint8_t dlc;
    uint8_t fresh;
    uint8_t data[8];
};

/* One frame of the bus log (packed, 24 bytes). id: the CAN ID with Linux's can_id flags, so an
 * extended frame never reads as a standard one: bit 31 (CAN_EFF_FLAG) set for a 29-bit ID,
 * bit 30 (CAN_RTR_FLAG) for a remote frame; 0xFFFFFFFF is the t0 marker (never a frame: error
 * frames are not received). */
struct __attribute__((packed)) canplay_rec {
    int64_t t_ns;
    uint32_t id;
    uint8_t dlc;
    uint8_t own;
    uint8_t pad[2];
    uint8_t data[8];
};

#define CANPLAY_MARKER_ID 0xFFFFFFFFu

/* Entries in a schedule of `bytes` bytes, or -1 when it is not a whole number of entries
 * (trailing bytes) or negative (unreadable size). */
static inline long canplay_entries(long bytes)
{
    if (bytes < 0 || bytes % (long)sizeof(struct canplay_entry) != 0) {
        return -1;
    }
    return bytes / (long)sizeof(struct canplay_entry);
}

/* The schedule's start t0 (ns, the stamp's clock) from the kernel's stamp of the first frame,
 * which was due at t0 + first_t_us: the stamp less first_t_us (a schedule need not start at 0). */
static inline int64_t canplay_anchor_ns(int64_t first_stamp_ns, uint64_t first_t_us)
{
    return first_stamp_ns - (int64_t)first_t_us * 1000;
}

/* The log's id of a received can_id. */
static inline uint32_t canplay_rec_id(canid_t can_id)
{
    uint32_t id = (can_id & CAN_EFF_FLAG) ? ((uint32_t)can_id & (CAN_EFF_FLAG | CAN_EFF_MASK))
                                          : ((uint32_t)can_id & CAN_SFF_MASK);
    if (can_id & CAN_RTR_FLAG) {
        id |= CAN_RTR_FLAG;
    }
    return id;
}

/* One `candump -L` line of a record, without the newline: "(s.us) IFACE ID#DATA" with a
 * 3-digit ID for a standard frame, 8 digits for an extended one, "#R" for a remote frame.
 * Returns snprintf's count. */
static inline int canplay_candump_line(char *buf, size_t cap, const struct canplay_rec *e,
                                       const char *iface)
{
    const int ext = (e->id & CAN_EFF_FLAG) != 0u;
    const unsigned id = (unsigned)(e->id & (ext ? CAN_EFF_MASK : CAN_SFF_MASK));
    int n = snprintf(buf, cap, ext ? "(%lld.%06lld) %s %08X#" : "(%lld.%06lld) %s %03X#",
                     (long long)(e->t_ns / 1000000000), (long long)(e->t_ns % 1000000000 / 1000),
                     iface, id);
    if (e->id & CAN_RTR_FLAG) {
        return n + snprintf(buf + n, n >= 0 && (size_t)n < cap ? cap - (size_t)n : 0u, "R");
    }
    for (unsigned b = 0; b < e->dlc && b < 8u && n >= 0 && (size_t)n < cap; ++b) {
        n += snprintf(buf + n, cap - (size_t)n, "%02X", e->data[b]);
    }
    return n;
}

#endif /* CANPLAY_FMT_H */
