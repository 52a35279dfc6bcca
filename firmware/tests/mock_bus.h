/* A mocked ICM-42688-P on the register bus: a register file with reset values, a FIFO fed by
 * the test, a log of writes, and injectable bus errors. */
#ifndef KT_MOCK_BUS_H
#define KT_MOCK_BUS_H

#include <stddef.h>
#include <stdint.h>

#include "kt_hal.h"

#define MOCK_FIFO_CAP 2048
#define MOCK_LOG_CAP 64

typedef struct mock_icm {
    uint8_t reg[128];
    uint8_t who_am_i;
    uint8_t fifo[MOCK_FIFO_CAP];
    size_t fifo_len;
    uint8_t log_reg[MOCK_LOG_CAP], log_val[MOCK_LOG_CAP];
    int n_log;
    uint32_t delayed_us;
    int delay_after_reset_us;  /* delay seen between the soft reset and the next access */
    int reset_seen;
    int fail_at;                /* transaction number that fails (0 = never) */
    int transactions;
} mock_icm;

void mock_icm_init(mock_icm *m);
kt_bus_hal mock_icm_bus(mock_icm *m);
/* Append one 16-byte FIFO packet 3 (header, accel, gyro, temperature, timestamp). */
void mock_icm_push(mock_icm *m, uint8_t header, const int16_t acc[3], const int16_t gyr[3],
                   int8_t temp, uint16_t tmst);
/* Value of the last write to `reg`, or -1. */
int mock_icm_last_write(const mock_icm *m, uint8_t reg);
/* Index in the write log of the first write to `reg`, or -1. */
int mock_icm_first_write_index(const mock_icm *m, uint8_t reg);

#endif
