#include <math.h>

#include "fmath.h"

#include "ik.h"

#define L1 HW_COXA_M
#define L2 HW_FEMUR_M
#define L3 HW_TIBIA_M
#define PI_F 3.14159265358979f
#define AXIS_M 1e-4f

static float clamp_unit(float v)
{
    return v > 1.0f ? 1.0f : (v < -1.0f ? -1.0f : v);
}

static uint8_t within_limit(float a)
{
    return (uint8_t)(a <= HW_JOINT_LIMIT && a >= -HW_JOINT_LIMIT);
}

/* the mount yaw's sine and cosine per leg, computed on the leg's first IK (fm_sincos: the same
 * bits every time) */
static void mount_sincos(uint8_t leg, float *s, float *c)
{
    static float ys[LEGS], yc[LEGS];
    static uint8_t have; /* bit per leg */
    if (!((have >> leg) & 1u)) {
        fm_sincos(leg_mount_yaw(leg), &ys[leg], &yc[leg]);
        have = (uint8_t)(have | (1u << leg));
    }
    *s = ys[leg];
    *c = yc[leg];
}

void ik_job_begin(ik_job_t *j, uint8_t leg, foot3_t foot)
{
    j->leg = leg;
    j->foot = foot;
    j->part = 0;
}

static uint8_t job_done(ik_job_t *j, ik_result_t r, ik_result_t *result)
{
    j->part = 3;
    *result = r;
    return 1;
}

uint8_t ik_job_step(ik_job_t *j, ik_result_t *result, joint_angles_t *out)
{
    foot3_t foot = j->foot;
    switch (j->part) {
    case 0: {
        float c, s, u, v, r, d;
        if (!isfinite(foot.x) || !isfinite(foot.y) || !isfinite(foot.h))
            return job_done(j, IK_NOT_FINITE, result);
        mount_sincos(j->leg, &s, &c);
        /* into the leg's own frame: u outward along the mount yaw, v to its left */
        u = c * foot.x + s * foot.y;
        v = -s * foot.x + c * foot.y;
        r = sqrtf(u * u + v * v) - L1;
        d = sqrtf(r * r + foot.h * foot.h);
        if (d > L2 + L3)
            return job_done(j, IK_TOO_FAR, result);
        if (d < L3 - L2)
            return job_done(j, IK_TOO_CLOSE, result);
        /* on the coxa's axis (within 0.1 mm) the coxa has no direction to turn to */
        if (u * u + v * v < AXIS_M * AXIS_M)
            return job_done(j, IK_TOO_CLOSE, result);
        j->r = r;
        j->d = d;
        j->coxa = fm_atan2(v, u);
        j->part = 1;
        return 0;
    }
    case 1: {
        float d = j->d;
        j->femur = fm_atan2(foot.h, j->r) + fm_acos(clamp_unit((L2 * L2 + d * d - L3 * L3) / (2.0f * L2 * d)));
        j->part = 2;
        return 0;
    }
    case 2: {
        float d = j->d, femur = j->femur, tibia;
        tibia = fm_acos(clamp_unit((L2 * L2 + L3 * L3 - d * d) / (2.0f * L2 * L3))) - PI_F;
        femur += HW_FEMUR_OFFSET_RAD;
        tibia += HW_TIBIA_OFFSET_RAD;
        if (!within_limit(j->coxa) || !within_limit(femur) || !within_limit(tibia))
            return job_done(j, IK_JOINT_LIMIT, result);
        out->coxa = j->coxa;
        out->femur = femur;
        out->tibia = tibia;
        return job_done(j, IK_OK, result);
    }
    default:
        return 1;
    }
}

ik_result_t ik_leg(uint8_t leg, foot3_t foot, joint_angles_t *out)
{
    ik_job_t j;
    ik_result_t r = IK_OK;
    ik_job_begin(&j, leg, foot);
    while (!ik_job_step(&j, &r, out))
        ;
    return r;
}

foot3_t fk_leg(uint8_t leg, const joint_angles_t *a)
{
    float elev = a->femur - HW_FEMUR_OFFSET_RAD, knee = elev + a->tibia - HW_TIBIA_OFFSET_RAD;
    float se, ce, sk, ck, sd, cd, r;
    foot3_t f;
    fm_sincos(elev, &se, &ce);
    fm_sincos(knee, &sk, &ck);
    fm_sincos(leg_mount_yaw(leg) + a->coxa, &sd, &cd);
    r = L1 + L2 * ce + L3 * ck;
    f.x = r * cd;
    f.y = r * sd;
    f.h = L2 * se + L3 * sk;
    return f;
}

const char *ik_result_name(ik_result_t r)
{
    switch (r) {
    case IK_OK: return "ok";
    case IK_NOT_FINITE: return "not finite";
    case IK_TOO_FAR: return "too far";
    case IK_TOO_CLOSE: return "too close";
    case IK_JOINT_LIMIT: return "joint limit";
    default: return "?";
    }
}
