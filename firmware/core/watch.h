/* The fault watch: during playback the board reads one servo at a time, in turn, at most once
 * every period_ms (the table's watch block, gait_table.h), and judges each reply:
 *   - a status-packet error bit of hw_mask set: a hardware error (FAULT_HW_ERROR);
 *   - |load| >= load_limit at every read of that servo for longer than stall_ms while its horn did
 *     not follow its goal: over that stretch the present position moved less than pos_err
 *     although the goal moved pos_err or more, or the goal held and |goal - present| stayed above
 *     pos_err: a stall (FAULT_STALL; the rule of gaitbot/protections.py, so goals that pass near
 *     a frozen horn cannot hide it);
 *   - |load| >= load_limit for longer than WATCH_OVERLOAD_FACTOR x stall_ms, moving or not: an
 *     overload (FAULT_OVERLOAD);
 *   - silent_max reads in a row without a good reply: a silent servo (FAULT_SILENT).
 * A read starts only when it ends (request on the wire + the reply's timeout) at least
 * WATCH_GUARD_MS before the next goals are due, so the watch never delays a pose switch.
 * The caller stops on a fault (app.c: stand pose, then torque off). */
#ifndef GB_WATCH_H
#define GB_WATCH_H

#include <stdint.h>

#include "gait_table.h"

/* How long a servo has to answer a read, beyond the reply's own time on the wire. */
#define SERVO_ANSWER_MS 5

typedef struct {
    uint8_t fault;       /* enum fault_reason of the last stop, FAULT_NONE if none */
    uint8_t fault_id;    /* the servo it is about */
    uint8_t next;        /* joint read next */
    uint32_t next_ms;    /* earliest tick of the next read */
    uint8_t silent[GT_MAX_JOINTS];       /* reads in a row without a good reply */
    uint8_t stalling[GT_MAX_JOINTS];     /* loaded at the limit since stall_since */
    uint32_t stall_since[GT_MAX_JOINTS]; /* tick of the first such read */
    int32_t pos_lo[GT_MAX_JOINTS], pos_hi[GT_MAX_JOINTS];   /* present position's range since then */
    int32_t goal_lo[GT_MAX_JOINTS], goal_hi[GT_MAX_JOINTS]; /* the goal's range since then */
    uint32_t err_min[GT_MAX_JOINTS];                        /* least |goal - present| since then */
} watch_t;

/* Forget the counts and the last fault; the first read is due period_ms after now_ms. */
void watch_start(watch_t *w, const gait_table_t *g, uint32_t now_ms);

/* How long to wait for the reply to a watch read (its wire time + SERVO_ANSWER_MS), ms. */
uint16_t watch_timeout_ms(const gait_table_t *g);

/* 1 when a read should start at now_ms: the table watches, one is due, and it ends at least
 * WATCH_GUARD_MS before next_goal_ms. */
int watch_due(const watch_t *w, const gait_table_t *g, uint32_t now_ms, uint32_t next_goal_ms);

/* Judge the reply (n bytes; 0: none came) of the joint w->next, whose last goal was goal, read
 * at now_ms; moves on to the next joint. Returns FAULT_NONE or the fault (w->fault, fault_id set). */
uint8_t watch_judge(watch_t *w, const gait_table_t *g, int32_t goal, const uint8_t *reply, uint16_t n,
                    uint32_t now_ms);

#endif
