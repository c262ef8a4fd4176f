/* hal_fake.c - hal_can.h and hal_time.h as in-memory queues and a settable clock. */
#include "hal_fake.h"

#include <string.h>

typedef struct {
    hal_can_frame_t q[HAL_FAKE_QUEUE];
    unsigned head, tail;
} queue_t;

static queue_t rxq, txq;
static unsigned sent_total;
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
}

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
    return push(&txq, frame);
}

int hal_can_recv(hal_can_frame_t *frame, int64_t timeout_us)
{
    (void)timeout_us;
    return pop(&rxq, frame);
}

void hal_can_close(void) {}

uint64_t hal_time_now_us(void) { return now_us; }
void hal_time_sleep_until_us(uint64_t t_us)
{
    if (t_us > now_us) {
        now_us = t_us;
    }
}
