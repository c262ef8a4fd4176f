/*
 * system_stm32f4.c - clocks: 8 MHz HSE crystal -> PLL (M 8, N 336, P 2, Q 7) = 168 MHz SYSCLK,
 * AHB 168 MHz, APB1 42 MHz (bxCAN; TIM2 at 84 MHz), APB2 84 MHz; flash 5 wait states with caches.
 * RM0090 6.3.2 (PLL), 3.5.1 (wait states at 2.7-3.6 V).
 */
#include "stm32f4_regs.h"

void system_clock_init(void);

void system_clock_init(void)
{
    RCC_CR |= RCC_CR_HSEON;
    for (uint32_t i = 0; i < 1000000u && !(RCC_CR & RCC_CR_HSERDY); ++i) {
    }
    /* PLLM = 8, PLLN = 336, PLLP = 2 (field 0), PLLQ = 7: VCO 336 MHz, 168 MHz out, 48 MHz USB */
    RCC_PLLCFGR = 8u | (336u << 6) | (0u << 16) | RCC_PLLCFGR_SRC_HSE | (7u << 24);
    RCC_CR |= RCC_CR_PLLON;
    for (uint32_t i = 0; i < 1000000u && !(RCC_CR & RCC_CR_PLLRDY); ++i) {
    }
    FLASH_ACR = FLASH_ACR_LATENCY_5WS | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN;
    RCC_CFGR = RCC_CFGR_PPRE1_DIV4 | RCC_CFGR_PPRE2_DIV2 | RCC_CFGR_SW_PLL;
    for (uint32_t i = 0; i < 1000000u && (RCC_CFGR & RCC_CFGR_SWS_MASK) != RCC_CFGR_SWS_PLL; ++i) {
    }
}
