/*
 * hal_can_bxcan.c - hal_can.h on the STM32F4's bxCAN1 (RM0090 ch. 32): 1 Mbit/s, PB8 RX / PB9 TX
 * (AF9), the acceptance filters of hal_can_set_filters in hardware (16-bit mask mode), RX FIFO 0 interrupt into a lock-free
 * single-producer/single-consumer ring, TX through the three mailboxes fed from a ring by the
 * mailbox-empty interrupt. No heap; the rings are sized here.
 *
 * Bit timing: APB1 42 MHz / BRP 3 = 14 MHz time quanta; 1 + BS1 11 + BS2 2 = 14 tq per bit =
 * 1 Mbit/s, sample point 85.7 % (CiA 301 recommends 87.5 %, within tolerance); SJW 1 tq.
 */
#include <stddef.h>
#include <string.h>

#include "hal_can.h"
#include "hal_can_filter.h"
#include "hal_time.h"
#include "hal_time_stm32.h"
#include "stm32f4_regs.h"

/* frames; a power of two. RX: 2.6 ms of a saturated 1 Mbit/s bus (8-byte frames), 16 ms of
 * 1 kHz samples (2 frames each); TX: three output sets of 10 frames. 32: the RAM budget */
#define RING 32u
#define CAN_BRP 3u
#define CAN_BS1 11u
#define CAN_BS2 2u
#define CAN_SJW 1u
#define E_AGAIN 11
#define E_IO 5
#define E_TIMEDOUT 110

typedef struct {
    hal_can_frame_t f[RING];
    volatile uint32_t head; /* written by the producer only */
    volatile uint32_t tail; /* written by the consumer only */
} ring_t;

static ring_t rx; /* producer: RX0 interrupt; consumer: hal_can_recv */
static ring_t tx; /* producer: hal_can_send; consumer: the TX interrupt (and hal_can_send) */
static volatile uint32_t rx_overflows; /* frames dropped because the ring (or FIFO 0) was full */
static uint32_t rx_frames, tx_frames, tx_errors;
static hal_can_filter_t filt[HAL_CAN_FILTERS_MAX];
static uint32_t n_filt; /* 0: pass every standard data frame */
static int is_open;

int hal_can_set_filters(const hal_can_filter_t *filters, uint32_t n)
{
    if (is_open || hal_can_filters_check(filters, n) != 0) {
        return -22 /* EINVAL */;
    }
    for (uint32_t i = 0; i < n; ++i) {
        filt[i] = filters[i];
    }
    n_filt = n;
    return 0;
}

void hal_can_stats(hal_can_stats_t *stats)
{
    stats->rx_frames = rx_frames;
    stats->rx_overflows = rx_overflows;
    stats->rx_filtered = 0u; /* in hardware: never seen */
    stats->tx_frames = tx_frames;
    stats->tx_errors = tx_errors;
}

/* 16-bit filter word (RM0090 fig. 342): STID in bits 15:5, RTR bit 4, IDE bit 3. */
#define F16(id) ((uint32_t)(id) << 5)
#define F16_MASK(m) (((uint32_t)(m) << 5) | 0x18u) /* RTR and IDE must be 0: data, standard */

int hal_can_open(const char *ifname)
{
    (void)ifname; /* one controller: CAN1 */
    RCC_AHB1ENR |= RCC_AHB1ENR_GPIOBEN;
    RCC_APB1ENR |= RCC_APB1ENR_CAN1EN;
    /* PB8, PB9: alternate function 9, high speed, pull-up on RX */
    GPIOB_MODER = (GPIOB_MODER & ~(0xFu << 16)) | (GPIO_MODE_AF << 16) | (GPIO_MODE_AF << 18);
    GPIOB_OSPEEDR |= 0xFu << 16;
    GPIOB_PUPDR = (GPIOB_PUPDR & ~(3u << 16)) | (1u << 16);
    GPIOB_AFRH = (GPIOB_AFRH & ~0xFFu) | GPIO_AF9_CAN1 | (GPIO_AF9_CAN1 << 4);

    CAN_MCR = (CAN_MCR & ~CAN_MCR_SLEEP) | CAN_MCR_INRQ;
    uint32_t i = 0;
    for (; i < 100000u && !(CAN_MSR & CAN_MSR_INAK); ++i) {
    }
    if (i == 100000u) {
        return -E_IO; /* the controller did not enter initialisation mode */
    }
    /* automatic bus-off recovery, TX in request order (the node's output sets stay in order) */
    CAN_MCR |= CAN_MCR_ABOM | CAN_MCR_TXFP;
    CAN_BTR = ((CAN_SJW - 1u) << 24) | ((CAN_BS2 - 1u) << 20) | ((CAN_BS1 - 1u) << 16) |
              (CAN_BRP - 1u);

    /* The filter list (hal_can_set_filters), two 16-bit mask filters per bank from bank 0, to
     * FIFO 0; an odd last one is repeated. No list: one filter passing every standard frame.
     * Everything else never reaches the ring (the Linux port drops it in the kernel alike). */
    CAN_FMR |= CAN_FMR_FINIT;
    const uint32_t nf = (n_filt == 0u) ? 1u : n_filt;
    const uint32_t banks = (nf + 1u) / 2u;
    const uint32_t bits = (1u << banks) - 1u;
    CAN_FA1R &= ~bits;
    CAN_FM1R &= ~bits;  /* mask mode */
    CAN_FS1R &= ~bits;  /* two 16-bit filters */
    CAN_FFA1R &= ~bits; /* FIFO 0 */
    for (uint32_t b = 0; b < banks; ++b) {
        const hal_can_filter_t any = {0u, 0u};
        const hal_can_filter_t *f0 = (n_filt == 0u) ? &any : &filt[2u * b];
        const hal_can_filter_t *f1 = (2u * b + 1u < nf && n_filt != 0u) ? &filt[2u * b + 1u] : f0;
        CAN_FR1(b) = (F16_MASK(f0->mask) << 16) | F16(f0->id & f0->mask);
        CAN_FR2(b) = (F16_MASK(f1->mask) << 16) | F16(f1->id & f1->mask);
    }
    CAN_FA1R |= bits;
    CAN_FMR &= ~CAN_FMR_FINIT;

    CAN_IER = CAN_IER_FMPIE0 | CAN_IER_FOVIE0 | CAN_IER_TMEIE;
    nvic_enable(IRQ_CAN1_RX0, 1u);
    nvic_enable(IRQ_CAN1_TX, 2u);
    CAN_MCR &= ~CAN_MCR_INRQ;
    for (i = 0; i < 100000u && (CAN_MSR & CAN_MSR_INAK); ++i) {
    }
    if (i == 100000u) {
        return -E_IO; /* no 11 recessive bits seen: no bus */
    }
    is_open = 1;
    rx_frames = tx_frames = tx_errors = 0u;
    rx_overflows = 0u;
    return 0;
}

/* Moves queued frames into free mailboxes. Called with the TX interrupt masked or from it. */
static void tx_fill(void)
{
    while (tx.tail != tx.head && (CAN_TSR & (7u << 26)) != 0u) {
        const uint32_t m = (CAN_TSR >> CAN_TSR_CODE_SHIFT) & 3u; /* next free mailbox */
        const hal_can_frame_t *f = &tx.f[tx.tail % RING];
        CAN_TDTR(m) = f->dlc;
        CAN_TDLR(m) = (uint32_t)f->data[0] | ((uint32_t)f->data[1] << 8) |
                      ((uint32_t)f->data[2] << 16) | ((uint32_t)f->data[3] << 24);
        CAN_TDHR(m) = (uint32_t)f->data[4] | ((uint32_t)f->data[5] << 8) |
                      ((uint32_t)f->data[6] << 16) | ((uint32_t)f->data[7] << 24);
        CAN_TIR(m) = (f->id << CAN_TIR_STID_SHIFT) | CAN_TIR_TXRQ;
        tx.tail = tx.tail + 1u;
    }
}

int hal_can_send(const hal_can_frame_t *frame)
{
    if (frame->id > 0x7FFu || frame->dlc > 8u) {
        return -22; /* EINVAL */
    }
    const uint32_t pm = irq_save();
    int rc = 0;
    if (tx.head - tx.tail >= RING) {
        rc = -E_AGAIN; /* the bus cannot take the frames as fast as they come */
        tx_errors++;
    } else {
        tx_frames++;
        tx.f[tx.head % RING] = *frame;
        tx.head = tx.head + 1u;
        tx_fill();
    }
    irq_restore(pm);
    return rc;
}

void CAN1_TX_IRQHandler(void);
void CAN1_TX_IRQHandler(void)
{
    CAN_TSR = (1u << 0) | (1u << 8) | (1u << 16); /* clear RQCP0..2 (and the interrupt) */
    tx_fill();
}

void CAN1_RX0_IRQHandler(void);
void CAN1_RX0_IRQHandler(void)
{
    const uint64_t t_us = hal_time_now_us();
    for (uint32_t guard = 0; guard < 3u && (CAN_RF0R & CAN_RF0R_FMP0_MASK) != 0u; ++guard) {
        const uint32_t ri = CAN_RI0R;
        const uint32_t lo = CAN_RDL0R;
        const uint32_t hi = CAN_RDH0R;
        const uint32_t dt = CAN_RDT0R;
        CAN_RF0R = CAN_RF0R_RFOM0; /* release the FIFO slot */
        if ((ri & (CAN_TIR_IDE | CAN_TIR_RTR)) != 0u) {
            continue; /* extended or remote: not ours (the filter already passes neither) */
        }
        if (rx.head - rx.tail >= RING) {
            rx_overflows = rx_overflows + 1u;
            continue;
        }
        hal_can_frame_t *f = &rx.f[rx.head % RING];
        f->id = ri >> CAN_TIR_STID_SHIFT;
        f->dlc = (uint8_t)(dt & 0xFu);
        for (uint32_t j = 0; j < 4u; ++j) {
            f->data[j] = (uint8_t)(lo >> (8u * j));
            f->data[4u + j] = (uint8_t)(hi >> (8u * j));
        }
        f->t_us = t_us;
        rx.head = rx.head + 1u;
    }
    if (CAN_RF0R & CAN_RF0R_FOVR0) {
        CAN_RF0R = CAN_RF0R_FOVR0;
        rx_overflows = rx_overflows + 1u;
    }
}

int hal_can_recv(hal_can_frame_t *frame, int64_t timeout_us)
{
    const uint64_t end = (timeout_us < 0) ? UINT64_MAX : hal_time_now_us() + (uint64_t)timeout_us;
    for (;;) { /* bounded by the timeout; each pass sleeps until an interrupt */
        if (rx.tail != rx.head) {
            *frame = rx.f[rx.tail % RING];
            __asm volatile("dmb" ::: "memory");
            rx.tail = rx.tail + 1u;
            rx_frames++;
            return 1;
        }
        if (hal_time_now_us() >= end) {
            return 0;
        }
        hal_time_wake_at_us(end); /* the timer's compare interrupt ends the WFI at the latest */
        wfi();
    }
}

int hal_can_wait(int64_t timeout_us)
{
    const uint64_t end = (timeout_us < 0) ? UINT64_MAX : hal_time_now_us() + (uint64_t)timeout_us;
    for (;;) { /* bounded by the timeout; each pass sleeps until an interrupt */
        if (rx.tail != rx.head) {
            return 1;
        }
        if (hal_time_now_us() >= end) {
            return 0;
        }
        hal_time_wake_at_us(end);
        wfi();
    }
}

void hal_can_close(void)
{
    CAN_IER = 0u;
    CAN_MCR |= CAN_MCR_INRQ;
    is_open = 0;
}
