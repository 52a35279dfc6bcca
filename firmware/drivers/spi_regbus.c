#include "kt_spi_regbus.h"

static int spi_read(void *ctx, uint8_t reg, uint8_t *buf, size_t n)
{
    const kt_spi_hal *spi = ctx;
    uint8_t tx[1 + KT_SPI_REGBUS_MAX] = {0}, rx[1 + KT_SPI_REGBUS_MAX];
    size_t i;
    if (n == 0 || n > KT_SPI_REGBUS_MAX || (reg & 0x80u)) {
        return -1;
    }
    tx[0] = (uint8_t)(0x80u | reg);
    if (spi->transfer(spi->ctx, tx, rx, n + 1)) {
        return -1;
    }
    for (i = 0; i < n; i++) {
        buf[i] = rx[1 + i];
    }
    return 0;
}

static int spi_write(void *ctx, uint8_t reg, const uint8_t *buf, size_t n)
{
    const kt_spi_hal *spi = ctx;
    uint8_t tx[1 + KT_SPI_REGBUS_MAX];
    size_t i;
    if (n == 0 || n > KT_SPI_REGBUS_MAX || (reg & 0x80u)) {
        return -1;
    }
    tx[0] = reg;
    for (i = 0; i < n; i++) {
        tx[1 + i] = buf[i];
    }
    return spi->transfer(spi->ctx, tx, NULL, n + 1) ? -1 : 0;
}

static void spi_delay(void *ctx, uint32_t us)
{
    const kt_spi_hal *spi = ctx;
    spi->delay_us(spi->ctx, us);
}

kt_bus_hal kt_spi_regbus(const kt_spi_hal *spi)
{
    kt_bus_hal h;
    h.ctx = (void *)spi;
    h.read = spi_read;
    h.write = spi_write;
    h.delay_us = spi_delay;
    return h;
}
