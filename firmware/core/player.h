/* The player: pose i of the table goes out at start + ramp + i x pose_ms on a 1 ms tick
 * counter, the last pose followed by the first, forever, with no drift: each switch time is
 * the previous switch time plus pose_ms exactly, never "now + pose_ms".
 *
 * Ramp (our reading of "a ramp from the present pose on start"): when the caller knows the
 * present pose and the table has ramp_ms > 0, the goals move linearly from the present pose
 * to pose 0 in steps of PLAYER_RAMP_STEP_MS, then the gait starts at start + ramp_ms.
 * A late poll sends only the pose now in force: no burst of missed poses. */
#ifndef GB_PLAYER_H
#define GB_PLAYER_H

#include <stdint.h>

#include "gait_table.h"

#define PLAYER_RAMP_STEP_MS 20

typedef struct {
    const gait_table_t *gait;
    uint8_t playing;
    uint8_t ramping;
    uint8_t pose;          /* pose last sent (valid once switches > 0) */
    uint32_t next_ms;      /* tick time of the next pose switch */
    uint32_t switches;     /* poses sent since start */
    uint16_t ramp_step;    /* ramp steps sent */
    uint16_t ramp_steps;   /* ramp steps in all */
    uint32_t ramp_start_ms;
    int32_t from[GT_MAX_JOINTS];
    int32_t ready[GT_MAX_JOINTS]; /* goals of ramp step ready_step, computed ahead */
    uint16_t ready_step;          /* 0: none ready */
} player_t;

/* Start playing gait at tick now_ms; present: the pose the servos hold now (n_joints ticks), or
 * NULL when the bus cannot read it (no ramp). The first goals are due at now_ms. */
void player_start(player_t *pl, const gait_table_t *gait, uint32_t now_ms, const int32_t *present);

/* Stop: no further goals. */
void player_stop(player_t *pl);

/* If goals are due at now_ms, write them to goals[0..n_joints) and return 1; else 0.
 * *pose_out: the pose index, or 0xFF for a ramp step. */
int player_poll(player_t *pl, uint32_t now_ms, int32_t *goals, uint8_t *pose_out);

/* Work out the next ramp step's goals now (call after sending), so that when it is due only a
 * copy stands between the tick and the packet. Optional: player_poll computes what is not ready. */
void player_prepare(player_t *pl);

#endif
