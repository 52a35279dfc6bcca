/* MPS2 AN385 board support: CMSDK APB UART0, SysTick as the 512 Hz tick and a cycle clock,
 * ARM semihosting for the end-of-run report and exit (QEMU: -semihosting-config enable=on). */
#ifndef KT_BOARD_H
#define KT_BOARD_H

#include <stdint.h>

#include "kt_hal.h"
#include "kt_tick.h"

#define BOARD_CPU_HZ 25000000u /* SYSCLK of the AN385 FPGA image (QEMU models the same) */
#define BOARD_BAUD 115200u

extern kt_tick board_tick;

void board_init(void);
kt_uart_hal board_uart(void);
/* Ticks since reset, not wrapped (the synthetic ADC schedules against it). */
uint32_t board_ticks(void);
/* CPU clock cycles since reset (SysTick-derived; wraps after 171 s). */
uint32_t board_cycles(void);
void board_wait_for_interrupt(void);
void board_semihost_write(const char *s);
void board_semihost_exit(int code);

#endif
