#include "vectors.h"
#include "hw_schema.h"

#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

char *vec_trim(char *s)
{
    char *e;
    while (isspace((unsigned char)*s))
        s++;
    e = s + strlen(s);
    while (e > s && isspace((unsigned char)e[-1]))
        *--e = '\0';
    return s;
}

static int bad(const char *path, int line, const char *why)
{
    fprintf(stderr, "%s:%d: %s\n", path, line, why);
    return -1;
}

static int parse_line(const char *path, int lineno, char *line, vec_t *v)
{
    char *col[5];
    int i;
    char *p = line, *tok;
    for (i = 0; i < 5; i++) {
        col[i] = p;
        p = strchr(p, '|');
        if (p == NULL && i < 4)
            return bad(path, lineno, "expected 5 columns separated by '|'");
        if (p)
            *p++ = '\0';
    }
    memset(v, 0, sizeof *v);
    v->line = lineno;
    snprintf(v->name, sizeof v->name, "%s", vec_trim(col[0]));
    snprintf(v->dir, sizeof v->dir, "%s", vec_trim(col[1]));
    p = strchr(v->dir, '/');
    if (p) {
        if (strcmp(p, "/v2") != 0)
            return bad(path, lineno, "direction column: expected mosi or miso, optionally with /v2");
        *p = '\0';
        v->v2_only = 1;
    }
    if (strcmp(v->dir, "mosi") != 0 && strcmp(v->dir, "miso") != 0)
        return bad(path, lineno, "direction column: expected mosi or miso, optionally with /v2");
    for (tok = strtok(vec_trim(col[2]), " "); tok; tok = strtok(NULL, " ")) {
        char *end;
        unsigned long b = strtoul(tok, &end, 16);
        if (*end || strlen(tok) != 2 || b > 0xFF || v->n >= VEC_MAX_BYTES)
            return bad(path, lineno, "bytes column: expected two-digit hex bytes");
        v->bytes[v->n++] = (uint8_t)b;
    }
    if (sscanf(vec_trim(col[3]), "%7s %31s", v->kind, v->what) != 2)
        return bad(path, lineno, "verdict column: expected '<frame|error|raw> <name>'");
    p = vec_trim(col[4]);
    while (*p) {
        vec_field_t *f;
        char *eq = strchr(p, '=');
        if (!eq || v->nfields >= VEC_MAX_FIELDS)
            return bad(path, lineno, "fields column: expected name=value pairs");
        f = &v->fields[v->nfields++];
        *eq = '\0';
        snprintf(f->name, sizeof f->name, "%s", p);
        p = eq + 1;
        if (*p == '"') {
            char *close = strchr(p + 1, '"');
            if (!close)
                return bad(path, lineno, "fields column: unterminated text");
            *close = '\0';
            snprintf(f->value, sizeof f->value, "%s", p + 1);
            f->is_text = 1;
            p = close + 1;
        } else {
            char *sp = strchr(p, ' ');
            if (sp)
                *sp = '\0';
            snprintf(f->value, sizeof f->value, "%s", p);
            p = sp ? sp + 1 : p + strlen(p);
        }
        while (*p == ' ')
            p++;
    }
    return 0;
}

vec_t *vec_load(const char *path, size_t *count)
{
    FILE *fp = fopen(path, "r");
    char line[1024];
    size_t n = 0, cap = 64;
    int lineno = 0;
    vec_t *vs;
    if (!fp) {
        perror(path);
        return NULL;
    }
    vs = malloc(cap * sizeof *vs);
    while (vs && fgets(line, sizeof line, fp)) {
        char *s = vec_trim(line);
        lineno++;
        if (*s == '\0' || *s == '#')
            continue;
        if (n == cap) {
            vec_t *grown = realloc(vs, (cap *= 2) * sizeof *vs);
            if (!grown) {
                free(vs);
                vs = NULL;
                break;
            }
            vs = grown;
        }
        if (parse_line(path, lineno, s, &vs[n]) != 0) {
            free(vs);
            vs = NULL;
            break;
        }
        n++;
    }
    fclose(fp);
    *count = n;
    return vs;
}

unsigned vec_fail_byte(const vec_t *v)
{
    size_t i = 0;
    while (i < v->n && v->bytes[i] == HW_GARBAGE_BYTE)
        i++;
    return (v->v2_only || (i < v->n && v->bytes[i] == HW_V2_START_BYTE)) ? HW_RAW_V2_FAIL : HW_RAW_FAIL;
}
