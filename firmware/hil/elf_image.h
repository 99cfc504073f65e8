/* What the simavr harnesses need to know of an AVR image before they run it: that it is a 32-bit
 * AVR ELF for the avr51 architecture (the ATmega1284P's), and the symbols they use (its functions
 * for profiles and fault reports, the stack top, the end of .bss, the SPI vector, the main loop's
 * poll function). Read with <elf.h>, every offset checked against the file's size. */
#ifndef HEXWIRE_ELF_IMAGE_H
#define HEXWIRE_ELF_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#define ELF_IMAGE_RAMEND_1284P 0x40FFu
#define ELF_IMAGE_MAX_FUNCS 1024u

typedef struct {
    char name[40];
    uint32_t addr, size;
} elf_func;

typedef struct {
    elf_func *funcs;      /* sorted by address */
    unsigned nfuncs;
    uint32_t stack;       /* __stack & 0xFFFF, 0 if absent */
    uint32_t end;         /* _end & 0xFFFF (the end of .bss), 0 if absent */
    uint32_t spi_vector;  /* __vector_19, 0 if absent */
    uint32_t poll;        /* the poll function's address, 0 if absent */
    char poll_name[24];
} elf_image;

/* Reads path. poll_names: the accepted names of the main loop's poll function, NULL-terminated.
 * Returns 0, or -1 with err naming the file and what is wrong with it (missing, unreadable, not a
 * 32-bit AVR ELF, not avr51, no section table). Symbol checks are the caller's. */
int elf_image_read(const char *path, const char *const *poll_names, elf_image *img, char *err, size_t err_len);
/* A unit's image: elf_image_read with the poll function <unit>_poll (unit NULL: sensor_poll or
 * motor_poll), then refuses an image whose stack is not the 1284P's RAMEND, or that lacks the poll
 * function or the SPI vector. */
int elf_image_read_unit(const char *path, const char *unit, elf_image *img, char *err, size_t err_len);
void elf_image_free(elf_image *img);

#endif
