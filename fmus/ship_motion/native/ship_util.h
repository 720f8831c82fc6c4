/*
 * ship_util.h -- small helpers of the native ShipMotion core (C99, libc + libm):
 * error record, string builder, and Python-compatible number/string formatting and
 * parsing, so that the core's messages are the Python core's texts.
 *
 * Locale: printf/strtod use the C library's current locale for the decimal point; the
 * helpers here always produce and accept '.', whatever locale the host has set.
 */
#ifndef SHIP_UTIL_H
#define SHIP_UTIL_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SHIP_ERR_LEN 8192

/* An error of the core: the Python exception type and its text (str(exc)). */
typedef struct {
    char type[48];          /* e.g. "ParameterError", "DataFileError", "RecordEndError" */
    char msg[SHIP_ERR_LEN]; /* str(exc) */
} ShipError;

/* set type and printf-style message; returns -1 (for `return ship_fail(...)`) */
int ship_fail(ShipError *err, const char *type, const char *fmt, ...);
/* true for the types that derive from dualcrane.errors.DualCraneError */
int ship_error_is_dualcrane(const ShipError *err);

/* growable string (heap); s is always NUL-terminated after sb_init */
typedef struct {
    char *s;
    size_t len, cap;
} StrBuf;
void sb_init(StrBuf *b);
void sb_free(StrBuf *b);
void sb_putc(StrBuf *b, char c);
void sb_putn(StrBuf *b, const char *s, size_t n);
void sb_puts(StrBuf *b, const char *s);
void sb_printf(StrBuf *b, const char *fmt, ...); /* no %f/%g/%e here: use sb_num */
/* a double in printf format spec (e.g. ".6g", ".6f", ".4g"), '.' as decimal point,
 * "nan"/"inf"/"-inf" as Python prints them */
void sb_num(StrBuf *b, const char *spec, double x);
/* Python repr(float) / repr(str) */
void sb_repr(StrBuf *b, double x);
void sb_repr_str(StrBuf *b, const char *s);
void sb_repr_strn(StrBuf *b, const char *s, size_t n);

/* Python repr(float) into out (>= 32 bytes) */
char *py_repr_double(double x, char *out);
/* Python format(x, spec) for spec = ".<p>g" / ".<p>f" / ".<p>e" into out (>= 64 bytes;
 * .6f of a huge number needs more: cap) */
char *py_format_double(double x, const char *spec, char *out, size_t cap);

/* Python float(s) for s of length n (already stripped or not): 0 and *out on success,
 * -1 if Python would raise ValueError. Accepts what CPython's float() accepts for ASCII
 * text: surrounding whitespace, sign, digits with single underscores between digits,
 * decimal point, exponent, inf/infinity/nan (any case). */
int py_parse_float(const char *s, size_t n, double *out);
/* locale-independent strtod of a plain ASCII decimal (no checks) */
double ship_strtod(const char *s);

/* Python str.strip() on UTF-8 text: [*b, *e) is trimmed of Unicode whitespace */
void py_strip(const char **b, const char **e);
/* length in bytes of a Unicode line break at s (0 if none), as str.splitlines() sees
 * them: \n, \r\n, \r, \v, \f, \x1c, \x1d, \x1e, U+0085, U+2028, U+2029 */
size_t py_line_break(const char *s, const char *end);
/* is the UTF-8 sequence at s (before end) a Unicode whitespace character (str.isspace)?
 * returns its length or 0 */
size_t py_space_len(const char *s, const char *end);

#ifdef __cplusplus
}
#endif

#endif
