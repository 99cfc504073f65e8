/* The motion vectors' evaluator (motion_vectors.h). The line format is documented at the top of
 * schemas/vectors/motion.txt. Numbers are read without the C library's strtof (whose rounding is
 * the library's): a decimal is an integer mantissa of at most 7 digits divided by an exact power
 * of ten (one correctly rounded IEEE division, the same on both targets), 0xXXXXXXXX is a float's
 * bit pattern, nan / inf / -inf the specials. */
#include <math.h>
#include <string.h>

#include "ax12_units.h"
#include "gait.h"
#include "hw_frame.h"
#include "ik.h"
#include "leg_region.h"
#include "motion_vectors.h"
#include "swing.h"

#define MAX_TOKENS 8u
#define TOKEN_MAX 24u
#define NAME_MAX 47u
#define AT_NEUTRAL_M 0.001f   /* as the motor unit's (motor.c) */
#define MAX_STEPS 16u

static const char *const leg_names[LEGS] = {"LF", "RF", "LM", "RM", "LB", "RB"};
static const char *const ik_names[] = {"ok", "not_finite", "too_far", "too_close", "joint_limit"};

typedef struct {
    char *p;
    uint16_t left;
    uint8_t full;
} writer_t;

static void put_char(writer_t *w, char c)
{
    if (w->left > 1u) {
        *w->p++ = c;
        *w->p = '\0';
        w->left--;
    } else {
        w->full = 1;
    }
}

static void put_text(writer_t *w, const char *s)
{
    while (*s)
        put_char(w, *s++);
}

static void put_space(writer_t *w)
{
    put_char(w, ' ');
}

static void put_int(writer_t *w, int32_t v)
{
    char d[12];
    uint8_t n = 0;
    uint32_t u = v < 0 ? (uint32_t)0 - (uint32_t)v : (uint32_t)v;
    if (v < 0)
        put_char(w, '-');
    do {
        d[n++] = (char)('0' + (char)(u % 10u));
        u /= 10u;
    } while (u != 0u);
    while (n > 0u)
        put_char(w, d[--n]);
}

static void put_bits(writer_t *w, float f)
{
    static const char hex[] = "0123456789ABCDEF";
    uint32_t b;
    int8_t i;
    memcpy(&b, &f, sizeof b);
    put_text(w, "0x");
    for (i = 28; i >= 0; i -= 4)
        put_char(w, hex[(b >> (uint8_t)i) & 0xFu]);
}

/* ---- reading ----------------------------------------------------------------------------- */

typedef struct {
    char name[NAME_MAX + 1u];
    char kind[TOKEN_MAX + 1u];
    char tok[MAX_TOKENS][TOKEN_MAX + 1u];
    uint8_t ntok;
} vector_t;

static uint8_t is_space(char c)
{
    return (uint8_t)(c == ' ' || c == '\t' || c == '\r' || c == '\n');
}

/* the words of [s, end) into dst (at most max); 0 if one is too long or there are too many */
static uint8_t split_words(const char *s, const char *end, char dst[][TOKEN_MAX + 1u], uint8_t max, uint8_t *n)
{
    *n = 0;
    while (s < end) {
        uint8_t len = 0;
        while (s < end && is_space(*s))
            s++;
        if (s == end)
            break;
        if (*n == max)
            return 0;
        while (s < end && !is_space(*s)) {
            if (len == TOKEN_MAX)
                return 0;
            dst[*n][len++] = *s++;
        }
        dst[*n][len] = '\0';
        (*n)++;
    }
    return 1;
}

/* "name | kind | inputs [| expected]"; 0 for a line it cannot read */
static uint8_t read_vector(const char *line, vector_t *v)
{
    const char *bar1 = strchr(line, '|'), *bar2, *bar3;
    char one[1][TOKEN_MAX + 1u];
    const char *s = line, *e = bar1;
    uint8_t n;
    if (!bar1)
        return 0;
    bar2 = strchr(bar1 + 1, '|');
    if (!bar2)
        return 0;
    bar3 = strchr(bar2 + 1, '|');
    if (!bar3)
        bar3 = line + strlen(line);
    while (s < e && is_space(*s))
        s++;
    while (e > s && is_space(e[-1]))
        e--;
    if (s == e || e - s > (int16_t)NAME_MAX)
        return 0;
    memcpy(v->name, s, (size_t)(e - s));
    v->name[e - s] = '\0';
    if (!split_words(bar1 + 1, bar2, one, 1, &n) || n != 1)
        return 0;
    memcpy(v->kind, one[0], sizeof v->kind);
    return split_words(bar2 + 1, bar3, v->tok, MAX_TOKENS, &v->ntok);
}

static uint8_t hex_digit(char c, uint8_t *d)
{
    if (c >= '0' && c <= '9')
        *d = (uint8_t)(c - '0');
    else if (c >= 'A' && c <= 'F')
        *d = (uint8_t)(c - 'A' + 10);
    else if (c >= 'a' && c <= 'f')
        *d = (uint8_t)(c - 'a' + 10);
    else
        return 0;
    return 1;
}

/* an integer, decimal; 0 if it is not one or beyond [lo, hi] */
static uint8_t parse_int(const char *s, int32_t lo, int32_t hi, int32_t *out)
{
    int32_t v = 0;
    uint8_t neg = 0, digits = 0;
    if (*s == '-') {
        neg = 1;
        s++;
    }
    for (; *s; s++) {
        if (*s < '0' || *s > '9' || digits == 9u)
            return 0;
        v = v * 10 + (int32_t)(*s - '0');
        digits++;
    }
    if (!digits)
        return 0;
    if (neg)
        v = -v;
    if (v < lo || v > hi)
        return 0;
    *out = v;
    return 1;
}

/* a float: decimal (at most 7 significant digits, so the mantissa is exact), 0xXXXXXXXX bits, nan, inf, -inf */
static uint8_t parse_float(const char *s, float *out)
{
    /* 10^0 .. 10^10 are exact in binary32 (5^10 < 2^24) */
    static const float pow10[] = {1e0f, 1e1f, 1e2f, 1e3f, 1e4f, 1e5f, 1e6f, 1e7f, 1e8f, 1e9f, 1e10f};
    int32_t mant = 0;
    uint8_t neg = 0, digits = 0, frac = 0, point = 0;
    if (!strcmp(s, "nan")) {
        *out = NAN;
        return 1;
    }
    if (!strcmp(s, "inf") || !strcmp(s, "-inf")) {
        *out = s[0] == '-' ? -INFINITY : INFINITY;
        return 1;
    }
    if (s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
        uint32_t b = 0;
        uint8_t i, d;
        if (strlen(s) != 10u)
            return 0;
        for (i = 2; i < 10u; i++) {
            if (!hex_digit(s[i], &d))
                return 0;
            b = (b << 4) | d;
        }
        memcpy(out, &b, sizeof *out);
        return 1;
    }
    if (*s == '-') {
        neg = 1;
        s++;
    }
    for (; *s; s++) {
        if (*s == '.') {
            if (point)
                return 0;
            point = 1;
            continue;
        }
        if (*s < '0' || *s > '9')
            return 0;
        if (digits || *s != '0')
            digits++;
        if (digits > 7u || (point && frac == 10u))
            return 0;
        mant = mant * 10 + (int32_t)(*s - '0');
        if (point)
            frac++;
    }
    *out = (float)mant / pow10[frac];
    if (neg)
        *out = -*out;
    return 1;
}

static uint8_t parse_leg(const char *s, uint8_t *leg)
{
    uint8_t i;
    for (i = 0; i < LEGS; i++)
        if (!strcmp(s, leg_names[i])) {
            *leg = i;
            return 1;
        }
    return 0;
}

/* three unit bytes (x y rotation, 0..255) from tok[first..] */
static uint8_t parse_bytes3(const vector_t *v, uint8_t first, uint8_t b[3])
{
    uint8_t i;
    for (i = 0; i < 3u; i++) {
        int32_t x;
        if (!parse_int(v->tok[first + i], 0, 255, &x))
            return 0;
        b[i] = (uint8_t)x;
    }
    return 1;
}

/* ---- the kinds --------------------------------------------------------------------------- */

static uint8_t eval_rad_to_units(const vector_t *v, writer_t *w)
{
    float rad;
    if (v->ntok != 1u || !parse_float(v->tok[0], &rad))
        return 0;
    put_int(w, ax12_units_from_rad(rad));
    return 1;
}

static uint8_t eval_units_to_rad(const vector_t *v, writer_t *w)
{
    int32_t u;
    float rad;
    if (v->ntok != 1u || !parse_int(v->tok[0], 0, 65535, &u))
        return 0;
    rad = ax12_rad_from_units((uint16_t)u);
    put_bits(w, rad);
    put_space(w);
    put_int(w, ax12_units_from_rad(rad));
    return 1;
}

static uint8_t eval_unit_byte(const vector_t *v, writer_t *w)
{
    int32_t b;
    int8_t h;
    if (v->ntok != 1u || !parse_int(v->tok[0], 0, 255, &b))
        return 0;
    h = hw_unit_u8_hundredths((uint8_t)b);
    put_int(w, h);
    put_space(w);
    put_int(w, hw_unit_u8_from_hundredths(h));
    return 1;
}

static uint8_t eval_sqrt(const vector_t *v, writer_t *w)
{
    float x;
    if (v->ntok != 1u || !parse_float(v->tok[0], &x))
        return 0;
    put_bits(w, sqrtf(x));
    return 1;
}

static body_motion_t request_of(const uint8_t b[3])
{
    return gait_request_from_command(hw_unit_u8_hundredths(b[0]), hw_unit_u8_hundredths(b[1]),
                                     hw_unit_u8_hundredths(b[2]));
}

static uint8_t eval_request(const vector_t *v, writer_t *w)
{
    uint8_t b[3];
    body_motion_t m;
    if (v->ntok != 3u || !parse_bytes3(v, 0, b))
        return 0;
    m = request_of(b);
    put_bits(w, m.x);
    put_space(w);
    put_bits(w, m.y);
    put_space(w);
    put_bits(w, m.rot);
    return 1;
}

static void put_ik(writer_t *w, uint8_t leg, foot3_t f)
{
    joint_angles_t a;
    uint16_t g[3];
    ik_result_t r = ik_leg(leg, f, &a);
    put_text(w, ik_names[r]);
    if (r != IK_OK)
        return;
    ax12_leg_goals(leg, &a, g);
    put_space(w);
    put_int(w, g[0]);
    put_space(w);
    put_int(w, g[1]);
    put_space(w);
    put_int(w, g[2]);
    put_text(w, " rad ");
    put_bits(w, a.coxa);
    put_space(w);
    put_bits(w, a.femur);
    put_space(w);
    put_bits(w, a.tibia);
}

static uint8_t eval_ik(const vector_t *v, writer_t *w)
{
    uint8_t leg;
    foot3_t f;
    if (v->ntok != 4u || !parse_leg(v->tok[0], &leg) || !parse_float(v->tok[1], &f.x) ||
        !parse_float(v->tok[2], &f.y) || !parse_float(v->tok[3], &f.h))
        return 0;
    put_ik(w, leg, f);
    return 1;
}

typedef enum { PLAN_STEP = 0, PLAN_REPOSITION, PLAN_BLOCKED } plan_kind_t;

/* the motor unit's step_toward (motor.c): a step toward the request, or else the tripod
 * furthest from neutral to neutral, or nothing */
static plan_kind_t plan_next(const leg_regions_t *reg, const vec2_t feet[LEGS], body_motion_t req,
                             uint8_t last_raised, step_plan_t *p)
{
    uint8_t t;
    if (gait_plan_step(reg, feet, req, last_raised, p))
        return PLAN_STEP;
    t = gait_tripod_furthest_from_neutral(feet);
    if (gait_tripod_at_neutral(feet, t, AT_NEUTRAL_M))
        return PLAN_BLOCKED;
    gait_plan_reposition(feet, t, p);
    return PLAN_REPOSITION;
}

/* gait XB YB RB STEP SUB [CUT]: from the neutral stance, steps 0..STEP toward the command, each
 * done in full (the feet then at its targets), and sub-step SUB of step STEP; with CUT, step STEP
 * is stopped after sub-step CUT (swing_cut) and SUB must be one of those that follow.
 * gait_then XB YB RB STEP XB2 YB2 RB2 SUB: the same, step STEP toward the second command.
 * obstacle_gait: as gait, the sub-steps the obstacle gait's (swing_gait_substep). */
static uint8_t eval_gait(const vector_t *v, writer_t *w, uint8_t then, swing_gait_t gait)
{
    static const char *const plan_names[] = {"step", "reposition", "blocked"};
    leg_regions_t reg;
    vec2_t feet[LEGS];
    foot3_t sub[LEGS];
    step_plan_t p;
    body_motion_t req, last_req;
    uint8_t b[3], b2[3], leg, last_raised = 0, id, i;
    int32_t steps, k, cut = -1, last = (int32_t)swing_gait_substeps(gait) - 1;
    plan_kind_t kind = PLAN_BLOCKED;
    uint16_t goals[HW_AX12_SERVO_COUNT];
    uint8_t have[HW_AX12_SERVO_COUNT];
    ik_result_t why[LEGS];
    if (then) {
        if (v->ntok != 8u || !parse_bytes3(v, 0, b) || !parse_int(v->tok[3], 0, MAX_STEPS - 1, &steps) ||
            !parse_bytes3(v, 4, b2) || !parse_int(v->tok[7], 0, last, &k))
            return 0;
    } else {
        if ((v->ntok != 5u && v->ntok != 6u) || !parse_bytes3(v, 0, b) ||
            !parse_int(v->tok[3], 0, MAX_STEPS - 1, &steps) || !parse_int(v->tok[4], 0, last, &k))
            return 0;
        if (v->ntok == 6u && !parse_int(v->tok[5], 0, last, &cut))
            return 0;
        memcpy(b2, b, sizeof b2);
    }
    req = request_of(b);
    last_req = request_of(b2);
    leg_regions_build(&reg);
    for (leg = 0; leg < LEGS; leg++)
        feet[leg] = leg_neutral(leg);
    for (i = 0; i <= (uint8_t)steps; i++) {
        kind = plan_next(&reg, feet, i == (uint8_t)steps ? last_req : req, last_raised, &p);
        if (kind == PLAN_BLOCKED)
            break;
        if (i < (uint8_t)steps) {
            for (leg = 0; leg < LEGS; leg++)
                feet[leg] = p.target[leg];
            last_raised = p.raised;
        }
    }
    put_text(w, plan_names[kind]);
    if (kind == PLAN_BLOCKED) {
        put_space(w);
        put_int(w, i);
        return 1;
    }
    put_text(w, " raised ");
    put_int(w, p.raised);
    if (cut >= 0) {
        uint8_t next = swing_gait_cut(gait, &p, (uint8_t)cut);
        put_text(w, " next ");
        put_int(w, next);
        if (k < (int32_t)next) {
            put_text(w, " -");
            return 1;
        }
    }
    (void)swing_gait_substep(gait, &p, (uint8_t)k, sub);
    memset(have, 0, sizeof have);
    for (leg = 0; leg < LEGS; leg++) {
        joint_angles_t a;
        uint16_t g[3];
        uint8_t j;
        why[leg] = ik_leg(leg, sub[leg], &a);
        if (why[leg] != IK_OK)
            continue;
        ax12_leg_goals(leg, &a, g);
        for (j = 0; j < 3u; j++) {
            goals[leg_servo_ids[leg][j] - 1u] = g[j];
            have[leg_servo_ids[leg][j] - 1u] = 1;
        }
    }
    for (id = 0; id < HW_AX12_SERVO_COUNT; id++) {
        put_space(w);
        if (have[id])
            put_int(w, goals[id]);
        else
            put_char(w, '-');
    }
    for (leg = 0; leg < LEGS; leg++)
        if (why[leg] != IK_OK) {
            put_space(w);
            put_text(w, leg_names[leg]);
            put_char(w, '=');
            put_text(w, ik_names[why[leg]]);
        }
    return 1;
}

uint8_t mv_eval(const char *line, char *out, uint16_t cap)
{
    static vector_t v;  /* static: a small stack on the AVR */
    writer_t w;
    uint8_t ok;
    const char *s = line;
    w.p = out;
    w.left = cap;
    w.full = 0;
    if (cap)
        out[0] = '\0';
    while (is_space(*s))
        s++;
    if (*s == '\0' || *s == '#')
        return 0;
    if (!read_vector(line, &v)) {
        put_text(&w, "error unreadable line");
        return 1;
    }
    if (!strcmp(v.kind, "rad_to_units"))
        ok = eval_rad_to_units(&v, &w);
    else if (!strcmp(v.kind, "units_to_rad"))
        ok = eval_units_to_rad(&v, &w);
    else if (!strcmp(v.kind, "unit_byte"))
        ok = eval_unit_byte(&v, &w);
    else if (!strcmp(v.kind, "sqrt"))
        ok = eval_sqrt(&v, &w);
    else if (!strcmp(v.kind, "request"))
        ok = eval_request(&v, &w);
    else if (!strcmp(v.kind, "ik"))
        ok = eval_ik(&v, &w);
    else if (!strcmp(v.kind, "gait"))
        ok = eval_gait(&v, &w, 0, SWING_NORMAL);
    else if (!strcmp(v.kind, "gait_then"))
        ok = eval_gait(&v, &w, 1, SWING_NORMAL);
    else if (!strcmp(v.kind, "obstacle_gait"))
        ok = eval_gait(&v, &w, 0, SWING_OBSTACLE);
    else {
        put_text(&w, "error unknown kind");
        return 1;
    }
    if (!ok) {
        w.p = out;
        w.left = cap;
        out[0] = '\0';
        put_text(&w, "error bad inputs");
    } else if (w.full) {
        w.p = out;
        w.left = cap;
        out[0] = '\0';
        put_text(&w, "error answer too long");
    }
    return 1;
}
