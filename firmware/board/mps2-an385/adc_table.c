#include "adc_table.h"

#include "board.h"

static uint32_t due_tick(uint32_t c)
{
    uint32_t k = c / 4u, j = c % 4u;
    uint32_t prev = k ? kt_table_ticks[k - 1u] : 0u;
    return prev + (j + 1u) * (kt_table_ticks[k] - prev) / 4u;
}

static int ready(void *ctx)
{
    adc_table *a = ctx;
    return a->conversion < 4u * kt_table_n && board_ticks() >= due_tick(a->conversion);
}

static void read(void *ctx, uint16_t out[3])
{
    adc_table *a = ctx;
    const uint16_t *lv = kt_table_levels[a->conversion / 4u];
    out[0] = lv[a->sel[0]];
    out[1] = lv[4u + a->sel[1]];
    out[2] = lv[8];
    a->conversion++;
}

static void mux_select(void *ctx, unsigned mux, unsigned input)
{
    adc_table *a = ctx;
    a->sel[mux & 1u] = input & 3u;
}

kt_adc_hal adc_table_hal(adc_table *a)
{
    kt_adc_hal h;
    a->conversion = 0;
    a->sel[0] = a->sel[1] = 0;
    h.ctx = a;
    h.ready = ready;
    h.read = read;
    h.mux_select = mux_select;
    return h;
}

int adc_table_done(const adc_table *a)
{
    return a->conversion >= 4u * kt_table_n;
}
