/* The motor unit's own trigonometry (fmath.h) against the C library's in double: within a few
 * units in the last place over the angles the IK, the gait and the odometry use, and the
 * special values. That it is the same on the AVR is tests/test_motion_vectors.py's job. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <cmocka.h>

#include "fmath.h"

static void test_sin_and_cos_within_2e7(void **state)
{
    float x;
    double worst = 0.0;
    (void)state;
    for (x = -60.0f; x <= 60.0f; x += 0.000731f) {
        float s, c;
        fm_sincos(x, &s, &c);
        worst = fmax(worst, fabs(s - sin((double)x)));
        worst = fmax(worst, fabs(c - cos((double)x)));
        assert_true(s == fm_sin(x) && c == fm_cos(x));
    }
    assert_true(worst < 2e-7);
    assert_true(fm_sin(0.0f) == 0.0f && fm_cos(0.0f) == 1.0f);
    assert_true(fabs(fm_sin(5000.5f) - sin(5000.5)) < 1e-6);
    assert_true(isnan(fm_sin(NAN)) && isnan(fm_cos(INFINITY)) && isnan(fm_sin(2e6f)));
}

static void test_atan2_within_3e7_in_every_quadrant(void **state)
{
    float x, y;
    double worst = 0.0;
    (void)state;
    for (y = -2.0f; y <= 2.0f; y += 0.0173f)
        for (x = -2.0f; x <= 2.0f; x += 0.0191f)
            if (x != 0.0f || y != 0.0f)
                worst = fmax(worst, fabs(fm_atan2(y, x) - atan2((double)y, (double)x)));
    assert_true(worst < 3e-7);
    assert_true(fm_atan2(0.0f, 0.0f) == 0.0f && fm_atan2(-0.0f, -0.0f) == 0.0f);
    assert_true(fm_atan2(0.0f, -1.0f) == fm_atan2(-0.0f, -1.0f) && fm_atan2(0.0f, -1.0f) > 3.14159f);
    assert_true(fabsf(fm_atan2(1.0f, 0.0f) - 1.5707964f) < 1e-7f && fabsf(fm_atan2(-1.0f, 0.0f) + 1.5707964f) < 1e-7f);
    assert_true(fabsf(fm_atan2(INFINITY, INFINITY) - 0.7853982f) < 1e-7f && fm_atan2(1.0f, INFINITY) == 0.0f);
    assert_true(isnan(fm_atan2(NAN, 1.0f)) && isnan(fm_atan2(1.0f, NAN)));
}

static void test_acos_within_3e7_and_clamped(void **state)
{
    float v;
    double worst = 0.0;
    (void)state;
    for (v = -1.0f; v <= 1.0f; v += 0.0000377f)
        worst = fmax(worst, fabs(fm_acos(v) - acos((double)v)));
    assert_true(worst < 3e-7);
    assert_true(fm_acos(1.0f) == 0.0f && fm_acos(1.5f) == 0.0f);
    assert_true(fabsf(fm_acos(-1.0f) - 3.1415927f) < 1e-7f && fm_acos(-7.0f) == fm_acos(-1.0f));
    assert_true(isnan(fm_acos(NAN)));
}

int main(int argc, char **argv)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sin_and_cos_within_2e7),
        cmocka_unit_test(test_atan2_within_3e7_in_every_quadrant),
        cmocka_unit_test(test_acos_within_3e7_and_clamped),
    };
    (void)argc;
    (void)argv;
    return cmocka_run_group_tests(tests, NULL, NULL);
}
