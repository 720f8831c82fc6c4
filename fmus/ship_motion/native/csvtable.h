/*
 * csvtable.h -- the strict numeric CSV reader of dualcrane.csvtable (RAO tables, recorded
 * ship motion), with the same rules and error texts:
 *
 *   UTF-8 text (a BOM is skipped); lines (str.splitlines) whose first non-blank character
 *   is '#' and blank lines are comments; the first other line is the header (comma
 *   separated names, stripped); every following line holds one number (Python float())
 *   per column.  Errors (DataFileError) name the file, the 1-based line and the column.
 */
#ifndef SHIP_CSVTABLE_H
#define SHIP_CSVTABLE_H

#include <stddef.h>

#include "ship_util.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    char *path;      /* as given */
    int ncol;
    char **columns;  /* stripped header names */
    size_t nrow;
    double *data;    /* nrow x ncol, row-major */
    int *lines;      /* file line of each row */
} CsvTable;

/* read_table(path, what); 0 or -1 with err (DataFileError / UnicodeDecodeError) */
int csv_read_file(const char *path, const char *what, CsvTable *t, ShipError *err);
/* the same on text already in memory (path only names it in messages) */
int csv_parse_text(const char *path, const char *text, size_t n, const char *what, CsvTable *t, ShipError *err);
void csv_free(CsvTable *t);
/* index of the column named name, or -1 */
int csv_column(const CsvTable *t, const char *name);
double csv_value(const CsvTable *t, size_t row, int col);
/* check_increasing(table, name): DataFileError at the first row whose value is not larger */
int csv_check_increasing(const CsvTable *t, int col, ShipError *err);

/* DataFileError text "<path>[, line L][, column 'c']: <message>"; line 0 = none,
 * column NULL = none; returns -1 */
int data_file_error(ShipError *err, const char *path, int line, const char *column, const char *message);

#ifdef __cplusplus
}
#endif

#endif
