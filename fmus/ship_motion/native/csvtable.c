/* csvtable.c -- see csvtable.h (port of dualcrane.csvtable) */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF /* no FMA contraction: the twins need plain IEEE operations */
#endif

#include "csvtable.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int data_file_error(ShipError *err, const char *path, int line, const char *column, const char *message) {
    StrBuf b;
    sb_init(&b);
    sb_puts(&b, path);
    if (line > 0) sb_printf(&b, ", line %d", line);
    if (column) {
        sb_puts(&b, ", column ");
        sb_repr_str(&b, column);
    }
    sb_puts(&b, ": ");
    sb_puts(&b, message);
    ship_fail(err, "DataFileError", "%s", b.s ? b.s : "");
    sb_free(&b);
    return -1;
}

void csv_free(CsvTable *t) {
    int j;
    if (!t) return;
    free(t->path);
    if (t->columns)
        for (j = 0; j < t->ncol; j++) free(t->columns[j]);
    free(t->columns);
    free(t->data);
    free(t->lines);
    memset(t, 0, sizeof *t);
}

int csv_column(const CsvTable *t, const char *name) {
    int j;
    for (j = 0; j < t->ncol; j++)
        if (strcmp(t->columns[j], name) == 0) return j;
    return -1;
}

double csv_value(const CsvTable *t, size_t row, int col) { return t->data[row * (size_t)t->ncol + (size_t)col]; }

int csv_check_increasing(const CsvTable *t, int col, ShipError *err) {
    size_t i;
    for (i = 1; i < t->nrow; i++) {
        double a = csv_value(t, i - 1, col), b = csv_value(t, i, col);
        if (!(b - a > 0.0)) { /* np.diff(x) <= 0.0 */
            StrBuf m;
            int rc;
            sb_init(&m);
            sb_puts(&m, t->columns[col]);
            sb_puts(&m, " must increase strictly: ");
            sb_repr(&m, b);
            sb_puts(&m, " after ");
            sb_repr(&m, a);
            sb_printf(&m, " (line %d)", t->lines[i - 1]);
            rc = data_file_error(err, t->path, t->lines[i], t->columns[col], m.s);
            sb_free(&m);
            return rc;
        }
    }
    return 0;
}

/* strict UTF-8 check with CPython's UnicodeDecodeError texts (positions after the BOM) */
static int check_utf8(const unsigned char *s, size_t n, ShipError *err) {
    size_t i = 0;
    while (i < n) {
        unsigned char c = s[i];
        size_t need, k;
        unsigned char lo = 0x80, hi = 0xbf;
        const char *why;
        if (c < 0x80) {
            i++;
            continue;
        }
        if (c >= 0xc2 && c <= 0xdf) need = 1;
        else if (c >= 0xe0 && c <= 0xef) {
            need = 2;
            if (c == 0xe0) lo = 0xa0;
            if (c == 0xed) hi = 0x9f;
        } else if (c >= 0xf0 && c <= 0xf4) {
            need = 3;
            if (c == 0xf0) lo = 0x90;
            if (c == 0xf4) hi = 0x8f;
        } else {
            return ship_fail(err, "UnicodeDecodeError",
                             "'utf-8' codec can't decode byte 0x%02x in position %lu: invalid start byte", c,
                             (unsigned long)i);
        }
        for (k = 1; k <= need; k++) {
            unsigned char d;
            if (i + k >= n) {
                why = "unexpected end of data";
                goto bad;
            }
            d = s[i + k];
            if (k == 1 ? (d < lo || d > hi) : (d < 0x80 || d > 0xbf)) {
                why = "invalid continuation byte";
                goto bad;
            }
        }
        i += need + 1;
        continue;
    bad:
        if (k == 1)
            return ship_fail(err, "UnicodeDecodeError", "'utf-8' codec can't decode byte 0x%02x in position %lu: %s",
                             c, (unsigned long)i, why);
        return ship_fail(err, "UnicodeDecodeError", "'utf-8' codec can't decode bytes in position %lu-%lu: %s",
                         (unsigned long)i, (unsigned long)(i + k - 1), why);
    }
    return 0;
}

static char *dup_n(const char *s, size_t n) {
    char *p = (char *)malloc(n + 1);
    if (!p) return NULL;
    memcpy(p, s, n);
    p[n] = '\0';
    return p;
}

typedef struct {
    const char *b, *e;
} Span;

/* split [b, e) at ',' into stripped fields; returns count (fields realloc'ed) */
static int split_fields(const char *b, const char *e, Span **fields, int *cap) {
    int n = 0;
    const char *p = b;
    for (;;) {
        const char *q = p;
        while (q < e && *q != ',') q++;
        if (n >= *cap) {
            int nc = *cap ? 2 * *cap : 16;
            Span *f = (Span *)realloc(*fields, (size_t)nc * sizeof(Span));
            if (!f) return -1;
            *fields = f;
            *cap = nc;
        }
        (*fields)[n].b = p;
        (*fields)[n].e = q;
        py_strip(&(*fields)[n].b, &(*fields)[n].e);
        n++;
        if (q >= e) break;
        p = q + 1;
    }
    return n;
}

static int span_eq(Span a, Span b) {
    return (a.e - a.b) == (b.e - b.b) && memcmp(a.b, b.b, (size_t)(a.e - a.b)) == 0;
}

static int span_cmp(Span a, Span b) {
    size_t na = (size_t)(a.e - a.b), nb = (size_t)(b.e - b.b);
    int c = memcmp(a.b, b.b, na < nb ? na : nb);
    if (c) return c;
    return na < nb ? -1 : (na > nb ? 1 : 0);
}

int csv_parse_text(const char *path, const char *text, size_t n, const char *what, CsvTable *t, ShipError *err) {
    const char *p = text, *end = text + n;
    int no = 0, header_line = 0, rc = -1, cap = 0, nf, j;
    Span *f = NULL;
    size_t rows_cap = 0;
    StrBuf m;
    memset(t, 0, sizeof *t);
    sb_init(&m);
    t->path = dup_n(path, strlen(path));
    if (n >= 3 && (unsigned char)p[0] == 0xef && (unsigned char)p[1] == 0xbb && (unsigned char)p[2] == 0xbf) p += 3;
    if (check_utf8((const unsigned char *)p, (size_t)(end - p), err)) goto out;
    while (p < end) {
        const char *lb = p, *le, *sb, *se;
        size_t brk = 0;
        while (p < end && (brk = py_line_break(p, end)) == 0) p++;
        le = p;
        p += brk;
        no++;
        sb = lb;
        se = le;
        py_strip(&sb, &se);
        if (sb == se || *sb == '#') continue;
        nf = split_fields(sb, se, &f, &cap);
        if (nf < 0) {
            ship_fail(err, "MemoryError", "out of memory");
            goto out;
        }
        if (!t->columns) {
            for (j = 0; j < nf; j++)
                if (f[j].b == f[j].e) {
                    sb_puts(&m, "empty column name in the header ");
                    sb_repr_strn(&m, sb, (size_t)(se - sb));
                    data_file_error(err, path, no, NULL, m.s);
                    goto out;
                }
            {
                int best = -1, a, c;
                for (a = 0; a < nf; a++)
                    for (c = 0; c < nf; c++)
                        if (a != c && span_eq(f[a], f[c]) && (best < 0 || span_cmp(f[a], f[best]) < 0)) best = a;
                if (best >= 0) {
                    sb_puts(&m, "duplicate column ");
                    sb_repr_strn(&m, f[best].b, (size_t)(f[best].e - f[best].b));
                    sb_puts(&m, " in the header");
                    data_file_error(err, path, no, NULL, m.s);
                    goto out;
                }
            }
            t->columns = (char **)calloc((size_t)nf, sizeof(char *));
            if (!t->columns) goto oom;
            t->ncol = nf;
            for (j = 0; j < nf; j++) {
                t->columns[j] = dup_n(f[j].b, (size_t)(f[j].e - f[j].b));
                if (!t->columns[j]) goto oom;
            }
            header_line = no;
            continue;
        }
        if (nf != t->ncol) {
            sb_printf(&m, "%d values but the header (line %d) has %d columns", nf, header_line, t->ncol);
            data_file_error(err, path, no, NULL, m.s);
            goto out;
        }
        if (t->nrow == rows_cap) {
            size_t nc = rows_cap ? 2 * rows_cap : 256;
            double *d = (double *)realloc(t->data, nc * (size_t)t->ncol * sizeof(double));
            int *l;
            if (!d) goto oom;
            t->data = d;
            l = (int *)realloc(t->lines, nc * sizeof(int));
            if (!l) goto oom;
            t->lines = l;
            rows_cap = nc;
        }
        for (j = 0; j < nf; j++) {
            double x;
            if (py_parse_float(f[j].b, (size_t)(f[j].e - f[j].b), &x)) {
                sb_puts(&m, "value ");
                sb_repr_strn(&m, f[j].b, (size_t)(f[j].e - f[j].b));
                sb_puts(&m, " is not a number");
                data_file_error(err, path, no, t->columns[j], m.s);
                goto out;
            }
            if (!isfinite(x)) {
                sb_puts(&m, "value ");
                sb_repr_strn(&m, f[j].b, (size_t)(f[j].e - f[j].b));
                sb_puts(&m, " is not finite (NaN or infinite)");
                data_file_error(err, path, no, t->columns[j], m.s);
                goto out;
            }
            t->data[t->nrow * (size_t)t->ncol + (size_t)j] = x;
        }
        t->lines[t->nrow] = no;
        t->nrow++;
    }
    if (!t->columns) {
        sb_printf(&m, "the %s has no header line", what);
        data_file_error(err, path, 0, NULL, m.s);
        goto out;
    }
    if (t->nrow == 0) {
        sb_printf(&m, "the %s has a header but no data rows", what);
        data_file_error(err, path, 0, NULL, m.s);
        goto out;
    }
    rc = 0;
    goto out;
oom:
    ship_fail(err, "MemoryError", "out of memory reading %s", path);
out:
    free(f);
    sb_free(&m);
    if (rc) csv_free(t);
    return rc;
}

int csv_read_file(const char *path, const char *what, CsvTable *t, ShipError *err) {
    FILE *fp;
    char *buf = NULL;
    size_t len = 0, cap = 0;
    int rc;
    memset(t, 0, sizeof *t);
    errno = 0;
    fp = fopen(path, "rb");
    if (!fp) goto oserr;
    for (;;) {
        size_t k;
        if (cap - len < 65536) {
            size_t nc = cap ? 2 * cap : 65536 * 2;
            char *nb = (char *)realloc(buf, nc);
            if (!nb) {
                free(buf);
                fclose(fp);
                return ship_fail(err, "MemoryError", "out of memory reading %s", path);
            }
            buf = nb;
            cap = nc;
        }
        errno = 0;
        k = fread(buf + len, 1, cap - len, fp);
        len += k;
        if (k == 0) {
            if (ferror(fp)) {
                int e = errno ? errno : EIO;
                fclose(fp);
                free(buf);
                errno = e;
                goto oserr;
            }
            break;
        }
    }
    fclose(fp);
    rc = csv_parse_text(path, buf, len, what, t, err);
    free(buf);
    return rc;
oserr : {
    char msg[512];
    snprintf(msg, sizeof msg, "cannot read the %s: %s", what, strerror(errno ? errno : ENOENT));
    return data_file_error(err, path, 0, NULL, msg);
}
}
