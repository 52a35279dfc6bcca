#include "kt_icm42688.h"

static int wr(const kt_icm42688 *d, uint8_t reg, uint8_t v)
{
    return d->bus->write(d->bus->ctx, reg, &v, 1);
}

static int gyro_fs_code(uint16_t dps)
{
    switch (dps) {
    case 2000: return 0;
    case 1000: return 1;
    case 500: return 2;
    case 250: return 3;
    default: return -1;
    }
}

static int accel_fs_code(uint8_t g)
{
    switch (g) {
    case 16: return 0;
    case 8: return 1;
    case 4: return 2;
    case 2: return 3;
    default: return -1;
    }
}

static int odr_valid(kt_icm_odr odr)
{
    return odr == KT_ICM_ODR_1000HZ || odr == KT_ICM_ODR_200HZ || odr == KT_ICM_ODR_100HZ ||
           odr == KT_ICM_ODR_500HZ;
}

double kt_icm_accel_lsb_per_g(const kt_icm_config *cfg)
{
    return 32768.0 / (double)cfg->accel_fs_g;
}

double kt_icm_gyro_lsb_per_dps(const kt_icm_config *cfg)
{
    /* 16.4, 32.8, 65.5, 131 LSB/(deg/s) in the datasheet: 32768 / full scale, rounded. */
    return 32768.0 / (double)cfg->gyro_fs_dps;
}

kt_icm_status kt_icm_init(kt_icm42688 *d, const kt_bus_hal *bus, const kt_icm_config *cfg,
                          uint8_t sensor_id)
{
    uint8_t who = 0;
    int gfs = gyro_fs_code(cfg->gyro_fs_dps), afs = accel_fs_code(cfg->accel_fs_g);

    d->bus = bus;
    d->cfg = *cfg;
    d->sensor_id = sensor_id;
    d->time_us = 0;
    d->last_tmst = 0;
    d->have_tmst = 0;
    d->packets = 0;
    d->invalid_packets = 0;
    d->fifo_flushes = 0;
    if (gfs < 0 || afs < 0 || !odr_valid(cfg->odr)) {
        return KT_ICM_BAD_CONFIG;
    }
    if (wr(d, ICM42688_REG_BANK_SEL, 0) || wr(d, ICM42688_DEVICE_CONFIG, 0x01)) {
        return KT_ICM_BUS_ERROR;
    }
    bus->delay_us(bus->ctx, 1000); /* soft reset: 1 ms before the next access */
    if (bus->read(bus->ctx, ICM42688_WHO_AM_I, &who, 1)) {
        return KT_ICM_BUS_ERROR;
    }
    if (who != ICM42688_WHO_AM_I_VALUE) {
        return KT_ICM_WRONG_DEVICE;
    }
    /* FIFO count in bytes, count and data big-endian (the reset value, written so a warm
     * restart after someone else's configuration behaves the same). */
    if (wr(d, ICM42688_INTF_CONFIG0, 0x30) ||
        wr(d, ICM42688_GYRO_CONFIG0, (uint8_t)((gfs << 5) | cfg->odr)) ||
        wr(d, ICM42688_ACCEL_CONFIG0, (uint8_t)((afs << 5) | cfg->odr)) ||
        wr(d, ICM42688_FIFO_CONFIG1, 0x07) || /* accel, gyro, temperature: packet 3 */
        wr(d, ICM42688_FIFO_CONFIG, 0x40) ||  /* stream-to-FIFO */
        wr(d, ICM42688_PWR_MGMT0, 0x0F)) {    /* gyro and accel low-noise mode */
        return KT_ICM_BUS_ERROR;
    }
    bus->delay_us(bus->ctx, 200); /* no register writes for 200 us after a mode change */
    if (wr(d, ICM42688_SIGNAL_PATH_RESET, 0x02)) { /* flush: start from an empty FIFO */
        return KT_ICM_BUS_ERROR;
    }
    return KT_ICM_OK;
}

static int16_t be16(const uint8_t *p)
{
    return (int16_t)(uint16_t)(((unsigned)p[0] << 8) | p[1]);
}

int kt_icm_read_fifo(kt_icm42688 *d, kt_imu_sample *out, size_t max)
{
    uint8_t cnt[2], pkt[ICM42688_FIFO_PACKET3_LEN];
    size_t n_packets, i, n_out = 0;
    const kt_bus_hal *bus = d->bus;

    if (bus->read(bus->ctx, ICM42688_FIFO_COUNTH, cnt, 2)) {
        return KT_ICM_BUS_ERROR;
    }
    /* Whole packets only: a partial one stays in the FIFO for the next read. */
    n_packets = (((size_t)cnt[0] << 8) | cnt[1]) / ICM42688_FIFO_PACKET3_LEN;
    for (i = 0; i < n_packets && n_out < max; i++) {
        unsigned k;
        uint16_t tmst;
        kt_imu_sample *s;
        if (bus->read(bus->ctx, ICM42688_FIFO_DATA, pkt, sizeof pkt)) {
            return KT_ICM_BUS_ERROR;
        }
        if (pkt[0] & ICM42688_HDR_MSG) {
            break; /* FIFO ran empty */
        }
        if ((pkt[0] & 0x70u) != (ICM42688_HDR_ACCEL | ICM42688_HDR_GYRO)) {
            /* Not packet 3: we lost packet alignment; only a flush restores it. */
            wr(d, ICM42688_SIGNAL_PATH_RESET, 0x02);
            d->fifo_flushes++;
            d->have_tmst = 0;
            return KT_ICM_FIFO_CORRUPT;
        }
        d->packets++;
        tmst = (uint16_t)be16(pkt + 14);
        /* The 16-bit timestamp wraps every 65.5 ms; ODR periods are <= 10 ms, so the
         * difference modulo 2^16 is the elapsed time. */
        if (d->have_tmst) {
            d->time_us += (uint16_t)(tmst - d->last_tmst);
        }
        d->last_tmst = tmst;
        d->have_tmst = 1;
        s = &out[n_out];
        for (k = 0; k < 3; k++) {
            s->acc[k] = be16(pkt + 1 + 2 * k);
            s->gyr[k] = be16(pkt + 7 + 2 * k);
        }
        if (s->acc[0] == ICM42688_INVALID_SAMPLE || s->gyr[0] == ICM42688_INVALID_SAMPLE) {
            d->invalid_packets++;
            continue;
        }
        /* FIFO temperature: 2.07 LSB/degC (8 bit); register scale 132.48 = 64 x 2.07. */
        s->temp = (int16_t)((int8_t)pkt[13] * 64);
        s->time_us = d->time_us;
        s->sensor_id = d->sensor_id;
        n_out++;
    }
    return (int)n_out;
}
