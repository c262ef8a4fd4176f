/* hal_fake.c - hal_can.h and hal_time.h as in-memory queues and a settable clock. */
#include "hal_fake.h"
#include "hal_can_filter.h"

#include <string.h>

typedef struct {
    hal_can_frame_t q[HAL_FAKE_QUEUE];
    unsigned head, tail;
} queue_t;

static queue_t rxq, txq;
static unsigned sent_total;
static hal_can_filter_t filt[HAL_CAN_FILTERS_MAX];
static uint32_t n_filt;
static hal_can_stats_t stats;
static uint64_t now_us;

static int push(queue_t *q, const hal_can_frame_t *f)
{
    if (q->tail - q->head >= HAL_FAKE_QUEUE) {
        return -1;
    }
    q->q[q->tail % HAL_FAKE_QUEUE] = *f;
    q->tail++;
    return 0;
}

static int pop(queue_t *q, hal_can_frame_t *f)
{
    if (q->head == q->tail) {
        return 0;
    }
    *f = q->q[q->head % HAL_FAKE_QUEUE];
    q->head++;
    return 1;
}

void hal_fake_reset(void)
{
    memset(&rxq, 0, sizeof rxq);
    memset(&txq, 0, sizeof txq);
    sent_total = 0;
    now_us = 0;
    n_filt = 0u;
    memset(&stats, 0, sizeof stats);
}
void hal_fake_add_rx_overflows(uint32_t n) { stats.rx_overflows += n; }
int hal_can_set_filters(const hal_can_filter_t *filters, uint32_t n)
{
    if (hal_can_filters_check(filters, n) != 0) {
        return -22 /* EINVAL */;
    }
    for (uint32_t i = 0; i < n; ++i) {
        filt[i] = filters[i];
    }
    n_filt = n;
    return 0;
}
void hal_can_stats(hal_can_stats_t *out) { *out = stats; }

int hal_fake_inject(const hal_can_frame_t *frame) { return push(&rxq, frame); }
int hal_fake_pop_sent(hal_can_frame_t *frame) { return pop(&txq, frame); }
unsigned hal_fake_sent_count(void) { return sent_total; }
void hal_fake_set_time_us(uint64_t t_us) { now_us = t_us; }

int hal_can_open(const char *ifname)
{
    (void)ifname;
    return 0;
}

int hal_can_send(const hal_can_frame_t *frame)
{
    sent_total++;
    const int rc = push(&txq, frame);
    if (rc == 0) {
        stats.tx_frames++;
    } else {
        stats.tx_errors++;
    }
    return rc;
}

int hal_can_recv(hal_can_frame_t *frame, int64_t timeout_us)
{
    (void)timeout_us;
    for (int guard = 0; guard < HAL_FAKE_QUEUE; ++guard) {
        if (pop(&rxq, frame) != 1) {
            return 0;
        }
        if (hal_can_filters_pass(filt, n_filt, frame->id)) {
            stats.rx_frames++;
            return 1;
        }
        stats.rx_filtered++;
    }
    return 0;
}

int hal_can_wait(int64_t timeout_us)
{
    (void)timeout_us;
    return rxq.head != rxq.tail;
}
void hal_can_close(void) {}

uint64_t hal_time_now_us(void) { return now_us; }
void hal_time_sleep_until_us(uint64_t t_us)
{
    if (t_us > now_us) {
        now_us = t_us;
    }
}
