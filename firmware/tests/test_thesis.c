/* Host tests of the thesis sampler and packet (Appendix C.1), and the golden-vector
 * cross-check against tests/vectors/thesis (the vectors the Rust decoder is tested on). */
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "kt_thesis.h"
#include "mock_hal.h"
#include "vectors.h"

static mock_adc adc;
static mock_uart uart;
static kt_tick tick;
static kt_thesis_sampler s;

static void setup(void)
{
    memset(&adc, 0, sizeof adc);
    memset(&uart, 0, sizeof uart);
    kt_tick_reset(&tick);
    adc.tick = &tick;
}

/* Poll until the ADC script is exhausted (plus a few idle passes). */
static void run_all(void)
{
    kt_adc_hal a = mock_adc_hal(&adc);
    kt_uart_hal u = mock_uart_hal(&uart);
    int guard = 0;
    kt_thesis_init(&s, &a);
    while (adc.conversions < 4 * adc.n_packets && guard++ < 100000) {
        kt_thesis_poll(&s, &a, &tick, &u, NULL);
    }
    kt_thesis_poll(&s, &a, &tick, &u, NULL);
}

static void packet_layout_is_table_5_1(void)
{
    static const uint16_t f[9] = {0, 1, 2, 3, 4, 5, 6, 7, 0x1FFF};
    static const uint8_t want[22] = {0x12, 0x34, 0, 0, 0, 1, 0, 2, 0, 3, 0, 4, 0, 5, 0, 6,
                                     0, 7, 0x1F, 0xFF, 0xFF, 0xFF};
    uint8_t out[22];
    kt_thesis_packet(out, 0x1234, f);
    CHECK(memcmp(out, want, 22) == 0);
}

static void multiplexer_order_and_direct_input(void)
{
    int i;
    setup();
    adc.n_packets = 2;
    for (i = 0; i < 9; i++) {
        adc.level[0][i] = (uint16_t)(100 + i);
        adc.level[1][i] = (uint16_t)(200 + i);
    }
    /* The direct input changes at every conversion; the packet keeps the 4th. */
    adc.direct_extra[0] = 10;
    adc.direct_extra[1] = 20;
    adc.direct_extra[2] = 30;
    adc.direct_extra[3] = 40;
    run_all();
    CHECK_EQ(uart.n, 44);
    CHECK_EQ(s.packets_sent, 2);
    CHECK_EQ(s.conversions, 8);
    for (i = 0; i < 8; i++) {
        CHECK_EQ((uart.buf[2 + 2 * i] << 8) | uart.buf[3 + 2 * i], 100 + i);
        CHECK_EQ((uart.buf[24 + 2 * i] << 8) | uart.buf[25 + 2 * i], 200 + i);
    }
    CHECK_EQ((uart.buf[18] << 8) | uart.buf[19], 108 + 40);
    CHECK_EQ((uart.buf[40] << 8) | uart.buf[41], 208 + 40);
    /* init selects input 0 of both, then each conversion advances both once. */
    CHECK_EQ(adc.mux_calls, 2 + 2 * 8);
    CHECK_EQ(adc.sel[0], 0);
    CHECK_EQ(adc.sel[1], 0);
}

static void sends_only_when_all_nine_are_filled(void)
{
    kt_adc_hal a;
    kt_uart_hal u;
    int c;
    setup();
    adc.n_packets = 1;
    a = mock_adc_hal(&adc);
    u = mock_uart_hal(&uart);
    kt_thesis_init(&s, &a);
    for (c = 0; c < 3; c++) {
        CHECK_EQ(kt_thesis_poll(&s, &a, &tick, &u, NULL), 0);
    }
    CHECK_EQ(uart.n, 0);
    CHECK_EQ(s.sample[3], KT_THESIS_EMPTY);
    CHECK_EQ(s.sample[7], KT_THESIS_EMPTY);
    CHECK_EQ(kt_thesis_poll(&s, &a, &tick, &u, NULL), 1);
    CHECK_EQ(uart.n, 22);
    CHECK_EQ(uart.writes, 1);
    /* slots emptied after the send, no second packet without new conversions */
    CHECK_EQ(s.sample[0], KT_THESIS_EMPTY);
    CHECK_EQ(kt_thesis_poll(&s, &a, &tick, &u, NULL), 0);
}

static void fields_masked_to_13_bits_and_tick_read_at_send(void)
{
    int i;
    setup();
    adc.n_packets = 1;
    for (i = 0; i < 9; i++) {
        adc.level[0][i] = 0x1ABC;
    }
    adc.high_bits = 0xE000;
    adc.tick_at_send[0] = 0xBEEF;
    run_all();
    CHECK_EQ(uart.n, 22);
    CHECK_EQ(uart.buf[0], 0xBE);
    CHECK_EQ(uart.buf[1], 0xEF);
    for (i = 0; i < 9; i++) {
        CHECK_EQ(uart.buf[2 + 2 * i], 0x1A);
        CHECK_EQ(uart.buf[3 + 2 * i], 0xBC);
    }
    CHECK_EQ(uart.buf[20], 0xFF);
    CHECK_EQ(uart.buf[21], 0xFF);
}

static void tick_wraps_at_16_bits(void)
{
    kt_tick t;
    long i;
    kt_tick_reset(&t);
    for (i = 0; i < 65535; i++) {
        kt_tick_isr(&t);
    }
    CHECK_EQ(kt_tick_now(&t), 0xFFFF);
    kt_tick_isr(&t);
    CHECK_EQ(kt_tick_now(&t), 0);
}

/* Every frame a correct decoder must find in a vector is what this firmware sends for that
 * tick and those samples, byte for byte, at the frame's offset; streams without edits
 * (nothing skipped) are the firmware's output in full. */
static void golden_vectors_thesis(void)
{
    static kt_vector v;
    static char names[64][64];
    char dir[512];
    int n, i, k, j, checked = 0;
    snprintf(dir, sizeof dir, "%s/thesis", kt_vectors_dir);
    n = kt_vec_list(dir, names, 64);
    CHECK(n >= 10);
    for (i = 0; i < n; i++) {
        CHECK_EQ(kt_vec_load(dir, names[i], "tick", &v), 0);
        CHECK(v.n_frames > 0);
        setup();
        adc.n_packets = v.n_frames;
        for (k = 0; k < v.n_frames; k++) {
            CHECK_EQ(v.frames[k].n_data, 9);
            for (j = 0; j < 9; j++) {
                adc.level[k][j] = (uint16_t)v.frames[k].data[j];
            }
            adc.tick_at_send[k] = (uint16_t)v.frames[k].tick;
        }
        run_all();
        CHECK_EQ(uart.n, 22 * (size_t)v.n_frames);
        for (k = 0; k < v.n_frames; k++) {
            long off = v.frames[k].byte_offset;
            int same = off >= 0 && (size_t)off + 22 <= v.n_bytes &&
                       memcmp(uart.buf + 22 * k, v.bytes + off, 22) == 0;
            if (!same) {
                fprintf(stderr, "vector %s frame %d differs\n", v.name, k);
            }
            CHECK(same);
        }
        if (v.bytes_skipped == 0) {
            CHECK_EQ(uart.n, v.n_bytes);
            CHECK(memcmp(uart.buf, v.bytes, v.n_bytes) == 0);
        }
        checked++;
    }
    printf("thesis golden vectors: %d checked\n", checked);
}

KT_TESTS("thesis", packet_layout_is_table_5_1, multiplexer_order_and_direct_input,
         sends_only_when_all_nine_are_filled, fields_masked_to_13_bits_and_tick_read_at_send,
         tick_wraps_at_16_bits, golden_vectors_thesis)
