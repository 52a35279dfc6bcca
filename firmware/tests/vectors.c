#define _POSIX_C_SOURCE 200809L
#include "vectors.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static char *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    char *buf;
    long n;
    if (!f) {
        return NULL;
    }
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fseek(f, 0, SEEK_SET);
    buf = malloc((size_t)n + 1);
    if (buf && fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    fclose(f);
    if (buf) {
        buf[n] = '\0';
        if (len) {
            *len = (size_t)n;
        }
    }
    return buf;
}

static int cmp_names(const void *a, const void *b) { return strcmp(a, b); }

int kt_vec_list(const char *dir, char names[][64], int max)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    int n = 0;
    if (!d) {
        return 0;
    }
    while ((e = readdir(d)) != NULL && n < max) {
        size_t l = strlen(e->d_name);
        if (l > 4 && l < 64 && strcmp(e->d_name + l - 4, ".hex") == 0) {
            memcpy(names[n], e->d_name, l - 4);
            names[n][l - 4] = '\0';
            n++;
        }
    }
    closedir(d);
    qsort(names, (size_t)n, 64, cmp_names);
    return n;
}

/* Position just after `"key":` at or after p, or NULL. */
static const char *after_key(const char *p, const char *key)
{
    char pat[64];
    snprintf(pat, sizeof pat, "\"%s\":", key);
    p = strstr(p, pat);
    return p ? p + strlen(pat) : NULL;
}

int kt_vec_load(const char *dir, const char *name, const char *tick_key, kt_vector *v)
{
    char path[512];
    char *hex, *json;
    const char *p;
    size_t i, len;

    memset(v, 0, sizeof *v);
    snprintf(v->name, sizeof v->name, "%s", name);
    snprintf(path, sizeof path, "%s/%s.hex", dir, name);
    hex = slurp(path, &len);
    if (!hex) {
        fprintf(stderr, "cannot read %s\n", path);
        return -1;
    }
    for (i = 0; i < len;) {
        if (hex[i] == '#') {
            while (i < len && hex[i] != '\n') {
                i++;
            }
        } else if (hex[i] == ' ' || hex[i] == '\n' || hex[i] == '\r') {
            i++;
        } else {
            unsigned b;
            if (sscanf(hex + i, "%2x", &b) != 1 || v->n_bytes >= KT_VEC_MAX_BYTES) {
                free(hex);
                return -1;
            }
            v->bytes[v->n_bytes++] = (unsigned char)b;
            i += 2;
        }
    }
    free(hex);

    snprintf(path, sizeof path, "%s/%s.expected.json", dir, name);
    json = slurp(path, NULL);
    if (!json) {
        fprintf(stderr, "cannot read %s\n", path);
        return -1;
    }
    p = json;
    while ((p = after_key(p, "byte_offset")) != NULL && v->n_frames < KT_VEC_MAX_FRAMES) {
        kt_vec_frame *f = &v->frames[v->n_frames++];
        const char *q, *end;
        char *next;
        f->byte_offset = strtol(p, NULL, 10);
        /* A frame's keys end at the next frame's byte_offset (or the stats block). */
        end = strstr(p, "\"byte_offset\":");
        if (!end) {
            end = strstr(p, "\"stats\":");
        }
        q = after_key(p, tick_key);
        if (q && (!end || q < end)) {
            f->tick = strtol(q, NULL, 10);
        }
        q = after_key(p, "seq");
        if (q && (!end || q < end)) {
            f->seq = strtol(q, NULL, 10);
        }
        q = after_key(p, "sensor_id");
        if (q && (!end || q < end)) {
            f->sensor_id = strtol(q, NULL, 10);
        }
        q = after_key(p, "data");
        if (q && (!end || q < end)) {
            q = strchr(q, '[') + 1;
            while (f->n_data < KT_VEC_MAX_WORDS) {
                long x = strtol(q, &next, 10);
                if (next == q) {
                    break;
                }
                f->data[f->n_data++] = x;
                q = next;
                while (*q == ',' || *q == ' ' || *q == '\n') {
                    q++;
                }
                if (*q == ']') {
                    break;
                }
            }
        }
    }
    p = after_key(json, "bytes_skipped");
    v->bytes_skipped = p ? strtol(p, NULL, 10) : -1;
    free(json);
    return 0;
}
