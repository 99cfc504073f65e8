#include <string.h>

#include "vector_columns.h"

static int is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n';
}

void mv_column(const char *line, unsigned index, char *out, size_t cap)
{
    const char *s = line, *e;
    size_t n;
    if (!cap)
        return;
    out[0] = '\0';
    while (index > 0u && *s)
        if (*s++ == '|')
            index--;
    if (index > 0u)
        return;
    while (is_space(*s))
        s++;
    e = s;
    while (*e && *e != '|')
        e++;
    while (e > s && is_space(e[-1]))
        e--;
    n = (size_t)(e - s) < cap - 1u ? (size_t)(e - s) : cap - 1u;
    memcpy(out, s, n);
    out[n] = '\0';
}
