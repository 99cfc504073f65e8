/* Reader of schemas/vectors/frames.txt for the host tests (format in that file's header). */
#ifndef VECTORS_H
#define VECTORS_H

#include <stddef.h>
#include <stdint.h>

#define VEC_MAX_BYTES 64
#define VEC_MAX_FIELDS 16

typedef struct {
    char name[64];
    char value[64];   /* decimal raw value, or the text of a quoted text field */
    int is_text;
} vec_field_t;

typedef struct {
    int line;
    char name[64];
    char dir[8];      /* mosi | miso (the '/v2' suffix is cut off into v2_only) */
    int v2_only;      /* the receiver is locked in v2 form */
    uint8_t bytes[VEC_MAX_BYTES];
    size_t n;
    char kind[8];     /* frame | error | raw */
    char what[32];    /* message name, error code, or raw byte name */
    vec_field_t fields[VEC_MAX_FIELDS];
    size_t nfields;
} vec_t;

/* Parses the whole file; returns the vectors (malloc'd) and their count in *count, or NULL with a
 * message on stderr naming the line that is malformed. */
vec_t *vec_load(const char *path, size_t *count);
/* the FAIL a slave answers to this (bad) frame: v2_fail when it is in v2 form (its first byte
 * after the garbage is the v2 start byte, or the receiver is locked in v2), else the 2016 FAIL */
unsigned vec_fail_byte(const vec_t *v);
/* s without its leading and trailing white space (cut in place), for the readers of vector files */
char *vec_trim(char *s);

#endif
