/* The C codec against schemas/vectors/frames.txt, the same file the Python tests read.
 * Every vector: the decoder fed byte by byte must give the verdict of the file (for frames,
 * every field's raw value too), and a frame must re-encode to exactly its bytes. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "hw_frame.h"
#include "hw_messages.h"
#include "vectors.h"

static uint32_t field_raw(const uint8_t *payload, const hw_field_desc_t *d)
{
    uint32_t v = 0;
    uint8_t i;
    for (i = 0; i < d->size; i++) {
        uint8_t b = payload[d->offset + (d->big_endian ? i : (uint8_t)(d->size - 1u - i))];
        v = (v << 8) | b;
    }
    return v;
}

/* Whole-buffer decode with the semantics of hexwire.frame.decode. */
static hw_verdict_t decode_all(const vec_t *v, hw_decoder_t *d)
{
    size_t i;
    int seen = 0;
    hw_decoder_init(d, (uint8_t)v->v2_only);
    for (i = 0; i < v->n; i++) {
        hw_verdict_t r;
        if (!hw_decoder_idle(d) || v->bytes[i] != HW_GARBAGE_BYTE)
            seen = 1;
        r = hw_decoder_feed(d, v->bytes[i]);
        if (r == HW_DEC_FRAME) {
            if (i + 1 < v->n)
                return HW_ERR_TRAILING_BYTES;
            return hw_unpack_any(hw_decoder_id(d), hw_decoder_payload(d), hw_decoder_len(d)) == HW_DEC_FRAME
                       ? HW_DEC_FRAME : HW_ERR_BAD_FIELD;
        }
        if (r != HW_DEC_MORE)
            return r;
    }
    return seen ? HW_ERR_TRUNCATED : HW_ERR_EMPTY;
}

static unsigned raw_byte(const vec_t *v)
{
    static const struct { const char *name; unsigned value; } raw[] = {
        {"ack", HW_RAW_ACK}, {"fail", HW_RAW_FAIL}, {"v2_ack", HW_RAW_V2_ACK},
        {"v2_ack_switched", HW_RAW_V2_ACK_SWITCHED}, {"v2_fail", HW_RAW_V2_FAIL}};
    size_t i;
    for (i = 0; i < sizeof raw / sizeof raw[0]; i++)
        if (strcmp(raw[i].name, v->what) == 0)
            return raw[i].value;
    fail_msg("%s (line %d): no raw byte named %s", v->name, v->line, v->what);
    return 0;
}

static void check_vector(void **state)
{
    const vec_t *v = *state;
    hw_decoder_t d;
    hw_verdict_t r;
    if (strcmp(v->kind, "raw") == 0) {
        assert_int_equal(v->n, 1);
        assert_int_equal(v->bytes[0], raw_byte(v));
        return;
    }
    r = decode_all(v, &d);
    if (strcmp(v->kind, "error") == 0) {
        if (strcmp(hw_verdict_name(r), v->what) != 0)
            fail_msg("%s (line %d): expected error %s, decoder said %s", v->name, v->line, v->what, hw_verdict_name(r));
        return;
    }
    if (r != HW_DEC_FRAME)
        fail_msg("%s (line %d): expected frame %s, decoder said %s", v->name, v->line, v->what, hw_verdict_name(r));
    {
        uint8_t id = hw_decoder_id(&d), count, k, out[HW_V2_MAX_FRAME_BYTES], n;
        const hw_field_desc_t *descs = hw_field_descs(id, &count);
        size_t skip = 0;
        assert_string_equal(hw_message_name(id), v->what);
        assert_int_equal(count, v->nfields);
        for (k = 0; k < count; k++) {
            assert_string_equal(descs[k].name, v->fields[k].name);
            if (descs[k].is_text) {
                uint8_t len = (uint8_t)(hw_decoder_len(&d) - descs[k].offset);
                assert_int_equal(len, strlen(v->fields[k].value));
                assert_memory_equal(hw_decoder_payload(&d) + descs[k].offset, v->fields[k].value, len);
            } else {
                assert_int_equal(field_raw(hw_decoder_payload(&d), &descs[k]), strtoul(v->fields[k].value, NULL, 10));
            }
        }
        while (skip < v->n && v->bytes[skip] == HW_GARBAGE_BYTE)
            skip++;
        n = (hw_decoder_was_v2(&d) ? hw_encode_v2 : hw_encode)(id, hw_decoder_payload(&d), hw_decoder_len(&d), out, sizeof out);
        assert_int_equal(n, v->n - skip);
        assert_memory_equal(out, v->bytes + skip, n);
    }
}

int main(int argc, char **argv)
{
    size_t count = 0, i;
    vec_t *vs;
    struct CMUnitTest *tests;
    int rc;
    const char *path = argc > 1 ? argv[1] : "schemas/vectors/frames.txt";
    vs = vec_load(path, &count);
    if (!vs || count == 0) {
        fprintf(stderr, "no vectors read from %s\n", path);
        return 1;
    }
    tests = calloc(count, sizeof *tests);
    for (i = 0; i < count; i++) {
        tests[i].name = vs[i].name;
        tests[i].test_func = check_vector;
        tests[i].initial_state = &vs[i];
    }
    rc = _cmocka_run_group_tests("frame_vectors", tests, count, NULL, NULL);
    free(tests);
    free(vs);
    return rc;
}
