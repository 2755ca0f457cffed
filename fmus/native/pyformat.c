/* See pyformat.h. */
#include "pyformat.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void py_repr_double(double v, char *out, size_t size)
{
    char buf[48], digits[24], *p, *e;
    int precision, exponent, n, i, k = 0;
    char text[64];
    if (isnan(v)) { snprintf(out, size, "nan"); return; }
    if (isinf(v)) { snprintf(out, size, v < 0 ? "-inf" : "inf"); return; }
    for (precision = 1; precision <= 17; precision++) {
        snprintf(buf, sizeof buf, "%.*e", precision - 1, v);
        if (strtod(buf, NULL) == v) break;
    }
    /* buf: [-]d[.ddd]e(+|-)xx */
    p = buf;
    if (*p == '-') text[k++] = *p++;
    e = strchr(p, 'e');
    exponent = atoi(e + 1);
    n = 0;
    for (; p < e; p++)
        if (*p != '.') digits[n++] = *p;
    while (n > 1 && digits[n - 1] == '0') n--;       /* no trailing zeros */
    digits[n] = '\0';
    if (exponent >= -4 && exponent < 16) {
        if (exponent >= 0) {
            for (i = 0; i <= exponent; i++) text[k++] = i < n ? digits[i] : '0';
            text[k++] = '.';
            if (n > exponent + 1)
                for (i = exponent + 1; i < n; i++) text[k++] = digits[i];
            else
                text[k++] = '0';
        } else {
            text[k++] = '0';
            text[k++] = '.';
            for (i = 0; i < -exponent - 1; i++) text[k++] = '0';
            for (i = 0; i < n; i++) text[k++] = digits[i];
        }
        text[k] = '\0';
    } else {
        text[k++] = digits[0];
        if (n > 1) {
            text[k++] = '.';
            for (i = 1; i < n; i++) text[k++] = digits[i];
        }
        snprintf(text + k, sizeof text - (size_t)k, "e%c%02d", exponent < 0 ? '-' : '+',
                 exponent < 0 ? -exponent : exponent);
    }
    snprintf(out, size, "%s", text);
}

void py_repr_string(const char *s, char *out, size_t size)
{
    char quote = (strchr(s, '\'') && !strchr(s, '"')) ? '"' : '\'';
    size_t k = 0;
    const unsigned char *c;
    if (size < 3) { if (size) out[0] = '\0'; return; }
    out[k++] = quote;
    for (c = (const unsigned char *)s; *c && k + 6 < size; c++) {
        if (*c == '\\' || *c == (unsigned char)quote) {
            out[k++] = '\\';
            out[k++] = (char)*c;
        } else if (*c == '\n') { out[k++] = '\\'; out[k++] = 'n'; }
        else if (*c == '\r') { out[k++] = '\\'; out[k++] = 'r'; }
        else if (*c == '\t') { out[k++] = '\\'; out[k++] = 't'; }
        else if (*c < 0x20 || *c == 0x7f) {
            k += (size_t)snprintf(out + k, size - k, "\\x%02x", *c);
        } else
            out[k++] = (char)*c;
    }
    out[k++] = quote;
    out[k] = '\0';
}
