/* Register access over SPI for parts that use the common "R/W bit + 7-bit address" framing
 * (ICM-42688-P, LSM6DSO, ...): the first byte is the register address with bit 7 set for a
 * read and clear for a write; data follows in the same chip-select window, the address
 * auto-incrementing (except on FIFO data registers, which the part handles). This adapts a raw
 * SPI transfer HAL to the register-bus HAL the drivers use. */
#ifndef KT_SPI_REGBUS_H
#define KT_SPI_REGBUS_H

#include <stddef.h>
#include <stdint.h>

#include "kt_hal.h"

typedef struct kt_spi_hal {
    void *ctx;
    /* One chip-select window: assert CS, clock out `n` bytes of `tx` while reading `n` into
     * `rx` (either may be NULL), release CS. Returns 0 on success. */
    int (*transfer)(void *ctx, const uint8_t *tx, uint8_t *rx, size_t n);
    void (*delay_us)(void *ctx, uint32_t us);
} kt_spi_hal;

#define KT_SPI_REGBUS_MAX 64 /* bytes per transaction after the address byte */

/* A register-bus HAL whose ctx is `spi` (which must outlive it). */
kt_bus_hal kt_spi_regbus(const kt_spi_hal *spi);

#endif
