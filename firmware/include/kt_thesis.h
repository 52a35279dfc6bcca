/* The thesis device's sampling schedule and 22-byte packet (Nelson 2005, Appendix C.1,
 * Table 5.1): eleven big-endian u16 words, tick, nine 13-bit fields, sync 0xFFFF. */
#ifndef KT_THESIS_H
#define KT_THESIS_H

#include <stdint.h>

#include "kt_hal.h"
#include "kt_tick.h"

#define KT_THESIS_PACKET_LEN 22u
#define KT_THESIS_N_FIELDS 9u
#define KT_THESIS_SYNC 0xFFFFu
#define KT_THESIS_FIELD_MASK 0x1FFFu
/* "Slot empty" marker of C.1's clear_sample(): a 13-bit result can never equal it. */
#define KT_THESIS_EMPTY 0x8000u

/* Lay out one packet. Fields are masked to 13 bits, as the firmware's ADC reads are. */
void kt_thesis_packet(uint8_t out[KT_THESIS_PACKET_LEN], uint16_t tick,
                      const uint16_t fields[KT_THESIS_N_FIELDS]);

/* Running state of the C.1 main loop. */
typedef struct kt_thesis_sampler {
    uint16_t sample[KT_THESIS_N_FIELDS];
    uint8_t port1; /* multiplexer-1 input being converted (fields 0..3) */
    uint8_t port2; /* multiplexer-2 input being converted (fields 4..7) */
    uint32_t packets_sent;
    uint32_t conversions;
} kt_thesis_sampler;

/* init(): both multiplexers on input 0, all slots empty. */
void kt_thesis_init(kt_thesis_sampler *s, const kt_adc_hal *adc);

/* One pass of C.1's for(;;) body: if a conversion finished, store its three results
 * (multiplexer 1 -> field port1, multiplexer 2 -> field 4+port2, direct -> field 8) and
 * advance both multiplexers; then, if all nine slots are filled, read the tick, send the
 * packet and empty the slots. Returns 1 when a packet was sent (copied to `sent` if not
 * NULL), else 0. */
int kt_thesis_poll(kt_thesis_sampler *s, const kt_adc_hal *adc, const kt_tick *tick,
                   const kt_uart_hal *uart, uint8_t *sent);

#endif
