/* Host tool: run the firmware core on samples read from stdin and write the bytes it would
 * send to stdout. Used by tests/test_firmware_host.py to decode firmware output with the Rust
 * decoders.
 *
 *   stream thesis   lines "tick f0 .. f8": each packet's tick and nine field levels; the
 *                   sampler converts them through the mocked multiplexers and ADC (C.1)
 *   stream imu      lines "time_us sensor_id ax ay az gx gy gz temp": framed IMU format,
 *                   one link, sequence from 0 */
#include <stdio.h>
#include <string.h>

#include "kt_imu_frame.h"
#include "kt_thesis.h"

static uint16_t level[9];
static uint16_t next_tick;
static int conv, have;
static kt_tick tick;
static unsigned sel[2];

static int adc_ready(void *ctx)
{
    (void)ctx;
    if (conv == 0 && !have) {
        long t, f[9];
        int i;
        if (scanf("%ld %ld %ld %ld %ld %ld %ld %ld %ld %ld", &t, &f[0], &f[1], &f[2], &f[3], &f[4],
                  &f[5], &f[6], &f[7], &f[8]) != 10) {
            return 0;
        }
        next_tick = (uint16_t)t;
        for (i = 0; i < 9; i++) {
            level[i] = (uint16_t)f[i];
        }
        have = 1;
    }
    return have;
}

static void adc_read(void *ctx, uint16_t out[3])
{
    (void)ctx;
    out[0] = level[sel[0]];
    out[1] = level[4 + sel[1]];
    out[2] = level[8];
    if (++conv == 4) {
        conv = 0;
        have = 0;
        tick.count = next_tick;
    }
}

static void mux(void *ctx, unsigned m, unsigned in)
{
    (void)ctx;
    sel[m & 1u] = in & 3u;
}

static void out_write(void *ctx, const uint8_t *buf, size_t n)
{
    (void)ctx;
    fwrite(buf, 1, n, stdout);
}

int main(int argc, char **argv)
{
    kt_uart_hal uart = {NULL, out_write};
    if (argc == 2 && strcmp(argv[1], "thesis") == 0) {
        kt_adc_hal adc = {NULL, adc_ready, adc_read, mux};
        kt_thesis_sampler s;
        kt_thesis_init(&s, &adc);
        while (adc_ready(NULL)) {
            kt_thesis_poll(&s, &adc, &tick, &uart, NULL);
        }
        return 0;
    }
    if (argc == 2 && strcmp(argv[1], "imu") == 0) {
        kt_imu_link link = {0, 0};
        long v[9];
        while (scanf("%ld %ld %ld %ld %ld %ld %ld %ld %ld", &v[0], &v[1], &v[2], &v[3], &v[4],
                     &v[5], &v[6], &v[7], &v[8]) == 9) {
            kt_imu_sample s;
            int k;
            s.time_us = (uint32_t)v[0];
            s.sensor_id = (uint8_t)v[1];
            for (k = 0; k < 3; k++) {
                s.acc[k] = (int16_t)v[2 + k];
                s.gyr[k] = (int16_t)v[5 + k];
            }
            s.temp = (int16_t)v[8];
            kt_imu_link_send(&link, &s, &uart);
        }
        return 0;
    }
    fprintf(stderr, "usage: stream thesis|imu < samples.txt\n");
    return 2;
}
