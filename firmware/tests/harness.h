/* A minimal test harness: CHECK records a failure with file:line and continues, each
 * TEST function runs once from main, and the exit status is the number of failed checks. */
#ifndef KT_HARNESS_H
#define KT_HARNESS_H

#include <stdio.h>

extern int kt_checks_failed;
extern int kt_checks_run;

#define CHECK(cond) do { \
    kt_checks_run++; \
    if (!(cond)) { kt_checks_failed++; \
        fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); } \
} while (0)

#define CHECK_EQ(a, b) do { \
    long long kt_a_ = (long long)(a), kt_b_ = (long long)(b); \
    kt_checks_run++; \
    if (kt_a_ != kt_b_) { kt_checks_failed++; \
        fprintf(stderr, "%s:%d: CHECK_EQ failed: %s = %lld, %s = %lld\n", __FILE__, __LINE__, \
                #a, kt_a_, #b, kt_b_); } \
} while (0)

typedef void (*kt_test_fn)(void);
int kt_run_tests(const char *suite, const kt_test_fn *tests, const char *const *names, int n);

#define KT_TESTS(suite, ...) \
    int main(int argc, char **argv) { \
        static const kt_test_fn fns_[] = {__VA_ARGS__}; \
        static const char *const names_[] = {#__VA_ARGS__}; \
        kt_test_args(argc, argv); \
        return kt_run_tests(suite, fns_, names_, (int)(sizeof fns_ / sizeof fns_[0])); \
    }

/* The golden-vector directory, from argv[1] (default ../tests/vectors). */
extern const char *kt_vectors_dir;
void kt_test_args(int argc, char **argv);

#endif
