/* ship_util.c -- see ship_util.h */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF /* no FMA contraction: the twins need plain IEEE operations */
#endif

#include "ship_util.h"

#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- errors ---------------------------------------------------------------------- */

int ship_fail(ShipError *err, const char *type, const char *fmt, ...) {
    va_list ap;
    if (!err) return -1;
    snprintf(err->type, sizeof err->type, "%s", type);
    va_start(ap, fmt);
    vsnprintf(err->msg, sizeof err->msg, fmt, ap);
    va_end(ap);
    return -1;
}

int ship_error_is_dualcrane(const ShipError *err) {
    static const char *const dc[] = {"ParameterError", "DataFileError", "SimulationError", "RecordEndError",
                                     "HexapodLimitError", "DualCraneError", NULL};
    int i;
    for (i = 0; dc[i]; i++)
        if (strcmp(err->type, dc[i]) == 0) return 1;
    return 0;
}

/* ---- string builder -------------------------------------------------------------- */

void sb_init(StrBuf *b) {
    b->cap = 256;
    b->len = 0;
    b->s = (char *)malloc(b->cap);
    if (b->s) b->s[0] = '\0';
    else b->cap = 0;
}

void sb_free(StrBuf *b) {
    free(b->s);
    b->s = NULL;
    b->len = b->cap = 0;
}

static int sb_reserve(StrBuf *b, size_t extra) {
    size_t need = b->len + extra + 1;
    char *p;
    if (need <= b->cap) return 0;
    if (b->cap == 0 && b->s == NULL) b->cap = 64;
    while (b->cap < need) b->cap *= 2;
    p = (char *)realloc(b->s, b->cap);
    if (!p) return -1;
    b->s = p;
    return 0;
}

void sb_putn(StrBuf *b, const char *s, size_t n) {
    if (sb_reserve(b, n)) return;
    memcpy(b->s + b->len, s, n);
    b->len += n;
    b->s[b->len] = '\0';
}

void sb_putc(StrBuf *b, char c) { sb_putn(b, &c, 1); }
void sb_puts(StrBuf *b, const char *s) { sb_putn(b, s, strlen(s)); }

void sb_printf(StrBuf *b, const char *fmt, ...) {
    va_list ap;
    int n;
    char small[512];
    va_start(ap, fmt);
    n = vsnprintf(small, sizeof small, fmt, ap);
    va_end(ap);
    if (n < 0) return;
    if ((size_t)n < sizeof small) {
        sb_putn(b, small, (size_t)n);
        return;
    }
    if (sb_reserve(b, (size_t)n)) return;
    va_start(ap, fmt);
    vsnprintf(b->s + b->len, (size_t)n + 1, fmt, ap);
    va_end(ap);
    b->len += (size_t)n;
}

void sb_num(StrBuf *b, const char *spec, double x) {
    char buf[400];
    sb_puts(b, py_format_double(x, spec, buf, sizeof buf));
}

void sb_repr(StrBuf *b, double x) {
    char buf[40];
    sb_puts(b, py_repr_double(x, buf));
}

/* ---- locale-independent number text ---------------------------------------------- */

static const char *locale_point(void) {
    const struct lconv *lc = localeconv();
    return (lc && lc->decimal_point && lc->decimal_point[0]) ? lc->decimal_point : ".";
}

/* replace the locale's decimal point by '.' and 3-digit exponents "e+005" by "e+05" */
static void normalize_number(char *s) {
    const char *dp = locale_point();
    char *p, *e;
    if (strcmp(dp, ".") != 0) {
        size_t n = strlen(dp);
        p = strstr(s, dp);
        if (p) {
            *p = '.';
            memmove(p + 1, p + n, strlen(p + n) + 1);
        }
    }
    e = strpbrk(s, "eE");
    if (e && (e[1] == '+' || e[1] == '-')) {
        p = e + 2;
        while (strlen(p) > 2 && p[0] == '0') memmove(p, p + 1, strlen(p));
    }
}

double ship_strtod(const char *s) {
    const char *dp = locale_point();
    if (strcmp(dp, ".") == 0 || !strchr(s, '.')) return strtod(s, NULL);
    {
        char buf[512];
        size_t n = strlen(s), k = strlen(dp);
        const char *q = strchr(s, '.');
        if (n + k >= sizeof buf) return strtod(s, NULL);
        memcpy(buf, s, (size_t)(q - s));
        memcpy(buf + (q - s), dp, k);
        strcpy(buf + (q - s) + k, q + 1);
        return strtod(buf, NULL);
    }
}

char *py_repr_double(double x, char *out) {
    char buf[48], digits[24];
    int p, nd = 0, exp10, decpt, neg;
    char *e, *q;
    if (isnan(x)) return strcpy(out, "nan");
    if (isinf(x)) return strcpy(out, x > 0 ? "inf" : "-inf");
    if (x == 0.0) return strcpy(out, signbit(x) ? "-0.0" : "0.0");
    for (p = 1; p <= 17; p++) {
        snprintf(buf, sizeof buf, "%.*e", p - 1, x);
        normalize_number(buf);
        if (ship_strtod(buf) == x) break;
    }
    neg = buf[0] == '-';
    e = strchr(buf, 'e');
    exp10 = atoi(e + 1);
    for (q = buf + neg; q < e; q++)
        if (*q >= '0' && *q <= '9') digits[nd++] = *q;
    while (nd > 1 && digits[nd - 1] == '0') nd--;
    digits[nd] = '\0';
    decpt = exp10 + 1;
    q = out;
    if (neg) *q++ = '-';
    if (decpt <= -4 || decpt > 16) {
        *q++ = digits[0];
        if (nd > 1) {
            *q++ = '.';
            memcpy(q, digits + 1, (size_t)(nd - 1));
            q += nd - 1;
        }
        sprintf(q, "e%c%02d", exp10 < 0 ? '-' : '+', exp10 < 0 ? -exp10 : exp10);
    } else if (decpt <= 0) {
        *q++ = '0';
        *q++ = '.';
        while (decpt++ < 0) *q++ = '0';
        strcpy(q, digits);
    } else if (decpt >= nd) {
        memcpy(q, digits, (size_t)nd);
        q += nd;
        while (nd++ < decpt) *q++ = '0';
        strcpy(q, ".0");
    } else {
        memcpy(q, digits, (size_t)decpt);
        q += decpt;
        *q++ = '.';
        strcpy(q, digits + decpt);
    }
    return out;
}

char *py_format_double(double x, const char *spec, char *out, size_t cap) {
    char fmt[16];
    if (isnan(x)) {
        snprintf(out, cap, "nan");
        return out;
    }
    if (isinf(x)) {
        snprintf(out, cap, x > 0 ? "inf" : "-inf");
        return out;
    }
    snprintf(fmt, sizeof fmt, "%%%s", spec);
    snprintf(out, cap, fmt, x);
    normalize_number(out);
    return out;
}

/* ---- Python float() --------------------------------------------------------------- */

static int ieq(const char *a, size_t n, const char *word) {
    size_t i;
    if (strlen(word) != n) return 0;
    for (i = 0; i < n; i++) {
        char c = a[i];
        if (c >= 'A' && c <= 'Z') c = (char)(c - 'A' + 'a');
        if (c != word[i]) return 0;
    }
    return 1;
}

static int isdig(char c) { return c >= '0' && c <= '9'; }

int py_parse_float(const char *s, size_t n, double *out) {
    const char *b = s, *e = s + n;
    char small[128], *buf = small;
    size_t len = 0, i;
    int rc = -1, neg = 0;
    const char *p, *pe;
    py_strip(&b, &e);
    if (b >= e) return -1;
    if ((size_t)(e - b) + 1 > sizeof small) {
        buf = (char *)malloc((size_t)(e - b) + 1);
        if (!buf) return -1;
    }
    /* underscores: only between digits (CPython _Py_string_to_number_with_underscores) */
    {
        char prev = '\0';
        int has_us = memchr(b, '_', (size_t)(e - b)) != NULL;
        for (p = b; p < e; p++) {
            char c = *p;
            if (has_us) {
                if (c == '_') {
                    if (!isdig(prev)) goto done;
                } else {
                    if (prev == '_' && !isdig(c)) goto done;
                }
            }
            if (c != '_') buf[len++] = c;
            prev = c;
        }
        if (has_us && prev == '_') goto done;
        buf[len] = '\0';
    }
    for (i = 0; i < len; i++)
        if ((unsigned char)buf[i] >= 0x80 || buf[i] == '\0') goto done; /* ASCII only */
    p = buf;
    pe = buf + len;
    if (p < pe && (*p == '+' || *p == '-')) {
        neg = *p == '-';
        p++;
    }
    if (ieq(p, (size_t)(pe - p), "inf") || ieq(p, (size_t)(pe - p), "infinity")) {
        *out = neg ? -INFINITY : INFINITY;
        rc = 0;
        goto done;
    }
    if (ieq(p, (size_t)(pe - p), "nan")) {
        *out = neg ? -NAN : NAN;
        rc = 0;
        goto done;
    }
    {
        int nd = 0;
        const char *q = p;
        while (q < pe && isdig(*q)) q++, nd++;
        if (q < pe && *q == '.') {
            q++;
            while (q < pe && isdig(*q)) q++, nd++;
        }
        if (nd == 0) goto done;
        if (q < pe && (*q == 'e' || *q == 'E')) {
            int ne = 0;
            q++;
            if (q < pe && (*q == '+' || *q == '-')) q++;
            while (q < pe && isdig(*q)) q++, ne++;
            if (ne == 0) goto done;
        }
        if (q != pe) goto done;
    }
    *out = ship_strtod(buf);
    rc = 0;
done:
    if (buf != small) free(buf);
    return rc;
}

/* ---- Unicode whitespace / line breaks (UTF-8) ------------------------------------ */

size_t py_space_len(const char *s, const char *end) {
    const unsigned char *u = (const unsigned char *)s;
    size_t n = (size_t)(end - s);
    if (n == 0) return 0;
    if ((u[0] >= 0x09 && u[0] <= 0x0d) || (u[0] >= 0x1c && u[0] <= 0x20)) return 1;
    if (n >= 2 && u[0] == 0xc2 && (u[1] == 0x85 || u[1] == 0xa0)) return 2;
    if (n >= 3 && u[0] == 0xe1 && u[1] == 0x9a && u[2] == 0x80) return 3;          /* U+1680 */
    if (n >= 3 && u[0] == 0xe2 && u[1] == 0x80 &&
        ((u[2] >= 0x80 && u[2] <= 0x8a) || u[2] == 0xa8 || u[2] == 0xa9 || u[2] == 0xaf))
        return 3;                                                                  /* U+2000-200A, 2028, 2029, 202F */
    if (n >= 3 && u[0] == 0xe2 && u[1] == 0x81 && u[2] == 0x9f) return 3;          /* U+205F */
    if (n >= 3 && u[0] == 0xe3 && u[1] == 0x80 && u[2] == 0x80) return 3;          /* U+3000 */
    return 0;
}

/* length of the UTF-8 character that ends just before e (>= b), if it is whitespace */
static size_t space_len_before(const char *b, const char *e) {
    size_t k;
    for (k = 1; k <= 3 && (size_t)(e - b) >= k; k++) {
        size_t n = py_space_len(e - k, e);
        if (n == k) return k;
    }
    return 0;
}

void py_strip(const char **b, const char **e) {
    size_t n;
    while (*b < *e && (n = py_space_len(*b, *e)) > 0) *b += n;
    while (*e > *b && (n = space_len_before(*b, *e)) > 0) *e -= n;
}

size_t py_line_break(const char *s, const char *end) {
    const unsigned char *u = (const unsigned char *)s;
    size_t n = (size_t)(end - s);
    if (n == 0) return 0;
    if (u[0] == '\r') return (n >= 2 && u[1] == '\n') ? 2 : 1;
    if (u[0] == '\n' || u[0] == 0x0b || u[0] == 0x0c || (u[0] >= 0x1c && u[0] <= 0x1e)) return 1;
    if (n >= 2 && u[0] == 0xc2 && u[1] == 0x85) return 2;
    if (n >= 3 && u[0] == 0xe2 && u[1] == 0x80 && (u[2] == 0xa8 || u[2] == 0xa9)) return 3;
    return 0;
}

/* ---- Python repr(str) --------------------------------------------------------------- */

/* decode one UTF-8 character; returns its length (1 for an invalid byte, cp = byte) */
static size_t utf8_decode(const unsigned char *s, size_t n, unsigned long *cp) {
    if (s[0] < 0x80) {
        *cp = s[0];
        return 1;
    }
    if ((s[0] & 0xe0) == 0xc0 && n >= 2 && (s[1] & 0xc0) == 0x80) {
        *cp = ((unsigned long)(s[0] & 0x1f) << 6) | (s[1] & 0x3f);
        return 2;
    }
    if ((s[0] & 0xf0) == 0xe0 && n >= 3 && (s[1] & 0xc0) == 0x80 && (s[2] & 0xc0) == 0x80) {
        *cp = ((unsigned long)(s[0] & 0x0f) << 12) | ((unsigned long)(s[1] & 0x3f) << 6) | (s[2] & 0x3f);
        return 3;
    }
    if ((s[0] & 0xf8) == 0xf0 && n >= 4 && (s[1] & 0xc0) == 0x80 && (s[2] & 0xc0) == 0x80 &&
        (s[3] & 0xc0) == 0x80) {
        *cp = ((unsigned long)(s[0] & 0x07) << 18) | ((unsigned long)(s[1] & 0x3f) << 12) |
              ((unsigned long)(s[2] & 0x3f) << 6) | (s[3] & 0x3f);
        return 4;
    }
    *cp = s[0];
    return 1;
}

/* not printable in Python's sense (str.isprintable), for the code points a file name or
 * header is likely to hold: C0/C1 controls, DEL, the Unicode spaces other than ' ',
 * soft hyphen, line/paragraph separators, BOM and other format characters */
static int unprintable(unsigned long cp) {
    if (cp < 0x20 || cp == 0x7f || (cp >= 0x80 && cp <= 0xa0) || cp == 0xad) return 1;
    if (cp == 0x1680 || (cp >= 0x2000 && cp <= 0x200f) || (cp >= 0x2028 && cp <= 0x202f) ||
        (cp >= 0x205f && cp <= 0x2064) || cp == 0x3000 || cp == 0xfeff)
        return 1;
    if (cp >= 0xd800 && cp <= 0xdfff) return 1;
    return 0;
}

void sb_repr_strn(StrBuf *b, const char *s, size_t n) {
    const unsigned char *u = (const unsigned char *)s;
    size_t i;
    int sq = memchr(s, '\'', n) != NULL, dq = memchr(s, '"', n) != NULL;
    char quote = (sq && !dq) ? '"' : '\'';
    sb_putc(b, quote);
    for (i = 0; i < n;) {
        unsigned long cp;
        size_t k = utf8_decode(u + i, n - i, &cp);
        if (cp == (unsigned long)quote || cp == '\\') {
            sb_putc(b, '\\');
            sb_putc(b, (char)cp);
        } else if (cp == '\t') sb_puts(b, "\\t");
        else if (cp == '\n') sb_puts(b, "\\n");
        else if (cp == '\r') sb_puts(b, "\\r");
        else if (unprintable(cp)) {
            if (cp < 0x100) sb_printf(b, "\\x%02lx", cp);
            else if (cp < 0x10000) sb_printf(b, "\\u%04lx", cp);
            else sb_printf(b, "\\U%08lx", cp);
        } else sb_putn(b, s + i, k);
        i += k;
    }
    sb_putc(b, quote);
}

void sb_repr_str(StrBuf *b, const char *s) { sb_repr_strn(b, s, strlen(s)); }
