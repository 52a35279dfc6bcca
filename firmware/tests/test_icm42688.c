/* Host tests of the ICM-42688-P driver against a mocked register bus. */
#include <string.h>

#include "harness.h"
#include "kt_icm42688.h"
#include "kt_spi_regbus.h"
#include "mock_bus.h"

static mock_icm m;
static kt_bus_hal bus;
static kt_icm42688 dev;
static const kt_icm_config cfg_1k = {KT_ICM_ODR_1000HZ, 16, 2000};

static void setup(void)
{
    mock_icm_init(&m);
    bus = mock_icm_bus(&m);
}

static void init_configures_ranges_rate_fifo_and_power(void)
{
    kt_icm_config c = {KT_ICM_ODR_200HZ, 4, 500};
    setup();
    CHECK_EQ(kt_icm_init(&dev, &bus, &c, 3), KT_ICM_OK);
    CHECK_EQ(mock_icm_first_write_index(&m, ICM42688_DEVICE_CONFIG), 1); /* reset first */
    CHECK(m.delay_after_reset_us >= 1000);
    CHECK_EQ(m.reg[ICM42688_GYRO_CONFIG0], (2 << 5) | 0x07);  /* 500 dps, 200 Hz */
    CHECK_EQ(m.reg[ICM42688_ACCEL_CONFIG0], (2 << 5) | 0x07); /* 4 g, 200 Hz */
    CHECK_EQ(m.reg[ICM42688_FIFO_CONFIG], 0x40);
    CHECK_EQ(m.reg[ICM42688_FIFO_CONFIG1], 0x07);
    CHECK_EQ(m.reg[ICM42688_PWR_MGMT0], 0x0F);
    CHECK_EQ(m.reg[ICM42688_INTF_CONFIG0], 0x30);
    /* sensors powered after they are configured */
    CHECK(mock_icm_first_write_index(&m, ICM42688_PWR_MGMT0) >
          mock_icm_first_write_index(&m, ICM42688_ACCEL_CONFIG0));
    CHECK(kt_icm_accel_lsb_per_g(&c) == 8192.0);
    CHECK(kt_icm_gyro_lsb_per_dps(&c) == 65.536);
}

static void wrong_device_is_refused_and_left_off(void)
{
    setup();
    m.who_am_i = 0x6A; /* an LSM6DSO answering */
    CHECK_EQ(kt_icm_init(&dev, &bus, &cfg_1k, 0), KT_ICM_WRONG_DEVICE);
    CHECK_EQ(mock_icm_last_write(&m, ICM42688_PWR_MGMT0), -1);
}

static void unsupported_config_is_refused_before_touching_the_bus(void)
{
    kt_icm_config c = {KT_ICM_ODR_1000HZ, 3, 2000};
    setup();
    CHECK_EQ(kt_icm_init(&dev, &bus, &c, 0), KT_ICM_BAD_CONFIG);
    CHECK_EQ(m.transactions, 0);
    c.accel_fs_g = 16;
    c.gyro_fs_dps = 300;
    CHECK_EQ(kt_icm_init(&dev, &bus, &c, 0), KT_ICM_BAD_CONFIG);
}

static void bus_errors_are_reported(void)
{
    int at;
    for (at = 1; at <= 4; at++) {
        setup();
        m.fail_at = at;
        CHECK_EQ(kt_icm_init(&dev, &bus, &cfg_1k, 0), KT_ICM_BUS_ERROR);
    }
    setup();
    CHECK_EQ(kt_icm_init(&dev, &bus, &cfg_1k, 0), KT_ICM_OK);
    m.fail_at = m.transactions + 1;
    CHECK_EQ(kt_icm_read_fifo(&dev, NULL, 0), KT_ICM_BUS_ERROR);
}

static void fifo_packets_become_samples(void)
{
    kt_imu_sample out[8];
    int16_t a[3] = {2048, -2048, 0x1234}, g[3] = {-16, 164, -32767};
    int i;
    setup();
    CHECK_EQ(kt_icm_init(&dev, &bus, &cfg_1k, 5), KT_ICM_OK);
    for (i = 0; i < 3; i++) {
        a[2] = (int16_t)(0x1234 + i);
        /* timestamps 65000, 65999, 1 462 (wrapped): steps of 999 and 999 us */
        mock_icm_push(&m, 0x68, a, g, (int8_t)(-10 + i), (uint16_t)(65000u + 999u * (unsigned)i));
    }
    m.fifo[m.fifo_len++] = 0x68; /* a partial 4th packet: 5 bytes */
    m.fifo[m.fifo_len++] = 0;
    m.fifo[m.fifo_len++] = 0;
    m.fifo[m.fifo_len++] = 0;
    m.fifo[m.fifo_len++] = 0;
    CHECK_EQ(kt_icm_read_fifo(&dev, out, 8), 3);
    for (i = 0; i < 3; i++) {
        CHECK_EQ(out[i].acc[0], 2048);
        CHECK_EQ(out[i].acc[1], -2048);
        CHECK_EQ(out[i].acc[2], 0x1234 + i);
        CHECK_EQ(out[i].gyr[0], -16);
        CHECK_EQ(out[i].gyr[1], 164);
        CHECK_EQ(out[i].gyr[2], -32767);
        CHECK_EQ(out[i].temp, (-10 + i) * 64);
        CHECK_EQ(out[i].sensor_id, 5);
        CHECK_EQ(out[i].time_us, 999u * (unsigned)i);
    }
    CHECK_EQ(m.fifo_len, 5); /* the partial packet waits */
}

static void max_limits_the_read_and_the_rest_stays(void)
{
    kt_imu_sample out[2];
    int16_t a[3] = {1, 2, 3}, g[3] = {4, 5, 6};
    int i;
    setup();
    CHECK_EQ(kt_icm_init(&dev, &bus, &cfg_1k, 0), KT_ICM_OK);
    for (i = 0; i < 5; i++) {
        mock_icm_push(&m, 0x68, a, g, 0, (uint16_t)(1000 * i));
    }
    CHECK_EQ(kt_icm_read_fifo(&dev, out, 2), 2);
    CHECK_EQ(m.fifo_len, 3 * 16);
    CHECK_EQ(kt_icm_read_fifo(&dev, out, 2), 2);
    CHECK_EQ(out[1].time_us, 3000);
}

static void invalid_markers_dropped_and_counted(void)
{
    kt_imu_sample out[4];
    int16_t bad[3] = {-32768, -32768, -32768}, a[3] = {7, 8, 9}, g[3] = {1, 2, 3};
    setup();
    CHECK_EQ(kt_icm_init(&dev, &bus, &cfg_1k, 0), KT_ICM_OK);
    mock_icm_push(&m, 0x68, bad, g, 0, 100);  /* gyro still starting: accel invalid */
    mock_icm_push(&m, 0x68, a, bad, 0, 1100);
    mock_icm_push(&m, 0x68, a, g, 0, 2100);
    CHECK_EQ(kt_icm_read_fifo(&dev, out, 4), 1);
    CHECK_EQ(dev.invalid_packets, 2);
    CHECK_EQ(out[0].acc[2], 9);
    CHECK_EQ(out[0].time_us, 2000); /* time still advances over dropped packets */
}

static void corrupt_header_flushes_the_fifo(void)
{
    kt_imu_sample out[4];
    int16_t a[3] = {1, 2, 3}, g[3] = {4, 5, 6};
    setup();
    CHECK_EQ(kt_icm_init(&dev, &bus, &cfg_1k, 0), KT_ICM_OK);
    mock_icm_push(&m, 0x68, a, g, 0, 0);
    mock_icm_push(&m, 0x50, a, g, 0, 0); /* accel + 20-bit: not packet 3 */
    mock_icm_push(&m, 0x68, a, g, 0, 0);
    CHECK_EQ(kt_icm_read_fifo(&dev, out, 4), KT_ICM_FIFO_CORRUPT);
    CHECK_EQ(m.fifo_len, 0);
    CHECK_EQ(dev.fifo_flushes, 1);
    /* an "empty" header ends the read without error */
    mock_icm_push(&m, 0x80, a, g, 0, 0);
    CHECK_EQ(kt_icm_read_fifo(&dev, out, 4), 0);
}

/* A mocked SPI slave in front of the mocked chip: it decodes each chip-select window (R/W bit,
 * address, data) the way the part does and forwards it to the register file. */
typedef struct mock_spi {
    kt_bus_hal chip;
    int windows, reads, writes, bad;
} mock_spi;

static int spi_transfer(void *ctx, const uint8_t *tx, uint8_t *rx, size_t n)
{
    mock_spi *s = ctx;
    uint8_t addr;
    s->windows++;
    if (!tx || n < 2) {
        s->bad++;
        return 1;
    }
    addr = tx[0] & 0x7Fu;
    if (tx[0] & 0x80u) {
        s->reads++;
        if (!rx) {
            s->bad++;
            return 1;
        }
        rx[0] = 0;
        return s->chip.read(s->chip.ctx, addr, rx + 1, n - 1);
    }
    s->writes++;
    return s->chip.write(s->chip.ctx, addr, tx + 1, n - 1);
}

static void spi_delay(void *ctx, uint32_t us)
{
    mock_spi *s = ctx;
    s->chip.delay_us(s->chip.ctx, us);
}

static void driver_over_spi(void)
{
    static mock_spi ms;
    kt_spi_hal spi = {&ms, spi_transfer, spi_delay};
    kt_bus_hal b;
    kt_imu_sample out[4];
    int16_t a[3] = {100, -200, 300}, g[3] = {-4, 5, -6};
    uint8_t x;
    setup();
    memset(&ms, 0, sizeof ms);
    ms.chip = bus;
    b = kt_spi_regbus(&spi);
    CHECK_EQ(kt_icm_init(&dev, &b, &cfg_1k, 2), KT_ICM_OK);
    CHECK_EQ(ms.bad, 0);
    CHECK_EQ(ms.reads, 1);   /* WHO_AM_I */
    CHECK_EQ(ms.writes, 9);  /* bank, reset, 6 configuration writes, flush */
    CHECK_EQ(m.reg[ICM42688_PWR_MGMT0], 0x0F);
    mock_icm_push(&m, 0x68, a, g, 3, 10);
    mock_icm_push(&m, 0x68, a, g, 3, 1010);
    CHECK_EQ(kt_icm_read_fifo(&dev, out, 4), 2);
    CHECK_EQ(out[1].acc[2], 300);
    CHECK_EQ(out[1].gyr[2], -6);
    CHECK_EQ(out[1].time_us, 1000);
    CHECK_EQ(out[1].sensor_id, 2);
    /* addresses with bit 7 set cannot be framed, nor oversized bursts */
    CHECK(b.read(b.ctx, 0x80, &x, 1) != 0);
    CHECK(b.read(b.ctx, 0x30, NULL, KT_SPI_REGBUS_MAX + 1) != 0);
}

KT_TESTS("icm42688", init_configures_ranges_rate_fifo_and_power,
         wrong_device_is_refused_and_left_off,
         unsupported_config_is_refused_before_touching_the_bus, bus_errors_are_reported,
         fifo_packets_become_samples, max_limits_the_read_and_the_rest_stays,
         invalid_markers_dropped_and_counted, corrupt_header_flushes_the_fifo, driver_over_spi)
