#include "mock_bus.h"

#include <string.h>

#include "kt_icm42688.h"

void mock_icm_init(mock_icm *m)
{
    memset(m, 0, sizeof *m);
    m->who_am_i = ICM42688_WHO_AM_I_VALUE;
    m->reg[ICM42688_INTF_CONFIG0] = 0x30;
    m->reg[ICM42688_GYRO_CONFIG0] = 0x06;
    m->reg[ICM42688_ACCEL_CONFIG0] = 0x06;
    m->delay_after_reset_us = -1;
}

static int bus_read(void *ctx, uint8_t reg, uint8_t *buf, size_t n)
{
    mock_icm *m = ctx;
    size_t i;
    if (++m->transactions == m->fail_at) {
        return 1;
    }
    if (m->reset_seen && m->delay_after_reset_us < 0) {
        m->delay_after_reset_us = (int)m->delayed_us;
    }
    for (i = 0; i < n; i++) {
        uint8_t r = (uint8_t)(reg + (reg == ICM42688_FIFO_DATA ? 0 : i));
        if (r == ICM42688_FIFO_DATA) {
            /* FIFO_DATA does not auto-increment: every byte pops the FIFO; an empty FIFO
             * reads 0xFF (a header with the "empty" bit set). */
            if (m->fifo_len) {
                buf[i] = m->fifo[0];
                memmove(m->fifo, m->fifo + 1, --m->fifo_len);
            } else {
                buf[i] = 0xFF;
            }
        } else if (r == ICM42688_FIFO_COUNTH) {
            buf[i] = (uint8_t)(m->fifo_len >> 8);
        } else if (r == ICM42688_FIFO_COUNTL) {
            buf[i] = (uint8_t)m->fifo_len;
        } else if (r == ICM42688_WHO_AM_I) {
            buf[i] = m->who_am_i;
        } else {
            buf[i] = m->reg[r & 0x7F];
        }
    }
    return 0;
}

static int bus_write(void *ctx, uint8_t reg, const uint8_t *buf, size_t n)
{
    mock_icm *m = ctx;
    size_t i;
    if (++m->transactions == m->fail_at) {
        return 1;
    }
    if (m->reset_seen && m->delay_after_reset_us < 0) {
        m->delay_after_reset_us = (int)m->delayed_us;
    }
    for (i = 0; i < n; i++) {
        uint8_t r = (uint8_t)((reg + i) & 0x7F);
        if (m->n_log < MOCK_LOG_CAP) {
            m->log_reg[m->n_log] = r;
            m->log_val[m->n_log] = buf[i];
            m->n_log++;
        }
        m->reg[r] = buf[i];
        if (r == ICM42688_DEVICE_CONFIG && (buf[i] & 1u)) {
            uint8_t who = m->who_am_i;
            memset(m->reg, 0, sizeof m->reg);
            m->reg[ICM42688_INTF_CONFIG0] = 0x30;
            m->reg[ICM42688_GYRO_CONFIG0] = 0x06;
            m->reg[ICM42688_ACCEL_CONFIG0] = 0x06;
            m->who_am_i = who;
            m->fifo_len = 0;
            m->reset_seen = 1;
            m->delayed_us = 0;
        }
        if (r == ICM42688_SIGNAL_PATH_RESET && (buf[i] & 0x02u)) {
            m->fifo_len = 0;
        }
    }
    return 0;
}

static void bus_delay(void *ctx, uint32_t us)
{
    mock_icm *m = ctx;
    m->delayed_us += us;
}

kt_bus_hal mock_icm_bus(mock_icm *m)
{
    kt_bus_hal h;
    h.ctx = m;
    h.read = bus_read;
    h.write = bus_write;
    h.delay_us = bus_delay;
    return h;
}

static void push16(mock_icm *m, uint16_t v)
{
    m->fifo[m->fifo_len++] = (uint8_t)(v >> 8);
    m->fifo[m->fifo_len++] = (uint8_t)v;
}

void mock_icm_push(mock_icm *m, uint8_t header, const int16_t acc[3], const int16_t gyr[3],
                   int8_t temp, uint16_t tmst)
{
    int k;
    if (m->fifo_len + 16 > MOCK_FIFO_CAP) {
        return;
    }
    m->fifo[m->fifo_len++] = header;
    for (k = 0; k < 3; k++) {
        push16(m, (uint16_t)acc[k]);
    }
    for (k = 0; k < 3; k++) {
        push16(m, (uint16_t)gyr[k]);
    }
    m->fifo[m->fifo_len++] = (uint8_t)temp;
    push16(m, tmst);
}

int mock_icm_last_write(const mock_icm *m, uint8_t reg)
{
    int i, v = -1;
    for (i = 0; i < m->n_log; i++) {
        if (m->log_reg[i] == reg) {
            v = m->log_val[i];
        }
    }
    return v;
}

int mock_icm_first_write_index(const mock_icm *m, uint8_t reg)
{
    int i;
    for (i = 0; i < m->n_log; i++) {
        if (m->log_reg[i] == reg) {
            return i;
        }
    }
    return -1;
}
