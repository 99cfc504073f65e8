/* Where each foot may be (joint-relative, horizontal), worked out for every probe of the gait
 * planner from where the other feet are then, instead of fixed lines:
 * - its own pieces (robot.json motor.gait): within HW_MAX_REACH of its joint; at least
 *   HW_GAIT_INNER_RADIUS from it (out from under the body, beyond its coxa link: the inside of a
 *   circle is not allowed, so the region is concave, and a path is tested where it passes closest
 *   to the joint); within HW_GAIT_COXA_HALF_ANGLE of its mount yaw (two half-planes through the
 *   joint: the leg never points at the body or a neighbour's mount);
 * - its neighbours (HW_GAIT_NEIGHBOURS): its line, joint to foot, at least HW_GAIT_LEG_CLEARANCE
 *   from each neighbour's line, the neighbour's foot where it is at the same instant (concave too,
 *   and moving: the planner tests a step's end, gait.c says why that is enough).
 * Before: a plane HW_GAIT_MIN_OUTWARD out along the mount yaw and a fixed bisector between
 * neighbouring neutral feet (2016: hard-coded lines), which held the off-axis feet of a turning
 * side step and never bound where the legs came close. */
#ifndef LEG_REGION_H
#define LEG_REGION_H

#include "leg_geometry.h"

/* the pieces' margins, metres, negative outside (only for estimates, except their signs) */
enum { RM_WEDGE_CCW, RM_WEDGE_CW, RM_REACH, RM_INNER, RM_NEIGHBOUR_A, RM_NEIGHBOUR_B, REGION_MARGINS };
#define REGION_NEIGHBOURS 2u

typedef struct {
    vec2_t wedge[2];                      /* unit normals of the half-planes through the joint, inward */
    uint8_t neighbour[REGION_NEIGHBOURS]; /* the legs of its RM_NEIGHBOUR_A and _B slots */
    uint8_t neighbours;
} leg_region_t;

typedef struct {
    leg_region_t leg[LEGS];
} leg_regions_t;

void leg_regions_build(leg_regions_t *r);

/* A foot's own pieces for its straight path a -> b (a == b: a point), its margins in
 * margin[RM_WEDGE_CCW .. RM_INNER] (the wedge and the reach at b, convex pieces that a, where the
 * foot is, already meets; the inner circle where the path passes closest to the joint). 1 when
 * all of them are >= 0. A non-finite point is outside with every margin -1. */
uint8_t leg_region_own(const leg_regions_t *r, uint8_t leg, vec2_t a, vec2_t b, float margin[REGION_MARGINS]);

/* 1 when the point p is inside the leg's own pieces, with tolerance eps (metres) */
uint8_t leg_region_contains(const leg_regions_t *r, uint8_t leg, vec2_t p, float eps);

/* How much further apart than HW_GAIT_LEG_CLEARANCE the lines (joint to foot) of legs a and b are
 * with these feet (measured from the feet: exact within 2 cm of the clearance for feet inside
 * their own pieces, more beyond); negative when closer, -HW_GAIT_LEG_CLEARANCE when they cross. */
float leg_pair_margin(uint8_t a, vec2_t foot_a, uint8_t b, vec2_t foot_b);

/* The neighbour pieces for one instant's feet, of the pairs first .. first + count - 1 of
 * HW_GAIT_NEIGHBOURS: each pair's margin into both legs' slots; 1 when each of these pairs is
 * apart. */
uint8_t leg_regions_pairs(const leg_regions_t *r, const vec2_t feet[LEGS], float margin[LEGS][REGION_MARGINS],
                          uint8_t first, uint8_t count);

/* All of it at one instant, with tolerance eps (metres): every foot inside its own pieces (as a
 * point) and every neighbour pair apart. */
uint8_t leg_regions_hold(const leg_regions_t *r, const vec2_t feet[LEGS], float eps);

#endif
