#include "mock_hal.h"

#include <string.h>

static int adc_ready(void *ctx)
{
    mock_adc *m = ctx;
    return m->conversions < 4 * m->n_packets;
}

static void adc_read(void *ctx, uint16_t out[3])
{
    mock_adc *m = ctx;
    int k = m->conversions / 4, j = m->conversions % 4;
    out[0] = (uint16_t)(m->level[k][m->sel[0]] | m->high_bits);
    out[1] = (uint16_t)(m->level[k][4 + m->sel[1]] | m->high_bits);
    out[2] = (uint16_t)((m->level[k][8] + m->direct_extra[j]) | m->high_bits);
    m->conversions++;
    if (j == 3 && m->tick) {
        m->tick->count = m->tick_at_send[k];
    }
}

static void adc_mux(void *ctx, unsigned mux, unsigned input)
{
    mock_adc *m = ctx;
    m->sel[mux & 1u] = input & 3u;
    m->mux_calls++;
}

kt_adc_hal mock_adc_hal(mock_adc *m)
{
    kt_adc_hal h;
    h.ctx = m;
    h.ready = adc_ready;
    h.read = adc_read;
    h.mux_select = adc_mux;
    return h;
}

static void uart_write(void *ctx, const uint8_t *buf, size_t n)
{
    mock_uart *u = ctx;
    if (u->n + n <= sizeof u->buf) {
        memcpy(u->buf + u->n, buf, n);
        u->n += n;
    }
    u->writes++;
}

kt_uart_hal mock_uart_hal(mock_uart *u)
{
    kt_uart_hal h;
    h.ctx = u;
    h.write = uart_write;
    return h;
}
