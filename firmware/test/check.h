/* A tiny test harness: CHECK records a failure and goes on; each test binary prints
 * "N passed, N failed" and exits non-zero on any failure (ctest runs one binary per suite). */
#ifndef GB_CHECK_H
#define GB_CHECK_H

#include <stdio.h>
#include <string.h>

static int check_passed, check_failed;

#define CHECK(cond) do { \
        if (cond) { check_passed++; } \
        else { check_failed++; fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); } \
    } while (0)

#define CHECK_EQ(a, b) do { \
        long long check_a_ = (long long)(a), check_b_ = (long long)(b); \
        if (check_a_ == check_b_) { check_passed++; } \
        else { check_failed++; fprintf(stderr, "%s:%d: CHECK_EQ failed: %s = %lld, %s = %lld\n", \
                                       __FILE__, __LINE__, #a, check_a_, #b, check_b_); } \
    } while (0)

#define CHECK_MEM(a, b, n, what) do { \
        if (memcmp((a), (b), (n)) == 0) { check_passed++; } \
        else { check_failed++; fprintf(stderr, "%s:%d: bytes differ: %s\n", __FILE__, __LINE__, (what)); } \
    } while (0)

static int check_report(const char *suite)
{
    printf("%s: %d passed, %d failed\n", suite, check_passed, check_failed);
    return check_failed ? 1 : 0;
}

#endif
