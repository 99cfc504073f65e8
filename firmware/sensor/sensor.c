/* The sensor unit's shell: the main loop updates the readings and re-encodes both reply frames
 * into the snapshot the SPI interrupt is not reading, then switches the interrupt to it with one
 * byte store; the interrupt copies a reply from the current snapshot within one run, so a reply
 * is always one whole, consistent frame and the main loop copies nothing with interrupts off. */
#include <string.h>

#include "sensor.h"
#include "hal_adc.h"
#include "hal_clock.h"
#include "hal_critical.h"
#include "hal_lidar.h"
#include "hal_spi.h"
#include "hw_spi_slave.h"
#include "ir_reader.h"
#include "lidar.h"
#include "sensor_frames.h"

typedef struct {
    uint8_t sensor[SENSOR_FRAME_MAX];
    uint8_t sensor_len;
    uint8_t corridor[SENSOR_FRAME_MAX];
    uint8_t corridor_len;
} snapshot_t;

static hw_spi_slave_t spi;
static ir_reader_t ir;
static lidar_t lidar;
/* snapshots[current] is the interrupt's; the main loop writes the other one and flips current
 * (volatile: the store that hands the new one over must come after its contents) */
static snapshot_t snapshots[2];
static volatile uint8_t current;

/* a sensor unit takes no commands: anything but DATA_REQUEST is answered FAIL */
static uint8_t on_frame(void *ctx, uint8_t id, const uint8_t *payload, uint8_t len)
{
    (void)ctx;
    (void)id;
    (void)payload;
    (void)len;
    return 0;
}

/* the current snapshot's frame for requested_id, its length in *len; NULL if none */
static const uint8_t *reply_for(uint8_t requested_id, uint8_t *len)
{
    const snapshot_t *sn = &snapshots[current];
    if (requested_id == HW_ID_SENSOR_DATA) {
        *len = sn->sensor_len;
        return sn->sensor;
    }
    if (requested_id == HW_ID_CORRIDOR_DATA) {
        *len = sn->corridor_len;
        return sn->corridor;
    }
    return 0;
}

static uint8_t on_request(void *ctx, uint8_t requested_id, uint8_t *out, uint8_t cap)
{
    uint8_t len = 0;
    const uint8_t *frame = reply_for(requested_id, &len);
    (void)ctx;
    if (!frame || len > cap)
        return 0;
    memcpy(out, frame, len);
    return len;
}

/* before the ACK slot is loaded: a data request for a reply we have (on_request's test) */
static uint8_t accepts(void *ctx, uint8_t id, const uint8_t *payload, uint8_t len)
{
    uint8_t n = 0;
    (void)ctx;
    (void)len;
    if (id != HW_ID_DATA_REQUEST || !reply_for(payload[0], &n))
        return 0;
    return (uint8_t)(n != 0u && n <= HW_MAX_LENGTH + 2u);
}

/* no command is ever taken: the engine answers FAIL without asking accepts */
static uint8_t takes_id(void *ctx, uint8_t id)
{
    (void)ctx;
    return id == HW_ID_DATA_REQUEST;
}

static uint8_t spi_answer(uint8_t mosi)
{
    return hw_spi_slave_answer(&spi, mosi);
}

static void spi_after(uint8_t mosi, uint8_t loaded)
{
    hw_spi_slave_after(&spi, mosi, loaded);
}

static void lidar_isr(uint8_t level, uint32_t t_us)
{
    lidar_edge(&lidar, level, t_us);
}

/* encodes the readings into the snapshot the interrupt is not reading, then hands it over */
static void publish(void)
{
    uint8_t spare = (uint8_t)(current ^ 1u);
    snapshot_t *next = &snapshots[spare];
    sensor_readings_t r;
    memcpy(r.ir, ir.value, sizeof r.ir);
    r.lidar_cm = lidar_cm(&lidar);
    next->sensor_len = sensor_encode_sensor_data(&r, next->sensor, sizeof next->sensor);
    next->corridor_len = sensor_encode_corridor_data(&r, next->corridor, sizeof next->corridor);
    hal_irq_fence();
    current = spare;
}

void sensor_init(void)
{
    static const hw_spi_handlers_t handlers = {on_frame, on_request, accepts, 0, takes_id};
    (void)hal_irq_save(); /* a restart runs with interrupts off until everything is reset */
    hal_clock_init();
    hal_adc_init();
    ir_reader_reset(&ir);
    lidar_reset(&lidar);
    current = 0;
    publish();
    hw_spi_slave_init(&spi, &handlers);
    if (hw_spi_slave_time(&spi, hal_millis()))
        hw_spi_slave_stale(&spi); /* interrupts are still off */
    hal_spi_slave_init(spi_answer, spi_after);
    hal_lidar_init(lidar_isr);
    hal_irq_enable();
}

void sensor_poll(void)
{
    uint32_t now_ms = hal_millis(), now_us = hal_micros();
    uint8_t changed;
    if (hw_spi_slave_time(&spi, now_ms)) {
        hal_irq_state_t s = hal_irq_save();
        hw_spi_slave_stale(&spi);
        hal_irq_restore(s);
    }
    changed = ir_reader_poll(&ir, now_ms);
    if (lidar_poll(&lidar, now_ms, now_us))
        changed = 1;
    if (changed)
        publish();
}
