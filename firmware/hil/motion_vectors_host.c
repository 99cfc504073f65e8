/* motion_vectors: the host build's answers to schemas/vectors/motion.txt.
 *
 *   motion_vectors VECTORS           prints "name | answer" per vector; exit 1 if any answer is
 *                                    not the file's expected column (each named on stderr)
 *   motion_vectors --write VECTORS   rewrites the expected column with the host's answers
 *
 * The answers come from firmware/hil/motion_vectors.c over the motor unit's sources built as for
 * libmotor.so; build/hil/motion_vectors_sim prints the same lines from the AVR image. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "motion_vectors.h"
#include "vector_columns.h"

#define MAX_FILE_LINES 8000

static char *lines[MAX_FILE_LINES];

int main(int argc, char **argv)
{
    const char *path;
    FILE *f;
    char buf[1024], out[MV_OUT_MAX], name[64], want[MV_LINE_MAX];
    int write = 0, n = 0, i, bad = 0, count = 0;
    if (argc == 3 && !strcmp(argv[1], "--write"))
        write = 1;
    else if (argc != 2) {
        fprintf(stderr, "usage: motion_vectors [--write] VECTORS\n");
        return 2;
    }
    path = argv[argc - 1];
    f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "motion_vectors: no such vector file: %s\n", path);
        return 2;
    }
    while (fgets(buf, sizeof buf, f)) {
        if (n == MAX_FILE_LINES || strlen(buf) > MV_LINE_MAX) {
            fprintf(stderr, "motion_vectors: %s: line %d too long or too many lines\n", path, n + 1);
            return 2;
        }
        lines[n] = strdup(buf);
        if (!lines[n])
            return 2;
        n++;
    }
    fclose(f);
    for (i = 0; i < n; i++) {
        char *line = lines[i];
        if (!mv_eval(line, out, sizeof out))
            continue;
        count++;
        mv_column(line, 0, name, sizeof name);
        if (write) {
            /* keep name | kind | inputs as they are, the answer after the third bar */
            char *p = line;
            int bars = 0;
            char *nl;
            while (*p && bars < 3)
                if (*p++ == '|')
                    bars++;
            if (bars < 3) {
                nl = strchr(line, '\n');
                if (nl)
                    *nl = '\0';
                p = line + strlen(line);
                while (p > line && p[-1] == ' ')
                    *--p = '\0';
                snprintf(buf, sizeof buf, "%s | %s\n", line, out);
            } else {
                *p = '\0';
                snprintf(buf, sizeof buf, "%s %s\n", line, out);
            }
            free(lines[i]);
            lines[i] = strdup(buf);
            continue;
        }
        printf("%s | %s\n", name, out);
        mv_column(line, 3, want, sizeof want);
        if (strcmp(want, out)) {
            if (!bad)
                fprintf(stderr, "motion_vectors: first mismatch: %s: expected '%s', host build '%s'\n", name,
                        want, out);
            bad++;
        }
    }
    if (write) {
        f = fopen(path, "w");
        if (!f)
            return 2;
        for (i = 0; i < n; i++)
            fputs(lines[i], f);
        fclose(f);
        fprintf(stderr, "motion_vectors: wrote %d answers to %s\n", count, path);
        return 0;
    }
    fprintf(stderr, "motion_vectors: %d vectors, %d mismatches\n", count, bad);
    return bad ? 1 : 0;
}
