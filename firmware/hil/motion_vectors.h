/* The motion vectors (schemas/vectors/motion.txt): one line in, its answer out, computed with the
 * motor unit's own IK, gait planner and unit conversions. Shared by the host runner
 * (firmware/hil/motion_vectors_host.c, gcc) and the AVR image (firmware/hil/motion_vectors_avr.c,
 * avr-gcc, run under simavr by firmware/hil/motion_vectors_sim.c), so both builds answer the same
 * text for the same line. No stdio, no registers: plain C99 on both targets. */
#ifndef MOTION_VECTORS_H
#define MOTION_VECTORS_H

#include <stdint.h>

#define MV_LINE_MAX 200u  /* a vector line, with its expected column */
#define MV_OUT_MAX 160u   /* an answer */

/* Evaluates one vector line ("name | kind | inputs | expected"; the expected column is not
 * read) and writes its answer to out (NUL-terminated, at most cap bytes): what the expected
 * column must say, or "error <why>" for a line it cannot read. Returns 1 when it read the line,
 * 0 for a comment or blank line (out is then ""). */
uint8_t mv_eval(const char *line, char *out, uint16_t cap);

#endif
