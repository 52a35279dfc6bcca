#include "board.h"

/* CMSDK APB UART0 */
#define UART0_BASE 0x40004000u
#define UART_DATA (*(volatile uint32_t *)(UART0_BASE + 0x000u))
#define UART_STATE (*(volatile uint32_t *)(UART0_BASE + 0x004u))
#define UART_CTRL (*(volatile uint32_t *)(UART0_BASE + 0x008u))
#define UART_BAUDDIV (*(volatile uint32_t *)(UART0_BASE + 0x010u))
#define UART_STATE_TXFULL 0x1u
#define UART_CTRL_TXEN 0x1u

/* SysTick */
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
/* 25 MHz / 512 = 48828.125: reload 48828 counts gives 511.9987 Hz (-2.6 ppm), well inside a
 * real crystal's tolerance. */
#define SYST_PERIOD (BOARD_CPU_HZ / KT_TICK_HZ)

kt_tick board_tick;
static volatile uint32_t ticks32;

void SysTick_Handler(void)
{
    kt_tick_isr(&board_tick);
    ticks32++;
}

void board_init(void)
{
    kt_tick_reset(&board_tick);
    ticks32 = 0;
    UART_BAUDDIV = BOARD_CPU_HZ / BOARD_BAUD;
    UART_CTRL = UART_CTRL_TXEN;
    SYST_RVR = SYST_PERIOD - 1u;
    SYST_CVR = 0;
    SYST_CSR = 0x7u; /* processor clock, interrupt, enable */
}

static void uart_write(void *ctx, const uint8_t *buf, size_t n)
{
    size_t i;
    (void)ctx;
    for (i = 0; i < n; i++) {
        while (UART_STATE & UART_STATE_TXFULL) {
        }
        UART_DATA = buf[i];
    }
}

kt_uart_hal board_uart(void)
{
    kt_uart_hal h;
    h.ctx = 0;
    h.write = uart_write;
    return h;
}

uint32_t board_ticks(void)
{
    return ticks32;
}

uint32_t board_cycles(void)
{
    uint32_t t, v;
    /* Re-read if the tick interrupt came between the two reads. */
    do {
        t = ticks32;
        v = SYST_CVR;
    } while (t != ticks32);
    return t * SYST_PERIOD + (SYST_PERIOD - 1u - v);
}

void board_wait_for_interrupt(void)
{
    __asm__ volatile("wfi");
}

static int semihost(int op, const void *arg)
{
    int ret;
    __asm__ volatile("mov r0, %1\n\tmov r1, %2\n\tbkpt 0xAB\n\tmov %0, r0"
                     : "=r"(ret)
                     : "r"(op), "r"(arg)
                     : "r0", "r1", "memory");
    return ret;
}

void board_semihost_write(const char *s)
{
    semihost(0x04, s); /* SYS_WRITE0 */
}

void board_semihost_exit(int code)
{
    /* SYS_EXIT with ADP_Stopped_ApplicationExit (0x20026); 32-bit semihosting has no exit
     * status, so a failure is reported as ADP_Stopped_InternalError (0x20024). */
    semihost(0x18, (const void *)(code == 0 ? 0x20026u : 0x20024u));
    for (;;) {
    }
}
