/* Python's repr() of floats, ints and strings in C, so that a native FMU states a
 * refused value exactly as its pythonfmu twin does (f"{name}={value!r} ..."). */
#ifndef PYFORMAT_H
#define PYFORMAT_H
#include <stddef.h>

/* repr(float(v)): the shortest digits that read back as v, fixed notation for
 * decimal exponents -4 .. 15, else scientific ("1e-05", "1.5e+16"). */
void py_repr_double(double v, char *out, size_t size);
/* repr(str): single quotes unless the text has ' and no ", with Python's escapes. */
void py_repr_string(const char *s, char *out, size_t size);
#endif
