/*
 * startup_stm32f4.c - vector table and reset handler for the STM32F405/407 (Cortex-M4F):
 * copies .data, clears .bss, grants the FPU (CPACR CP10/CP11), sets the clocks, calls main.
 */
#include <stdint.h>

#include "stm32f4_regs.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
extern int main(void);
void system_clock_init(void);
void Reset_Handler(void);
void Default_Handler(void);
void CAN1_TX_IRQHandler(void);
void CAN1_RX0_IRQHandler(void);
void TIM2_IRQHandler(void);

void Default_Handler(void)
{
    for (;;) { /* an unexpected exception: stop here for the debugger (and the watchdog) */
    }
}

void Reset_Handler(void)
{
    const uint32_t *src = &_sidata;
    for (uint32_t *dst = &_sdata; dst < &_edata;) {
        *dst++ = *src++;
    }
    for (uint32_t *dst = &_sbss; dst < &_ebss;) {
        *dst++ = 0u;
    }
    SCB_CPACR |= SCB_CPACR_CP10_CP11_FULL;
    __asm volatile("dsb\n isb" ::: "memory");
    system_clock_init();
    (void)main();
    for (;;) {
    }
}

/* The 16 core exceptions, then the device's IRQs 0..28 (CAN1_TX 19, CAN1_RX0 20, TIM2 28); only
 * these three are ever enabled, every other slot takes Default_Handler. */
#define N_VECTORS (16u + 29u)
typedef void (*vector_t)(void);
__attribute__((section(".isr_vector"), used)) static const vector_t vectors[N_VECTORS] = {
    (vector_t)(uintptr_t)&_estack, Reset_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, CAN1_TX_IRQHandler,
    CAN1_RX0_IRQHandler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    TIM2_IRQHandler,
};
