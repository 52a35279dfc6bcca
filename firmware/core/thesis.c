#include "kt_thesis.h"

static void put_be16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v >> 8);
    p[1] = (uint8_t)(v & 0xFFu);
}

void kt_thesis_packet(uint8_t out[KT_THESIS_PACKET_LEN], uint16_t tick,
                      const uint16_t fields[KT_THESIS_N_FIELDS])
{
    unsigned i;
    put_be16(out, tick);
    for (i = 0; i < KT_THESIS_N_FIELDS; i++) {
        put_be16(out + 2 + 2 * i, (uint16_t)(fields[i] & KT_THESIS_FIELD_MASK));
    }
    put_be16(out + 20, KT_THESIS_SYNC);
}

static void clear_sample(kt_thesis_sampler *s)
{
    unsigned i;
    for (i = 0; i < KT_THESIS_N_FIELDS; i++) {
        s->sample[i] = KT_THESIS_EMPTY;
    }
}

static int sample_ready(const kt_thesis_sampler *s)
{
    unsigned i;
    for (i = 0; i < KT_THESIS_N_FIELDS; i++) {
        if (s->sample[i] == KT_THESIS_EMPTY) {
            return 0;
        }
    }
    return 1;
}

void kt_thesis_init(kt_thesis_sampler *s, const kt_adc_hal *adc)
{
    clear_sample(s);
    s->port1 = 0;
    s->port2 = 0;
    s->packets_sent = 0;
    s->conversions = 0;
    adc->mux_select(adc->ctx, 0, 0);
    adc->mux_select(adc->ctx, 1, 0);
}

int kt_thesis_poll(kt_thesis_sampler *s, const kt_adc_hal *adc, const kt_tick *tick,
                   const kt_uart_hal *uart, uint8_t *sent)
{
    uint8_t packet[KT_THESIS_PACKET_LEN];
    unsigned i;

    if (adc->ready(adc->ctx)) {
        uint16_t r[3];
        adc->read(adc->ctx, r);
        /* The multiplexers switch as soon as their result is read, as in C.1, so the next
         * conversion already sees the next input. */
        s->sample[s->port1] = (uint16_t)(r[0] & KT_THESIS_FIELD_MASK);
        s->port1 = (uint8_t)((s->port1 + 1u) % 4u);
        adc->mux_select(adc->ctx, 0, s->port1);
        s->sample[4u + s->port2] = (uint16_t)(r[1] & KT_THESIS_FIELD_MASK);
        s->port2 = (uint8_t)((s->port2 + 1u) % 4u);
        adc->mux_select(adc->ctx, 1, s->port2);
        s->sample[8] = (uint16_t)(r[2] & KT_THESIS_FIELD_MASK);
        s->conversions++;
    }
    if (!sample_ready(s)) {
        return 0;
    }
    /* The tick is read when the packet goes out, not when its samples were taken. */
    kt_thesis_packet(packet, kt_tick_now(tick), s->sample);
    uart->write(uart->ctx, packet, sizeof packet);
    clear_sample(s);
    s->packets_sent++;
    if (sent) {
        for (i = 0; i < KT_THESIS_PACKET_LEN; i++) {
            sent[i] = packet[i];
        }
    }
    return 1;
}
