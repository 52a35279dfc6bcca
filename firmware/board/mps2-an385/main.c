/* The thesis firmware (Appendix C.1) on an emulated MPS2 AN385: the portable sampler fed by the
 * synthetic ADC table, packets out of UART0. At the end of the table it reports packet count and
 * per-packet CPU cycles through semihosting and exits QEMU.
 *
 * Unlike C.1's busy loop, the main loop sleeps (WFI) while no conversion is due: the table ADC
 * only changes state at a tick interrupt, so nothing is missed, and under `-icount ...,sleep=on`
 * the emulated time then follows the host clock while the cycle counts stay deterministic. */
#include "adc_table.h"
#include "board.h"
#include "kt_thesis.h"

static void put_u32(char *out, const char *label, uint32_t v)
{
    char digits[11];
    int n = 0;
    while (*label) {
        *out++ = *label++;
    }
    do {
        digits[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v);
    while (n) {
        *out++ = digits[--n];
    }
    *out = '\0';
}

static void report(const char *label, uint32_t v)
{
    char line[64];
    put_u32(line, label, v);
    board_semihost_write(line);
}

int main(void)
{
    static kt_thesis_sampler s;
    static adc_table table;
    kt_adc_hal adc;
    kt_uart_hal uart;
    uint32_t packet_cycles = 0, worst_packet = 0, total_packet = 0, worst_poll = 0, end;

    board_init();
    adc = adc_table_hal(&table);
    uart = board_uart();
    kt_thesis_init(&s, &adc);

    while (!adc_table_done(&table)) {
        uint32_t c0, dc;
        int sent;
        /* Interrupts masked between the check and WFI, so a tick arriving in between still
         * wakes the core (WFI wakes on a pending interrupt even when masked). */
        __asm__ volatile("cpsid i" ::: "memory");
        if (!adc.ready(adc.ctx)) {
            board_wait_for_interrupt();
            __asm__ volatile("cpsie i" ::: "memory");
            continue; /* the tick interrupt ran; nothing else can have changed */
        }
        __asm__ volatile("cpsie i" ::: "memory");
        /* Measured: the four polls that read a conversion, the 4th also building and writing
         * the packet. Tick interrupts falling inside are included. */
        c0 = board_cycles();
        sent = kt_thesis_poll(&s, &adc, &board_tick, &uart, 0);
        dc = board_cycles() - c0;
        if (dc > worst_poll) {
            worst_poll = dc;
        }
        packet_cycles += dc;
        if (sent) {
            if (packet_cycles > worst_packet) {
                worst_packet = packet_cycles;
            }
            total_packet += packet_cycles;
            packet_cycles = 0;
        }
    }
    end = board_ticks() + 64u; /* 125 ms for the last bytes to leave */
    while (board_ticks() < end) {
        board_wait_for_interrupt();
    }
    report("kinetrack-fw: packets=", s.packets_sent);
    report(" conversions=", s.conversions);
    report(" worst_packet_cycles=", worst_packet);
    report(" mean_packet_cycles=", s.packets_sent ? total_packet / s.packets_sent : 0u);
    report(" worst_poll_cycles=", worst_poll);
    report(" cpu_hz=", BOARD_CPU_HZ);
    board_semihost_write("\n");
    board_semihost_exit(s.packets_sent == kt_table_n ? 0 : 1);
    return 0;
}
