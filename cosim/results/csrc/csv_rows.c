/* CSV rows from the shortest round-trip texts of a block's cells (cosim/results/csv_format.py).
 *
 * The texts come from Arrow's float-to-string cast (the shortest digits, double-conversion's
 * ToShortest), column after column; Python's repr lays the same digits out differently in
 * three cases, which this pass rewrites while it joins the cells into rows:
 *
 *   - an integral value in fixed notation gets ".0" ("3" -> "3.0", "-0" -> "-0.0");
 *   - a decimal exponent X of -5 or -6 is written in scientific notation by Python
 *     ("0.0000123" -> "1.23e-05", "0.000001" -> "1e-06");
 *   - an exponent has at least two digits ("1e-7" -> "1e-07").
 *
 * Text already in Python's layout (repr's own, which the caller puts in for the values
 * Arrow writes in scientific notation and Python does not) is left as it is: none of the
 * three applies to it. "nan", "inf" and "-inf" are left as they are.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#if defined(_WIN32)
#define COSIM_EXPORT __declspec(dllexport)
#else
#define COSIM_EXPORT __attribute__((visibility("default")))
#endif

/* Append the cell `s` (n bytes) in Python's layout at `out`; return the bytes written. */
static size_t cell(const char *s, size_t n, char *out)
{
    size_t sign = (n > 0 && s[0] == '-') ? 1 : 0;
    const char *e = memchr(s, 'e', n);
    if (e != NULL) {
        size_t head = (size_t)(e - s) + 2; /* through the exponent's sign */
        memcpy(out, s, head);
        size_t digits = n - head;
        if (digits == 1) {
            out[head] = '0';
            out[head + 1] = s[head];
            return head + 2;
        }
        memcpy(out + head, s + head, digits);
        return n;
    }
    const char *dot = memchr(s, '.', n);
    if (dot == NULL) {
        if (n > sign && s[sign] >= '0' && s[sign] <= '9') { /* an integral value: not nan, inf */
            memcpy(out, s, n);
            out[n] = '.';
            out[n + 1] = '0';
            return n + 2;
        }
        memcpy(out, s, n);
        return n;
    }
    /* fixed notation: "0." followed by z zeros, then the digits; X = -(z + 1) */
    if (n > sign + 2 && s[sign] == '0' && s[sign + 1] == '.') {
        size_t z = 0;
        while (sign + 2 + z < n && s[sign + 2 + z] == '0') {
            ++z;
        }
        if ((z == 4 || z == 5) && sign + 2 + z < n) {
            const char *digits = s + sign + 2 + z;
            size_t count = n - (sign + 2 + z);
            size_t k = 0;
            if (sign) {
                out[k++] = '-';
            }
            out[k++] = digits[0];
            if (count > 1) {
                out[k++] = '.';
                memcpy(out + k, digits + 1, count - 1);
                k += count - 1;
            }
            memcpy(out + k, z == 4 ? "e-05" : "e-06", 4);
            return k + 4;
        }
    }
    memcpy(out, s, n);
    return n;
}

/* Rows of a block from its cells' texts, column-major (cell (i, j) is text j n_rows + i,
 * bytes data[offsets[c] .. offsets[c + 1])): "," between cells, "\n" after each row, into
 * out (at least offsets[n] - offsets[0] + 3 n_rows n_cols bytes); return the bytes written. */
COSIM_EXPORT int64_t cosim_csv_rows(const int32_t *offsets, const char *data, int64_t n_rows, int64_t n_cols,
                                    char *out)
{
    char *p = out;
    for (int64_t i = 0; i < n_rows; ++i) {
        for (int64_t j = 0; j < n_cols; ++j) {
            int64_t c = j * n_rows + i;
            p += cell(data + offsets[c], (size_t)(offsets[c + 1] - offsets[c]), p);
            *p++ = j + 1 < n_cols ? ',' : '\n';
        }
    }
    return (int64_t)(p - out);
}
