/* Hardware-abstraction layer of the kinetrack reference firmware.
 *
 * The core (sampler, packet builders, tick counter) talks to hardware only through these
 * function pointers, so the same object code runs on the host against mocks and on a
 * Cortex-M board against registers. A struct rather than link-time symbols lets one test
 * binary hold several mocks. */
#ifndef KT_HAL_H
#define KT_HAL_H

#include <stddef.h>
#include <stdint.h>

/* Analog front end of the thesis device (Appendix C.1): two 4:1 multiplexers in front of two
 * inputs of a triple ADC, the third input wired straight to one signal. */
typedef struct kt_adc_hal {
    void *ctx;
    /* Nonzero when a conversion has finished (TRIADC_1_IsDataAvailable). */
    int (*ready)(void *ctx);
    /* The three results of the finished conversion, raw (bits above 13 may be set):
     * out[0] = multiplexer-1 input (TRIADC data 3), out[1] = multiplexer-2 input (data 2),
     * out[2] = the direct input (data 1). Clears the data-available flag. */
    void (*read)(void *ctx, uint16_t out[3]);
    /* Route input `input` (0..3) of multiplexer `mux` (0 or 1) to its ADC channel. */
    void (*mux_select)(void *ctx, unsigned mux, unsigned input);
} kt_adc_hal;

/* A byte sink: blocks until all `n` bytes are queued for transmission. */
typedef struct kt_uart_hal {
    void *ctx;
    void (*write)(void *ctx, const uint8_t *buf, size_t n);
} kt_uart_hal;

/* Register access to a digital IMU over SPI or I2C (the driver does not care which).
 * Both return 0 on success, nonzero on a bus error. */
typedef struct kt_bus_hal {
    void *ctx;
    int (*read)(void *ctx, uint8_t reg, uint8_t *buf, size_t n);
    int (*write)(void *ctx, uint8_t reg, const uint8_t *buf, size_t n);
    /* Busy-wait at least `us` microseconds (reset and start-up times). */
    void (*delay_us)(void *ctx, uint32_t us);
} kt_bus_hal;

#endif
