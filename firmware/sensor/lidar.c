#include "lidar.h"
#include "hal_critical.h"

void lidar_reset(lidar_t *l)
{
    hal_irq_state_t s = hal_irq_save();
    l->high = 0;  /* a pulse already under way at reset has no known start: dropped */
    l->rise_us = 0;
    l->width_us = 0;
    l->pulses = 0;
    hal_irq_restore(s);
    l->pulses_seen = 0;
    l->fresh = 0;
    l->pulse_ms = 0;
    l->cm = LIDAR_INVALID;
}

void lidar_edge(lidar_t *l, uint8_t level, uint32_t t_us)
{
    if (level) {
        l->rise_us = t_us;
        l->high = 1;
    } else if (l->high) {
        l->width_us = (uint32_t)(t_us - l->rise_us);
        l->pulses++;
        l->high = 0;
    }
}

/* the longest pulse that still rounds to max_cm */
#define LONGEST_US ((uint32_t)HW_LIDAR_MAX_CM * HW_LIDAR_US_PER_CM + (HW_LIDAR_US_PER_CM - 1u) / 2u)

static uint16_t cm_from_width(uint32_t width_us)
{
    if (width_us > LONGEST_US)
        return LIDAR_INVALID;
    return (uint16_t)((width_us + HW_LIDAR_US_PER_CM / 2u) / HW_LIDAR_US_PER_CM);
}

uint8_t lidar_poll(lidar_t *l, uint32_t now_ms, uint32_t now_us)
{
    uint16_t before = l->cm;
    uint32_t width;
    uint8_t pulses;
    /* The latest pulse without a critical section (the SPI interrupt's budget is 160 cycles):
     * lidar_edge writes the width before it counts the pulse, so a count that did not move
     * across the read of the width means the width is that pulse's, whole. */
    do {
        pulses = l->pulses;
        width = l->width_us;
    } while (pulses != l->pulses);
    /* A line high for longer than any valid pulse is stuck: forget its rise, so a falling edge
     * after the us clock wrapped (71.6 min) cannot pass for a short pulse. Signed, because an
     * edge may have come after now_us was read. Read as a hint, then decided with interrupts off. */
    if (l->high && (int32_t)(now_us - l->rise_us) > (int32_t)LONGEST_US) {
        hal_irq_state_t s = hal_irq_save();
        if (l->high && (int32_t)(now_us - l->rise_us) > (int32_t)LONGEST_US)
            l->high = 0;
        hal_irq_restore(s);
    }
    if (pulses != l->pulses_seen) {
        l->pulses_seen = pulses;
        l->cm = cm_from_width(width);
        l->pulse_ms = now_ms;
        l->fresh = 1;
    } else if (l->fresh && (uint32_t)(now_ms - l->pulse_ms) >= HW_LIDAR_TIMEOUT_MS) {
        /* fresh drops here, so a silence longer than the ms clock's wrap cannot look recent */
        l->fresh = 0;
        l->cm = LIDAR_INVALID;
    }
    return (uint8_t)(l->cm != before);
}

uint16_t lidar_cm(const lidar_t *l)
{
    return l->cm;
}
