/*
 * stm32f4_regs.h - the few STM32F405/407 and Cortex-M4 registers this port touches, from
 * RM0090 rev 19 (RCC 7.3, GPIO 8.4, bxCAN 32.9, TIM2 18.4, FLASH 3.9) and the ARMv7-M ARM
 * (SCB, NVIC, SysTick). Debian ships no CMSIS device headers, so this reviewed subset stands in.
 * Every address and bit below is named after the reference manual.
 */
#ifndef STM32F4_REGS_H
#define STM32F4_REGS_H
#include <stdint.h>

#define REG32(addr) (*(volatile uint32_t *)(uintptr_t)(addr))

/* RCC (RM0090 7.3), base 0x40023800 */
#define RCC_BASE 0x40023800u
#define RCC_CR REG32(RCC_BASE + 0x00u)
#define RCC_PLLCFGR REG32(RCC_BASE + 0x04u)
#define RCC_CFGR REG32(RCC_BASE + 0x08u)
#define RCC_AHB1ENR REG32(RCC_BASE + 0x30u)
#define RCC_APB1ENR REG32(RCC_BASE + 0x40u)
#define RCC_CR_HSEON (1u << 16)
#define RCC_CR_HSERDY (1u << 17)
#define RCC_CR_PLLON (1u << 24)
#define RCC_CR_PLLRDY (1u << 25)
#define RCC_PLLCFGR_SRC_HSE (1u << 22)
#define RCC_CFGR_SW_PLL 2u
#define RCC_CFGR_SWS_MASK (3u << 2)
#define RCC_CFGR_SWS_PLL (2u << 2)
#define RCC_CFGR_PPRE1_DIV4 (5u << 10)
#define RCC_CFGR_PPRE2_DIV2 (4u << 13)
#define RCC_AHB1ENR_GPIOBEN (1u << 1)
#define RCC_APB1ENR_TIM2EN (1u << 0)
#define RCC_APB1ENR_CAN1EN (1u << 25)

/* FLASH interface (RM0090 3.9), base 0x40023C00 */
#define FLASH_ACR REG32(0x40023C00u)
#define FLASH_ACR_LATENCY_5WS 5u
#define FLASH_ACR_PRFTEN (1u << 8)
#define FLASH_ACR_ICEN (1u << 9)
#define FLASH_ACR_DCEN (1u << 10)

/* GPIOB (RM0090 8.4), base 0x40020400 */
#define GPIOB_BASE 0x40020400u
#define GPIOB_MODER REG32(GPIOB_BASE + 0x00u)
#define GPIOB_OSPEEDR REG32(GPIOB_BASE + 0x08u)
#define GPIOB_PUPDR REG32(GPIOB_BASE + 0x0Cu)
#define GPIOB_AFRH REG32(GPIOB_BASE + 0x24u)
#define GPIO_MODE_AF 2u
#define GPIO_AF9_CAN1 9u

/* TIM2, 32-bit general-purpose timer (RM0090 18.4), base 0x40000000 */
#define TIM2_BASE 0x40000000u
#define TIM2_CR1 REG32(TIM2_BASE + 0x00u)
#define TIM2_DIER REG32(TIM2_BASE + 0x0Cu)
#define TIM2_SR REG32(TIM2_BASE + 0x10u)
#define TIM2_EGR REG32(TIM2_BASE + 0x14u)
#define TIM2_CNT REG32(TIM2_BASE + 0x24u)
#define TIM2_PSC REG32(TIM2_BASE + 0x28u)
#define TIM2_ARR REG32(TIM2_BASE + 0x2Cu)
#define TIM2_CCR1 REG32(TIM2_BASE + 0x34u)
#define TIM_CR1_CEN (1u << 0)
#define TIM_DIER_UIE (1u << 0)
#define TIM_DIER_CC1IE (1u << 1)
#define TIM_SR_UIF (1u << 0)
#define TIM_SR_CC1IF (1u << 1)
#define TIM_EGR_UG (1u << 0)

/* bxCAN1 (RM0090 32.9), base 0x40006400 */
#define CAN1_BASE 0x40006400u
#define CAN_MCR REG32(CAN1_BASE + 0x000u)
#define CAN_MSR REG32(CAN1_BASE + 0x004u)
#define CAN_TSR REG32(CAN1_BASE + 0x008u)
#define CAN_RF0R REG32(CAN1_BASE + 0x00Cu)
#define CAN_IER REG32(CAN1_BASE + 0x014u)
#define CAN_ESR REG32(CAN1_BASE + 0x018u)
#define CAN_BTR REG32(CAN1_BASE + 0x01Cu)
#define CAN_TIR(m) REG32(CAN1_BASE + 0x180u + 0x10u * (m))
#define CAN_TDTR(m) REG32(CAN1_BASE + 0x184u + 0x10u * (m))
#define CAN_TDLR(m) REG32(CAN1_BASE + 0x188u + 0x10u * (m))
#define CAN_TDHR(m) REG32(CAN1_BASE + 0x18Cu + 0x10u * (m))
#define CAN_RI0R REG32(CAN1_BASE + 0x1B0u)
#define CAN_RDT0R REG32(CAN1_BASE + 0x1B4u)
#define CAN_RDL0R REG32(CAN1_BASE + 0x1B8u)
#define CAN_RDH0R REG32(CAN1_BASE + 0x1BCu)
#define CAN_FMR REG32(CAN1_BASE + 0x200u)
#define CAN_FM1R REG32(CAN1_BASE + 0x204u)
#define CAN_FS1R REG32(CAN1_BASE + 0x20Cu)
#define CAN_FFA1R REG32(CAN1_BASE + 0x214u)
#define CAN_FA1R REG32(CAN1_BASE + 0x21Cu)
#define CAN_FR1(b) REG32(CAN1_BASE + 0x240u + 8u * (b))
#define CAN_FR2(b) REG32(CAN1_BASE + 0x244u + 8u * (b))
#define CAN_MCR_INRQ (1u << 0)
#define CAN_MCR_SLEEP (1u << 1)
#define CAN_MCR_TXFP (1u << 2)
#define CAN_MCR_ABOM (1u << 6)
#define CAN_MSR_INAK (1u << 0)
#define CAN_MSR_SLAK (1u << 1)
#define CAN_TSR_TME0 (1u << 26)
#define CAN_TSR_CODE_SHIFT 24u
#define CAN_RF0R_FMP0_MASK 3u
#define CAN_RF0R_FOVR0 (1u << 4)
#define CAN_RF0R_RFOM0 (1u << 5)
#define CAN_IER_TMEIE (1u << 0)
#define CAN_IER_FMPIE0 (1u << 1)
#define CAN_IER_FOVIE0 (1u << 3)
#define CAN_TIR_TXRQ (1u << 0)
#define CAN_TIR_RTR (1u << 1)
#define CAN_TIR_IDE (1u << 2)
#define CAN_TIR_STID_SHIFT 21u
#define CAN_FMR_FINIT (1u << 0)

/* Cortex-M4 system control (ARMv7-M ARM B3.2, B3.4) */
#define SCB_CPACR REG32(0xE000ED88u)
#define SCB_CPACR_CP10_CP11_FULL (0xFu << 20)
#define NVIC_ISER(n) REG32(0xE000E100u + 4u * (n))
#define NVIC_IPR8(irq) (*(volatile uint8_t *)(uintptr_t)(0xE000E400u + (irq)))

/* IRQ numbers (RM0090 table 61) */
#define IRQ_CAN1_TX 19u
#define IRQ_CAN1_RX0 20u
#define IRQ_TIM2 28u

/* Clocks set by system_stm32f4.c: HSE 8 MHz crystal -> PLL 168 MHz, APB1 42 MHz (timers x2) */
#define SYSCLK_HZ 168000000u
#define APB1_HZ 42000000u
#define TIM2_CLK_HZ 84000000u

static inline void nvic_enable(uint32_t irq, uint8_t prio)
{
    NVIC_IPR8(irq) = (uint8_t)(prio << 4);
    NVIC_ISER(irq >> 5) = 1u << (irq & 31u);
}

static inline uint32_t irq_save(void)
{
    uint32_t primask;
    __asm volatile("mrs %0, primask\n cpsid i" : "=r"(primask)::"memory");
    return primask;
}

static inline void irq_restore(uint32_t primask)
{
    __asm volatile("msr primask, %0" ::"r"(primask) : "memory");
}

static inline void wfi(void) { __asm volatile("wfi" ::: "memory"); }

#endif /* STM32F4_REGS_H */
