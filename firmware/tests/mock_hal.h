/* Mocks of the HAL for host tests: a scripted triple ADC behind two multiplexers, a UART that
 * captures bytes, and a tick the test moves by hand. */
#ifndef KT_MOCK_HAL_H
#define KT_MOCK_HAL_H

#include <stddef.h>
#include <stdint.h>

#include "kt_hal.h"
#include "kt_tick.h"

#define MOCK_MAX_PACKETS 256
#define MOCK_UART_CAP 65536

/* The analog world: for packet k, the level each input shows while packet k's four
 * conversions run. Field f of the packet is multiplexer-1 input f (f < 4), multiplexer-2
 * input f-4 (4 <= f < 8), or the direct input (f = 8). The ADC returns whatever the
 * multiplexers select, so a firmware that routes wrongly sends wrong values. */
typedef struct mock_adc {
    uint16_t level[MOCK_MAX_PACKETS][9];
    uint16_t tick_at_send[MOCK_MAX_PACKETS]; /* tick set when packet k's last result is read */
    int n_packets;
    int conversions;            /* results read so far */
    unsigned sel[2];            /* multiplexer inputs currently selected */
    int mux_calls;
    uint16_t high_bits;         /* OR-ed into every result (bits the firmware must mask) */
    uint16_t direct_extra[4];   /* added to the direct input at conversion j of a packet */
    kt_tick *tick;
} mock_adc;

typedef struct mock_uart {
    uint8_t buf[MOCK_UART_CAP];
    size_t n;
    int writes;
} mock_uart;

kt_adc_hal mock_adc_hal(mock_adc *m);
kt_uart_hal mock_uart_hal(mock_uart *u);

#endif
