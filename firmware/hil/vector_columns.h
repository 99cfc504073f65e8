/* The columns of a vector line ("name | kind | inputs | expected"), for the two runners of
 * schemas/vectors/motion.txt (motion_vectors_host.c, motion_vectors_sim.c). */
#ifndef VECTOR_COLUMNS_H
#define VECTOR_COLUMNS_H

#include <stddef.h>

/* column `index` of the line (0 the name, 3 the expected answer), without the spaces around it
 * and the line end; "" if the line has no such column */
void mv_column(const char *line, unsigned index, char *out, size_t cap);

#endif
