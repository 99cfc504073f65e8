/* build/host/libspislave.so: the SPI slave engine (firmware/common/hw_spi_slave.c and the frame
 * codec, unchanged) for Python through ctypes. edge/scripted.py runs its fake units for the edge's
 * tests and benches on it, so they meet the engine the units run, not a re-implementation.
 * The engine's state lives in a buffer the caller allocates (hwx_slave_size bytes); the handlers
 * are the caller's functions, ctx unused (each engine has its own callbacks). Host only. */
#include <stddef.h>
#include <stdint.h>
#include "hw_spi_slave.h"

typedef uint8_t (*hwx_frame_fn)(void *ctx, uint8_t id, const uint8_t *payload, uint8_t len);
typedef uint8_t (*hwx_request_fn)(void *ctx, uint8_t requested_id, uint8_t *out, uint8_t cap);
typedef uint8_t (*hwx_takes_id_fn)(void *ctx, uint8_t id);

size_t hwx_slave_size(void);
void hwx_slave_init(hw_spi_slave_t *s, hwx_frame_fn on_frame, hwx_request_fn on_request, hwx_frame_fn accepts,
                    hwx_takes_id_fn takes_id);
uint8_t hwx_slave_byte(hw_spi_slave_t *s, uint8_t mosi, uint32_t now_ms);
uint8_t hwx_slave_v2(const hw_spi_slave_t *s);
uint8_t hwx_slave_idle(const hw_spi_slave_t *s);
uint16_t hwx_slave_frames_ok(const hw_spi_slave_t *s);
uint16_t hwx_slave_frames_failed(const hw_spi_slave_t *s);
uint16_t hwx_slave_plan_misses(const hw_spi_slave_t *s);

size_t hwx_slave_size(void)
{
    return sizeof(hw_spi_slave_t);
}

void hwx_slave_init(hw_spi_slave_t *s, hwx_frame_fn on_frame, hwx_request_fn on_request, hwx_frame_fn accepts,
                    hwx_takes_id_fn takes_id)
{
    hw_spi_handlers_t h;
    h.on_frame = on_frame;
    h.on_request = on_request;
    h.accepts = accepts;
    h.ctx = NULL;
    h.takes_id = takes_id;
    hw_spi_slave_init(s, &h);
}

/* one MOSI byte at now_ms, both halves as the units' interrupts run them; the byte to load */
uint8_t hwx_slave_byte(hw_spi_slave_t *s, uint8_t mosi, uint32_t now_ms)
{
    return hw_spi_slave_byte(s, mosi, now_ms);
}

uint8_t hwx_slave_v2(const hw_spi_slave_t *s)
{
    return hw_spi_slave_v2(s);
}

uint8_t hwx_slave_idle(const hw_spi_slave_t *s)
{
    return (uint8_t)(hw_decoder_idle(&s->dec) ? 1u : 0u);
}

uint16_t hwx_slave_frames_ok(const hw_spi_slave_t *s)
{
    return s->frames_ok;
}

uint16_t hwx_slave_frames_failed(const hw_spi_slave_t *s)
{
    return s->frames_failed;
}

uint16_t hwx_slave_plan_misses(const hw_spi_slave_t *s)
{
    return s->plan_misses;
}
