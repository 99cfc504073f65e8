/* Where each foot may be (joint-relative, horizontal): within HW_MAX_REACH of its joint, at
 * least HW_GAIT_MIN_OUTWARD out along its mount yaw (never under the body, and the knee stays
 * inside its limit at swing height), and HW_GAIT_NEIGHBOUR_MARGIN on its own side of the bisector
 * between its neutral foot and each neighbour's. Every piece is convex, so the region is: a
 * straight foot path between two allowed points is allowed all along. Built from robot.json. */
#ifndef LEG_REGION_H
#define LEG_REGION_H

#include "leg_geometry.h"

#define REGION_MAX_PLANES 3u

typedef struct {
    vec2_t n[REGION_MAX_PLANES];  /* unit normals pointing into the region */
    float c[REGION_MAX_PLANES];   /* allowed: n . p >= c */
    uint8_t planes;
} leg_region_t;

typedef struct {
    leg_region_t leg[LEGS];
} leg_regions_t;

void leg_regions_build(leg_regions_t *r);
/* 1 when p (joint-relative) is inside the leg's region, with tolerance eps (metres) */
uint8_t leg_region_contains(const leg_regions_t *r, uint8_t leg, vec2_t p, float eps);

#define REGION_MARGINS (REGION_MAX_PLANES + 1u)
/* leg_region_contains(r, leg, p, 0) and how far inside p is of each piece (REGION_MARGINS values,
 * negative outside; only for estimates): the planes' n . p - c, then the reach's R - |p| (metres).
 * A non-finite p is outside with every margin -1. */
uint8_t leg_region_margins(const leg_regions_t *r, uint8_t leg, vec2_t p, float margin[REGION_MARGINS]);

#endif
