/* The modern-IMU firmware on an emulated MPS2 AN385: the ICM-42688-P driver reads the emulated
 * chip's FIFO at every 512 Hz tick and each sample leaves UART0 as a framed IMU frame
 * (docs/wire-imu.md). At the end it reports counters through semihosting and exits QEMU. */
#include "board.h"
#include "imu_emul.h"
#include "kt_icm42688.h"
#include "kt_imu_frame.h"

#define BATCH 16

static void put_report(const char *label, uint32_t v)
{
    char line[64], digits[11];
    char *o = line;
    int n = 0;
    while (*label) {
        *o++ = *label++;
    }
    do {
        digits[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v);
    while (n) {
        *o++ = digits[--n];
    }
    *o = '\0';
    board_semihost_write(line);
}

int main(void)
{
    static imu_emul emul;
    static kt_icm42688 dev;
    static kt_imu_sample batch[BATCH];
    static const kt_icm_config cfg = {KT_ICM_ODR_200HZ, 16, 2000};
    kt_bus_hal bus;
    kt_uart_hal uart;
    kt_imu_link link = {0, 0};
    uint32_t worst_read = 0, end;
    int status, errors = 0;

    board_init();
    uart = board_uart();
    bus = imu_emul_init(&emul);
    status = kt_icm_init(&dev, &bus, &cfg, 0);
    while (status == KT_ICM_OK && !imu_emul_done(&emul)) {
        uint32_t c0;
        int n, i;
        board_wait_for_interrupt();
        /* The emulated chip's clock: the table's first slot starts at reset. */
        imu_emul_step(&emul, board_cycles() / (BOARD_CPU_HZ / 1000000u));
        c0 = board_cycles();
        n = kt_icm_read_fifo(&dev, batch, BATCH);
        if (n < 0) {
            errors++;
            continue;
        }
        for (i = 0; i < n; i++) {
            kt_imu_link_send(&link, &batch[i], &uart);
        }
        if (n > 0 && board_cycles() - c0 > worst_read) {
            worst_read = board_cycles() - c0;
        }
    }
    end = board_ticks() + 64u;
    while (board_ticks() < end) {
        board_wait_for_interrupt();
    }
    put_report("kinetrack-fw-imu: init=", (uint32_t)(-status));
    put_report(" frames=", link.frames_sent);
    put_report(" fifo_errors=", (uint32_t)errors);
    put_report(" skipped=", emul.skipped);
    put_report(" invalid=", dev.invalid_packets);
    put_report(" worst_read_send_cycles=", worst_read);
    put_report(" cpu_hz=", BOARD_CPU_HZ);
    board_semihost_write("\n");
    board_semihost_exit(status == KT_ICM_OK && link.frames_sent == kt_imu_table_n ? 0 : 1);
    return 0;
}
