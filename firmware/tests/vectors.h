/* Reading the golden vectors shared with the Rust decoder (tests/vectors/<format>/):
 * `<name>.hex` (hex bytes, '#' comment lines) and `<name>.expected.json` (frames and stats).
 * The JSON is read by scanning for keys in document order: enough for these files, which
 * are written by tests/vectors/<format>/make_vectors.py with a fixed layout. */
#ifndef KT_VECTORS_H
#define KT_VECTORS_H

#include <stddef.h>

#define KT_VEC_MAX_BYTES 16384
#define KT_VEC_MAX_FRAMES 256
#define KT_VEC_MAX_WORDS 16

typedef struct kt_vec_frame {
    long byte_offset;
    long tick;          /* thesis: "tick"; imu: "time_us" */
    long seq;           /* imu only */
    long sensor_id;     /* imu only */
    long data[KT_VEC_MAX_WORDS];
    int n_data;
} kt_vec_frame;

typedef struct kt_vector {
    char name[64];
    unsigned char bytes[KT_VEC_MAX_BYTES];
    size_t n_bytes;
    kt_vec_frame frames[KT_VEC_MAX_FRAMES];
    int n_frames;
    long bytes_skipped;
} kt_vector;

/* Names of the vectors in `dir` (sorted); returns the count (at most `max`). */
int kt_vec_list(const char *dir, char names[][64], int max);
/* Load `dir/name.hex` and `dir/name.expected.json`; `tick_key` is the JSON key of the time
 * field. Returns 0 on success. */
int kt_vec_load(const char *dir, const char *name, const char *tick_key, kt_vector *v);

#endif
