#include "harness.h"

#include <string.h>

int kt_checks_failed;
int kt_checks_run;
const char *kt_vectors_dir = "../tests/vectors";

void kt_test_args(int argc, char **argv)
{
    if (argc > 1) {
        kt_vectors_dir = argv[1];
    }
}

int kt_run_tests(const char *suite, const kt_test_fn *tests, const char *const *names, int n)
{
    int i, failed_tests = 0;
    (void)names;
    for (i = 0; i < n; i++) {
        int before = kt_checks_failed;
        tests[i]();
        if (kt_checks_failed != before) {
            failed_tests++;
            fprintf(stderr, "%s: test %d failed\n", suite, i + 1);
        }
    }
    printf("%s: %d tests, %d checks, %d failed checks\n", suite, n, kt_checks_run,
           kt_checks_failed);
    return kt_checks_failed ? 1 : 0;
}
