/* The kinetrack framed wire format for digital IMUs, version 1 (spec: docs/wire-imu.md).
 *
 *   off size field
 *   0   2    sync 0xA5 0x5A
 *   2   1    length L: bytes from `version` to the last data byte (9 + 2n; v1 kind 1: 23)
 *   3   1    version (1)
 *   4   2    seq: frame counter of the link, +1 per frame, wraps 0xFFFF -> 0
 *   6   4    time_us: device microsecond clock when the sample was taken (wraps 2^32)
 *   10  1    sensor_id: which IMU on this link
 *   11  1    kind: sample layout (1 = acc x,y,z, gyr x,y,z, temperature: 7 words)
 *   12  2n   data: n signed 16-bit words (raw sensor counts)
 *   3+L 2    CRC-16/CCITT-FALSE over bytes 2 .. 2+L (length through the last data byte)
 * Every multi-byte field is big-endian. */
#ifndef KT_IMU_FRAME_H
#define KT_IMU_FRAME_H

#include <stddef.h>
#include <stdint.h>

#define KT_IMU_SYNC0 0xA5u
#define KT_IMU_SYNC1 0x5Au
#define KT_IMU_VERSION 1u
#define KT_IMU_KIND_ACC_GYR_TEMP 1u
#define KT_IMU_N_WORDS 7u
#define KT_IMU_HEADER_LEN 12u /* sync .. kind */
#define KT_IMU_FRAME_LEN (KT_IMU_HEADER_LEN + 2u * KT_IMU_N_WORDS + 2u) /* 28 */
#define KT_IMU_LENGTH_V1 (KT_IMU_FRAME_LEN - 5u)                       /* 23 */

typedef struct kt_imu_sample {
    uint32_t time_us;
    uint8_t sensor_id;
    int16_t acc[3];
    int16_t gyr[3];
    int16_t temp;
} kt_imu_sample;

/* Encode one version-1 frame; returns its length (KT_IMU_FRAME_LEN). */
size_t kt_imu_frame_encode(uint8_t out[KT_IMU_FRAME_LEN], uint16_t seq,
                           const kt_imu_sample *s);

/* A link's sequence counter. */
typedef struct kt_imu_link {
    uint16_t seq;
    uint32_t frames_sent;
} kt_imu_link;



#include "kt_hal.h"

/* Encode `s` with the link's next sequence number and write it to `uart`. */
void kt_imu_link_send(kt_imu_link *link, const kt_imu_sample *s, const kt_uart_hal *uart);
#endif
