/*
 * hal_time_tim2.c - hal_time.h on TIM2, the STM32F4's 32-bit timer, counting microseconds
 * (84 MHz / 84); its update interrupt extends it to 64 bits. Channel 1's compare interrupt ends
 * the WFI of a timed wait (hal_time_wake_at_us), so the fixed-rate step is driven by the timer.
 */
#include "hal_time.h"
#include "hal_time_stm32.h"
#include "stm32f4_regs.h"

static volatile uint32_t hi_word; /* TIM2 overflows (every 71.6 min) */
static int started;

static void tim2_start(void)
{
    RCC_APB1ENR |= RCC_APB1ENR_TIM2EN;
    TIM2_PSC = TIM2_CLK_HZ / 1000000u - 1u;
    TIM2_ARR = 0xFFFFFFFFu;
    TIM2_EGR = TIM_EGR_UG; /* load the prescaler */
    TIM2_SR = 0u;
    TIM2_DIER = TIM_DIER_UIE;
    nvic_enable(IRQ_TIM2, 0u);
    TIM2_CR1 = TIM_CR1_CEN;
    started = 1;
}

void TIM2_IRQHandler(void);
void TIM2_IRQHandler(void)
{
    const uint32_t sr = TIM2_SR;
    if (sr & TIM_SR_UIF) {
        hi_word = hi_word + 1u;
    }
    if (sr & TIM_SR_CC1IF) {
        TIM2_DIER &= ~TIM_DIER_CC1IE; /* one shot: the waiter re-arms */
    }
    TIM2_SR = ~sr;
}

uint64_t hal_time_now_us(void)
{
    if (!started) {
        tim2_start();
    }
    /* a consistent (hi, lo) pair: re-read when an overflow is pending or happened in between */
    for (int guard = 0; guard < 4; ++guard) {
        const uint32_t h = hi_word;
        const uint32_t lo = TIM2_CNT;
        if ((TIM2_SR & TIM_SR_UIF) && lo < 0x80000000u) {
            return ((uint64_t)(h + 1u) << 32) | lo; /* wrapped, interrupt not yet taken */
        }
        if (h == hi_word) {
            return ((uint64_t)h << 32) | lo;
        }
    }
    return ((uint64_t)hi_word << 32) | TIM2_CNT;
}

void hal_time_wake_at_us(uint64_t t_us)
{
    const uint64_t now = hal_time_now_us();
    if (t_us <= now) {
        return;
    }
    /* beyond one counter period the overflow interrupt wakes the waiter first */
    TIM2_CCR1 = (uint32_t)t_us;
    TIM2_SR = ~TIM_SR_CC1IF;
    TIM2_DIER |= TIM_DIER_CC1IE;
}

void hal_time_sleep_until_us(uint64_t t_us)
{
    for (;;) { /* bounded by t_us */
        if (hal_time_now_us() >= t_us) {
            return;
        }
        hal_time_wake_at_us(t_us);
        wfi();
    }
}
