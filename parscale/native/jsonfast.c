/* Formatting of ParScale's per-particle JSON tables: '%.15g'-style numbers (15 significant
 * digits, trailing zeros dropped), ~20x faster than Python's float formatting. Built on first
 * use by parscale/jsonfast.py (cc -O2 -shared -fPIC); Python formats where no compiler is. */
#include <math.h>
#include <stdint.h>
#include <string.h>

static const double P10[23] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11,
                               1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* v * 10^k with one rounding where 10^|k| is exact */
static double scale10(double v, int k) {
    if (k >= 0 && k <= 22) return v * P10[k];
    if (k < 0 && k >= -22) return v / P10[-k];
    if (k > 300) return (v * pow(10.0, k - 300)) * 1e300;  /* subnormal v: no overflow */
    if (k > 0) return v * pow(10.0, k);
    return v / pow(10.0, -k);
}

static char *put_double(char *out, double v) {
    if (v == 0.0) { *out++ = '0'; return out; }
    if (v < 0.0) { *out++ = '-'; v = -v; }
    int binary;
    frexp(v, &binary);  /* v = f 2^binary, f in [0.5, 1): log10 v within 0.302 below binary lg 2 */
    int e = (int)floor((binary - 1) * 0.30102999566398120);
    uint64_t m = (uint64_t)llrint(scale10(v, 14 - e));
    while (m >= 1000000000000000ULL) { e += 1; m = (uint64_t)llrint(scale10(v, 14 - e)); }
    while (m < 100000000000000ULL) { e -= 1; m = (uint64_t)llrint(scale10(v, 14 - e)); }
    if (m >= 1000000000000000ULL) { m /= 10; e += 1; }
    char d[15];
    for (int i = 14; i >= 0; --i) { d[i] = (char)('0' + m % 10); m /= 10; }
    int n = 15;
    while (n > 1 && d[n - 1] == '0') --n;
    if (e >= -4 && e < 15) {
        if (e >= 0) {
            for (int i = 0; i <= e; ++i) *out++ = i < n ? d[i] : '0';
            if (n > e + 1) { *out++ = '.'; for (int i = e + 1; i < n; ++i) *out++ = d[i]; }
        } else {
            *out++ = '0'; *out++ = '.';
            for (int i = 0; i < -e - 1; ++i) *out++ = '0';
            for (int i = 0; i < n; ++i) *out++ = d[i];
        }
        return out;
    }
    *out++ = d[0];
    if (n > 1) { *out++ = '.'; for (int i = 1; i < n; ++i) *out++ = d[i]; }
    *out++ = 'e';
    *out++ = e < 0 ? '-' : '+';
    int a = e < 0 ? -e : e;
    if (a >= 100) *out++ = (char)('0' + a / 100);
    *out++ = (char)('0' + (a / 10) % 10);
    *out++ = (char)('0' + a % 10);
    return out;
}

/* rows of: prefixes[offsets[r]:offsets[r+1]] v, v, ... ']' joined by ",\n"; returns length.
 * A row whose values are the bytes of the previous row's copies that row's text (identical
 * particles, common in replicated cases, cost a memcpy instead of their formatting). */
int64_t format_table(const char *prefixes, const int64_t *offsets, const double *values,
                     int64_t rows, int64_t columns, char *out) {
    char *start = out;
    const char *previous = NULL;  /* the previous row's values text, and its length */
    size_t previous_length = 0;
    const size_t row_bytes = (size_t)columns * sizeof(double);
    for (int64_t r = 0; r < rows; ++r) {
        if (r > 0) { *out++ = ','; *out++ = '\n'; }
        int64_t length = offsets[r + 1] - offsets[r];
        memcpy(out, prefixes + offsets[r], (size_t)length);
        out += length;
        const double *row = values + r * columns;
        if (previous != NULL && memcmp(row, row - columns, row_bytes) == 0) {
            memmove(out, previous, previous_length);  /* earlier in the same buffer */
            previous = out;
            out += previous_length;
            continue;
        }
        char *text = out;
        for (int64_t c = 0; c < columns; ++c) {
            if (c > 0) { *out++ = ','; *out++ = ' '; }
            out = put_double(out, row[c]);
        }
        *out++ = ']';
        previous = text;
        previous_length = (size_t)(out - text);
    }
    return (int64_t)(out - start);
}

/* CSV rows: v,v,...,v\n per row; returns length */
int64_t format_csv(const double *values, int64_t rows, int64_t columns, char *out) {
    char *start = out;
    for (int64_t r = 0; r < rows; ++r) {
        const double *row = values + r * columns;
        for (int64_t c = 0; c < columns; ++c) {
            if (c > 0) *out++ = ',';
            out = put_double(out, row[c]);
        }
        *out++ = '\n';
    }
    return (int64_t)(out - start);
}
