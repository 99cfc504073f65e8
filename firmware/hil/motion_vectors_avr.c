/* build/firmware/motion_vectors.elf: the motion vectors on the ATmega1284P, for simavr
 * (firmware/hil/motion_vectors_sim.c). The channel is RAM, through the image's symbols: each
 * time the PC reaches mv_ready the harness reads the answer to the previous line from mv_out and
 * writes the next line, NUL-terminated, into mv_in; the image then evaluates it (motion_vectors.c,
 * over the motor unit's own objects) and calls mv_ready again. No register is touched. */
#include <stdint.h>

#include "motion_vectors.h"

char mv_in[MV_LINE_MAX + 1u];
char mv_out[MV_OUT_MAX];

/* the harness's breakpoint: not inlined, and a memory barrier, so mv_in is read after it */
void mv_ready(void) __attribute__((noinline, noclone));
void mv_ready(void)
{
    __asm__ __volatile__("" ::: "memory");
}

int main(void)
{
    for (;;) {
        mv_ready();
        mv_in[MV_LINE_MAX] = '\0';
        (void)mv_eval(mv_in, mv_out, (uint16_t)sizeof mv_out);
    }
}
