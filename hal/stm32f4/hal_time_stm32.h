/* hal_time_stm32.h - the STM32F4 port's own addition to hal_time.h, used by its CAN driver. */
#ifndef HAL_TIME_STM32_H
#define HAL_TIME_STM32_H
#include <stdint.h>

/* Arms TIM2's compare interrupt for t_us, so that a following WFI ends by then at the latest. */
void hal_time_wake_at_us(uint64_t t_us);

#endif /* HAL_TIME_STM32_H */
