/* The motor unit's trigonometry, the same to the bit on both builds (issue 12). The C libraries'
 * sinf, cosf, atan2f and acosf (glibc on the host, avr-libc on the ATmega1284P) differ in their
 * last bits, and the IK's servo goals, the gait planner's bisections and its tripod choices are
 * decided by comparisons and roundings those bits can tip. These are made of IEEE-754 binary32
 * additions, multiplications and divisions only (and sqrtf, which IEEE rounds correctly), which
 * both builds round alike: Taylor polynomials after an exact range reduction, accurate to about
 * 1e-7 (a few units in the last place). schemas/vectors/motion.txt checks that both builds agree.
 * Angles are radians; |x| up to 1e6 (beyond it, and for NaN or infinity, NaN). */
#ifndef FMATH_H
#define FMATH_H

void fm_sincos(float x, float *s, float *c);
float fm_sin(float x);
float fm_cos(float x);
/* the angle of (x, y) in [-pi, pi]; the sign of a zero is not looked at: (0, 0) gives 0, a zero y
 * with a negative x gives +pi */
float fm_atan2(float y, float x);
/* acos of v clamped to [-1, 1]; NaN gives NaN */
float fm_acos(float v);

#endif
