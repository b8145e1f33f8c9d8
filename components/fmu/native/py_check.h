/* Values printed as Python's repr prints them, so that the C messages are worded exactly
 * as the Python ones: the parameter checks generated into <FmuName>_ports.h
 * (components.contract.Port.problem: "<name> = <value> is out of range: allowed <range>")
 * and the models' own messages. Header-only. */
#ifndef ZNN_PY_CHECK_H
#define ZNN_PY_CHECK_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

#define PY_REPR_LEN 32  /* enough for any double's repr */

/* repr(float(v)): the shortest digits that read back as v, fixed notation for decimal
 * exponents -4..15 (with ".0" on whole numbers), else d.ddde+XX. */
static const char *py_repr(double v, char out[PY_REPR_LEN]) {
    if (isnan(v)) return strcpy(out, "nan");
    if (isinf(v)) return strcpy(out, v > 0 ? "inf" : "-inf");
    char sci[40];
    int prec = 1;
    for (; prec < 17; prec++) {
        snprintf(sci, sizeof sci, "%.*e", prec - 1, v);
        if (strtod(sci, NULL) == v) break;
    }
    snprintf(sci, sizeof sci, "%.*e", prec - 1, v);
    char digits[24];
    int nd = 0;
    const char *c = sci;
    int neg = (*c == '-');
    if (neg) c++;
    for (; *c && *c != 'e'; c++)
        if (*c != '.') digits[nd++] = *c;
    int exp10 = atoi(c + 1);
    while (nd > 1 && digits[nd - 1] == '0') nd--;
    digits[nd] = '\0';
    char *o = out;
    if (neg) *o++ = '-';
    if (exp10 >= -4 && exp10 < 16) {
        if (exp10 < 0) {
            o += sprintf(o, "0.");
            for (int k = 0; k < -exp10 - 1; k++) *o++ = '0';
            o += sprintf(o, "%s", digits);
        } else {
            for (int k = 0; k <= exp10; k++) *o++ = k < nd ? digits[k] : '0';
            *o++ = '.';
            if (nd > exp10 + 1) o += sprintf(o, "%s", digits + exp10 + 1);
            else *o++ = '0';
        }
        *o = '\0';
    } else {
        *o++ = digits[0];
        if (nd > 1) o += sprintf(o, ".%s", digits + 1);
        sprintf(o, "e%c%02d", exp10 < 0 ? '-' : '+', abs(exp10));
    }
    return out;
}

/* repr of a list of floats, "[a, b, ...]", into out (size bytes). */
static const char *py_list(const double *v, int n, char *out, size_t size) {
    char item[PY_REPR_LEN];
    size_t len = (size_t)snprintf(out, size, "[");
    for (int k = 0; k < n && len < size; k++)
        len += (size_t)snprintf(out + len, size - len, "%s%s", k ? ", " : "", py_repr(v[k], item));
    if (len < size) snprintf(out + len, size - len, "]");
    return out;
}

/* repr(str): single quotes unless the text holds a ' and no ", backslash escapes. */
static const char *py_str_repr(const char *text, char *out, size_t size) {
    char quote = (strchr(text, '\'') && !strchr(text, '"')) ? '"' : '\'';
    size_t len = 0;
    if (size < 8) return "";
    out[len++] = quote;
    for (const unsigned char *c = (const unsigned char *)text; *c && len + 6 < size; c++) {
        if (*c == '\\' || *c == (unsigned char)quote) {
            out[len++] = '\\';
            out[len++] = (char)*c;
        } else if (*c == '\n') {
            len += (size_t)sprintf(out + len, "\\n");
        } else if (*c == '\t') {
            len += (size_t)sprintf(out + len, "\\t");
        } else if (*c == '\r') {
            len += (size_t)sprintf(out + len, "\\r");
        } else if (*c < 0x20 || *c == 0x7f) {
            len += (size_t)sprintf(out + len, "\\x%02x", *c);
        } else {
            out[len++] = (char)*c;
        }
    }
    out[len++] = quote;
    out[len] = '\0';
    return out;
}

#endif
