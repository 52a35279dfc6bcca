#include "kt_imu_frame.h"

#include "kt_crc16.h"

static void put_be16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v >> 8);
    p[1] = (uint8_t)v;
}

size_t kt_imu_frame_encode(uint8_t out[KT_IMU_FRAME_LEN], uint16_t seq,
                           const kt_imu_sample *s)
{
    unsigned i;
    uint16_t crc;
    out[0] = KT_IMU_SYNC0;
    out[1] = KT_IMU_SYNC1;
    out[2] = (uint8_t)KT_IMU_LENGTH_V1;
    out[3] = KT_IMU_VERSION;
    put_be16(out + 4, seq);
    put_be16(out + 6, (uint16_t)(s->time_us >> 16));
    put_be16(out + 8, (uint16_t)s->time_us);
    out[10] = s->sensor_id;
    out[11] = KT_IMU_KIND_ACC_GYR_TEMP;
    for (i = 0; i < 3; i++) {
        put_be16(out + 12 + 2 * i, (uint16_t)s->acc[i]);
        put_be16(out + 18 + 2 * i, (uint16_t)s->gyr[i]);
    }
    put_be16(out + 24, (uint16_t)s->temp);
    crc = kt_crc16(out + 2, 1u + KT_IMU_LENGTH_V1);
    put_be16(out + 26, crc);
    return KT_IMU_FRAME_LEN;
}

void kt_imu_link_send(kt_imu_link *link, const kt_imu_sample *s, const kt_uart_hal *uart)
{
    uint8_t frame[KT_IMU_FRAME_LEN];
    size_t n = kt_imu_frame_encode(frame, link->seq, s);
    uart->write(uart->ctx, frame, n);
    link->seq = (uint16_t)(link->seq + 1u);
    link->frames_sent++;
}
