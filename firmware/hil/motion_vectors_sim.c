/* motion_vectors_sim: the AVR build's answers to schemas/vectors/motion.txt, from the image
 * build/firmware/motion_vectors.elf (firmware/hil/motion_vectors_avr.c) run under simavr.
 *
 *   motion_vectors_sim ELF VECTORS
 *
 * Prints "name | answer" per vector, as the host runner (build/hil/motion_vectors) does, then on
 * stderr the count of answers that differ from the file's expected column (the first named) and
 * the simulated cycles; exit 1 if any differs, 2 on bad input or an image that misbehaves.
 *
 * The channel is the image's RAM, found through its symbols: whenever the PC reaches mv_ready,
 * mv_out holds the answer to the line written before and the next line goes into mv_in. */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sim_avr.h"
#include "sim_elf.h"

#include "motion_vectors.h"
#include "vector_columns.h"

#define DATA_OFFSET 0x800000u         /* the linker's data space in an AVR ELF */
#define CYCLES_PER_VECTOR 400000000ull  /* 25 s at 16 MHz: far beyond any vector */

static void die(const char *msg, const char *arg)
{
    fprintf(stderr, "motion_vectors_sim: %s%s%s\n", msg, arg ? ": " : "", arg ? arg : "");
    exit(2);
}

static uint32_t symbol(const elf_firmware_t *fw, const char *name)
{
    uint32_t i;
    for (i = 0; i < fw->symbolcount; i++)
        if (!strcmp(fw->symbol[i]->symbol, name))
            return fw->symbol[i]->addr;
    die("the image has no symbol", name);
    return 0;
}

/* simavr's messages (its loader's "Loaded ..." among them) to stderr, errors only: stdout is the
 * answers' */
static void logger(avr_t *avr, const int level, const char *format, va_list ap)
{
    (void)avr;
    if (level <= LOG_ERROR)
        vfprintf(stderr, format, ap);
}

/* runs until the PC is at `pc` (after at least one instruction when `leave` is set) */
static void run_to(avr_t *avr, uint32_t pc, int leave, const char *what)
{
    avr_cycle_count_t limit = avr->cycle + CYCLES_PER_VECTOR;
    if (leave) {
        int st = avr_run(avr);
        if (st == cpu_Done || st == cpu_Crashed)
            die("the image stopped", what);
    }
    while (avr->pc != pc) {
        int st = avr_run(avr);
        if (st == cpu_Done || st == cpu_Crashed)
            die("the image stopped", what);
        if (avr->cycle > limit)
            die("the image took too long", what);
    }
}

int main(int argc, char **argv)
{
    elf_firmware_t fw;
    avr_t *avr;
    FILE *f;
    char line[1024], out[MV_OUT_MAX], name[64], want[MV_LINE_MAX];
    uint32_t in_addr, out_addr, ready;
    unsigned count = 0, bad = 0;
    avr_cycle_count_t start;
    if (argc != 3)
        die("usage: motion_vectors_sim ELF VECTORS", NULL);
    f = fopen(argv[1], "rb");
    if (!f)
        die("no such image (make build/firmware/motion_vectors.elf)", argv[1]);
    fclose(f);
    avr_global_logger_set(logger);
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(argv[1], &fw) != 0)
        die("simavr cannot load", argv[1]);
    in_addr = symbol(&fw, "mv_in");
    out_addr = symbol(&fw, "mv_out");
    ready = symbol(&fw, "mv_ready");
    if (in_addr < DATA_OFFSET || out_addr < DATA_OFFSET)
        die("mv_in / mv_out are not in RAM", argv[1]);
    in_addr -= DATA_OFFSET;
    out_addr -= DATA_OFFSET;
    fw.frequency = 16000000u;
    avr = avr_make_mcu_by_name("atmega1284p");
    if (!avr)
        die("this simavr has no atmega1284p core", NULL);
    avr_init(avr);
    avr->log = LOG_ERROR;
    avr_load_firmware(avr, &fw);
    if (in_addr + MV_LINE_MAX + 1u > avr->ramend || out_addr + MV_OUT_MAX > avr->ramend + 1u)
        die("mv_in / mv_out beyond RAMEND", argv[1]);
    run_to(avr, ready, 0, "boot");
    start = avr->cycle;

    f = fopen(argv[2], "r");
    if (!f)
        die("no such vector file", argv[2]);
    while (fgets(line, sizeof line, f)) {
        size_t n = strlen(line);
        char first = line[strspn(line, " \t\r\n")];
        if (first == '\0' || first == '#')  /* what mv_eval skips */
            continue;
        if (n > MV_LINE_MAX)
            die("line too long in", argv[2]);
        memcpy(&avr->data[in_addr], line, n + 1u);
        run_to(avr, ready, 1, line);
        memcpy(out, &avr->data[out_addr], sizeof out);
        out[sizeof out - 1u] = '\0';
        mv_column(line, 0, name, sizeof name);
        mv_column(line, 3, want, sizeof want);
        printf("%s | %s\n", name, out);
        if (strcmp(want, out)) {
            if (!bad)
                fprintf(stderr, "motion_vectors_sim: first mismatch: %s: expected '%s', AVR build '%s'\n", name,
                        want, out);
            bad++;
        }
        count++;
    }
    fclose(f);
    fprintf(stderr, "motion_vectors_sim: %u vectors, %u mismatches, %.1f M cycles\n", count, bad,
            (double)(avr->cycle - start) / 1e6);
    return bad ? 1 : 0;
}
