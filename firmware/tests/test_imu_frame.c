/* Host tests of the framed IMU encoder and CRC, and the golden-vector cross-check against
 * tests/vectors/imu (the vectors the Rust decoder is tested on). */
#include <string.h>

#include "harness.h"
#include "kt_crc16.h"
#include "kt_imu_frame.h"
#include "mock_hal.h"
#include "vectors.h"

static void crc_check_value(void)
{
    CHECK_EQ(kt_crc16((const uint8_t *)"123456789", 9), 0x29B1);
    /* incremental = one shot */
    CHECK_EQ(kt_crc16_update(kt_crc16((const uint8_t *)"1234", 4), (const uint8_t *)"56789", 5),
             0x29B1);
}

static void frame_layout(void)
{
    kt_imu_sample s = {0x0A0B0C0Du, 7, {1, -1, 0x1234}, {-32768, 32767, 0}, -2};
    uint8_t f[KT_IMU_FRAME_LEN];
    static const uint8_t head[12] = {0xA5, 0x5A, 23, 1, 0x01, 0x02, 0x0A, 0x0B, 0x0C, 0x0D, 7, 1};
    CHECK_EQ(kt_imu_frame_encode(f, 0x0102, &s), 28);
    CHECK(memcmp(f, head, 12) == 0);
    CHECK_EQ(f[12], 0x00);
    CHECK_EQ(f[13], 0x01);
    CHECK_EQ(f[14], 0xFF);
    CHECK_EQ(f[15], 0xFF);
    CHECK_EQ(f[18], 0x80);
    CHECK_EQ(f[19], 0x00);
    CHECK_EQ(f[24], 0xFF);
    CHECK_EQ(f[25], 0xFE);
    CHECK_EQ((f[26] << 8) | f[27], kt_crc16(f + 2, 24));
}

static void link_counts_sequence_and_wraps(void)
{
    static mock_uart u;
    kt_uart_hal h = mock_uart_hal(&u);
    kt_imu_link link = {65534u, 0};
    kt_imu_sample s;
    int i;
    memset(&s, 0, sizeof s);
    memset(&u, 0, sizeof u);
    for (i = 0; i < 3; i++) {
        kt_imu_link_send(&link, &s, &h);
    }
    CHECK_EQ(u.n, 3 * 28);
    CHECK_EQ((u.buf[4] << 8) | u.buf[5], 65534);
    CHECK_EQ((u.buf[32] << 8) | u.buf[33], 65535);
    CHECK_EQ((u.buf[60] << 8) | u.buf[61], 0);
    CHECK_EQ(link.frames_sent, 3);
}

/* Every frame a correct decoder must find in a vector is what this encoder sends for that
 * sample at the frame's offset; unedited streams are the encoder's output in full. */
static void golden_vectors_imu(void)
{
    static kt_vector v;
    static char names[64][64];
    char dir[512];
    int n, i, k, checked = 0;
    snprintf(dir, sizeof dir, "%s/imu", kt_vectors_dir);
    n = kt_vec_list(dir, names, 64);
    CHECK(n >= 15);
    for (i = 0; i < n; i++) {
        static uint8_t out[KT_VEC_MAX_FRAMES * KT_IMU_FRAME_LEN];
        size_t len = 0;
        CHECK_EQ(kt_vec_load(dir, names[i], "time_us", &v), 0);
        CHECK(v.n_frames > 0);
        for (k = 0; k < v.n_frames; k++) {
            const kt_vec_frame *f = &v.frames[k];
            kt_imu_sample s;
            int j, same;
            CHECK_EQ(f->n_data, 7);
            s.time_us = (uint32_t)f->tick;
            s.sensor_id = (uint8_t)f->sensor_id;
            for (j = 0; j < 3; j++) {
                s.acc[j] = (int16_t)f->data[j];
                s.gyr[j] = (int16_t)f->data[3 + j];
            }
            s.temp = (int16_t)f->data[6];
            kt_imu_frame_encode(out + len, (uint16_t)f->seq, &s);
            same = f->byte_offset >= 0 && (size_t)f->byte_offset + 28 <= v.n_bytes &&
                   memcmp(out + len, v.bytes + f->byte_offset, 28) == 0;
            if (!same) {
                fprintf(stderr, "vector %s frame %d differs\n", v.name, k);
            }
            CHECK(same);
            len += 28;
        }
        if (v.bytes_skipped == 0) {
            CHECK_EQ(len, v.n_bytes);
            CHECK(memcmp(out, v.bytes, len) == 0);
        }
        checked++;
    }
    printf("imu golden vectors: %d checked\n", checked);
}

KT_TESTS("imu_frame", crc_check_value, frame_layout, link_counts_sequence_and_wraps,
         golden_vectors_imu)
