#include "elf_image.h"

#include <elf.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int by_addr(const void *a, const void *b)
{
    const elf_func *x = a, *y = b;
    return x->addr < y->addr ? -1 : x->addr > y->addr;
}

static int is_poll(const char *name, const char *const *poll_names)
{
    for (; *poll_names; poll_names++)
        if (!strcmp(name, *poll_names))
            return 1;
    return 0;
}

static void read_symtab(const uint8_t *b, long size, const Elf32_Shdr *sh, unsigned nsh, const Elf32_Shdr *tab,
                        const char *const *poll_names, elf_image *img)
{
    const Elf32_Shdr *strtab;
    const Elf32_Sym *s;
    const char *str;
    unsigned j, n;
    if (tab->sh_link >= nsh)
        return;
    strtab = &sh[tab->sh_link];
    if (tab->sh_offset + (uint64_t)tab->sh_size > (uint64_t)size ||
        strtab->sh_offset + (uint64_t)strtab->sh_size > (uint64_t)size)
        return;
    s = (const Elf32_Sym *)(b + tab->sh_offset);
    str = (const char *)(b + strtab->sh_offset);
    n = tab->sh_size / sizeof *s;
    for (j = 0; j < n; j++) {
        const char *nm;
        if (s[j].st_name >= strtab->sh_size || !memchr(str + s[j].st_name, 0, strtab->sh_size - s[j].st_name))
            continue;
        nm = str + s[j].st_name;
        if (ELF32_ST_TYPE(s[j].st_info) == STT_FUNC && s[j].st_size && img->nfuncs < ELF_IMAGE_MAX_FUNCS) {
            elf_func *f = &img->funcs[img->nfuncs++];
            snprintf(f->name, sizeof f->name, "%s", nm);
            f->addr = s[j].st_value;
            f->size = s[j].st_size;
        }
        if (is_poll(nm, poll_names)) {
            img->poll = s[j].st_value;
            snprintf(img->poll_name, sizeof img->poll_name, "%s", nm);
        } else if (!strcmp(nm, "_end")) {
            img->end = s[j].st_value & 0xFFFFu;
        } else if (!strcmp(nm, "__vector_19")) {
            img->spi_vector = s[j].st_value;
        } else if (!strcmp(nm, "__stack")) {
            img->stack = s[j].st_value & 0xFFFFu;
        }
    }
}

int elf_image_read(const char *path, const char *const *poll_names, elf_image *img, char *err, size_t err_len)
{
    FILE *f = fopen(path, "rb");
    long size;
    uint8_t *b;
    const Elf32_Ehdr *eh;
    const Elf32_Shdr *sh;
    unsigned i;
    memset(img, 0, sizeof *img);
    if (!f) {
        snprintf(err, err_len, "%s: no such image (build it with `make firmware`)", path);
        return -1;
    }
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    rewind(f);
    b = size > 0 ? malloc((size_t)size) : NULL;
    if (!b || fread(b, 1, (size_t)size, f) != (size_t)size) {
        fclose(f);
        free(b);
        snprintf(err, err_len, "%s: cannot read it", path);
        return -1;
    }
    fclose(f);
    eh = (const Elf32_Ehdr *)b;
    if (size < (long)sizeof *eh || memcmp(eh->e_ident, ELFMAG, SELFMAG)) {
        snprintf(err, err_len, "%s: not an ELF file", path);
        goto bad;
    }
    if (eh->e_ident[EI_CLASS] != ELFCLASS32) {
        snprintf(err, err_len, "%s: a 64-bit ELF file, not an AVR image", path);
        goto bad;
    }
    if (eh->e_machine != EM_AVR) {
        snprintf(err, err_len, "%s: not an AVR image (ELF machine %u)", path, eh->e_machine);
        goto bad;
    }
    if ((eh->e_flags & 0x7Fu) != 51u) {
        snprintf(err, err_len, "%s: built for AVR architecture avr%u, not avr51 (the ATmega1284P's)", path,
                 eh->e_flags & 0x7Fu);
        goto bad;
    }
    if (eh->e_shoff == 0 || eh->e_shoff + (uint64_t)eh->e_shnum * sizeof *sh > (uint64_t)size) {
        snprintf(err, err_len, "%s: no section table", path);
        goto bad;
    }
    img->funcs = calloc(ELF_IMAGE_MAX_FUNCS, sizeof *img->funcs);
    if (!img->funcs) {
        snprintf(err, err_len, "out of memory");
        goto bad;
    }
    sh = (const Elf32_Shdr *)(b + eh->e_shoff);
    for (i = 0; i < eh->e_shnum; i++)
        if (sh[i].sh_type == SHT_SYMTAB)
            read_symtab(b, size, sh, eh->e_shnum, &sh[i], poll_names, img);
    free(b);
    qsort(img->funcs, img->nfuncs, sizeof *img->funcs, by_addr);
    return 0;
bad:
    free(b);
    elf_image_free(img);
    return -1;
}

int elf_image_read_unit(const char *path, const char *unit, elf_image *img, char *err, size_t err_len)
{
    static const char *const either[] = {"sensor_poll", "motor_poll", NULL};
    char poll[24];
    const char *const one[] = {poll, NULL};
    snprintf(poll, sizeof poll, "%s_poll", unit ? unit : "");
    if (elf_image_read(path, unit ? one : either, img, err, err_len) != 0)
        return -1;
    if (img->stack && img->stack != ELF_IMAGE_RAMEND_1284P)  /* a stripped image has none: named below */
        snprintf(err, err_len, "%s: its stack starts at 0x%04x, not at the ATmega1284P's RAMEND 0x%04x: built for "
                 "another part", path, (unsigned)img->stack, ELF_IMAGE_RAMEND_1284P);
    else if (!img->poll && unit)
        snprintf(err, err_len, "%s: no %s() in its symbols: not the %s unit's image, or stripped", path, poll, unit);
    else if (!img->poll)
        snprintf(err, err_len, "%s: no sensor_poll() or motor_poll() in its symbols: not a unit's image, or stripped",
                 path);
    else if (!img->spi_vector)
        snprintf(err, err_len, "%s: no SPI interrupt (__vector_19) in its symbols", path);
    else
        return 0;
    elf_image_free(img);
    return -1;
}

void elf_image_free(elf_image *img)
{
    free(img->funcs);
    img->funcs = NULL;
    img->nfuncs = 0;
}
