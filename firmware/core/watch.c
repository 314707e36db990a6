#include "watch.h"

#include "servo_read.h"

/* Whole ms that n bytes take on the wire at baud (10 bits a byte), rounded up. */
static uint16_t wire_ms(uint16_t n, uint32_t baud)
{
    return (uint16_t)(((uint32_t)n * 10000ul + baud - 1u) / baud);
}

/* |load| of the 2-byte load register at d (two's complement, or sign-magnitude at bit load_sign). */
static uint16_t load_magnitude(const gait_table_t *g, const uint8_t *d)
{
    uint16_t u = (g->flags & GT_FLAG_BIG_ENDIAN) ? (uint16_t)((d[0] << 8) | d[1]) : (uint16_t)(d[0] | (d[1] << 8));
    if (g->load_sign == 15)
        return (uint16_t)((int16_t)u < 0 ? -(int32_t)(int16_t)u : (int16_t)u);
    return (uint16_t)(u & ((1u << g->load_sign) - 1u));
}

/* Widen the range [*lo, *hi] to hold v. */
static void widen(int32_t *lo, int32_t *hi, int32_t v)
{
    if (v < *lo)
        *lo = v;
    if (v > *hi)
        *hi = v;
}

/* Record a fault about servo id and return it. */
static uint8_t fault(watch_t *w, uint8_t reason, uint8_t id)
{
    w->fault = reason;
    w->fault_id = id;
    return reason;
}

void watch_start(watch_t *w, const gait_table_t *g, uint32_t now_ms)
{
    uint8_t j;
    w->fault = FAULT_NONE;
    w->fault_id = 0;
    w->next = 0;
    w->next_ms = now_ms + g->period_ms;
    for (j = 0; j < GT_MAX_JOINTS; j++) {
        w->silent[j] = 0;
        w->stalling[j] = 0;
        w->stall_since[j] = 0;
    }
}

uint16_t watch_timeout_ms(const gait_table_t *g)
{
    return (uint16_t)(SERVO_ANSWER_MS + wire_ms(pkt_read_reply_bytes(g->protocol, g->watch_len), g->baud));
}

int watch_due(const watch_t *w, const gait_table_t *g, uint32_t now_ms, uint32_t next_goal_ms)
{
    /* request on the wire, the reply's timeout, +1: bus_read counts whole ticks */
    uint32_t busy = wire_ms(g->protocol == GT_PROTO_DXL2 ? 14u : 8u, g->baud) + watch_timeout_ms(g) + 1u;
    if (!g->watch || (int32_t)(now_ms - w->next_ms) < 0)
        return 0;
    return (int32_t)(next_goal_ms - now_ms) >= (int32_t)(busy + WATCH_GUARD_MS);
}

uint8_t watch_judge(watch_t *w, const gait_table_t *g, int32_t goal, const uint8_t *reply, uint16_t n,
                    uint32_t now_ms)
{
    uint8_t j = w->next, id = g->ids[w->next], error = 0;
    const uint8_t *d = pkt_read_reply(g->protocol, id, g->watch_len, reply, n, &error);
    int32_t err, present;
    uint32_t abs_err, held;
    int heavy, frozen, not_following;
    w->next = (uint8_t)((j + 1u) % g->n_joints);
    w->next_ms = now_ms + g->period_ms;
    if (!d)
        return ++w->silent[j] >= g->silent_max ? fault(w, FAULT_SILENT, id) : FAULT_NONE;
    w->silent[j] = 0;
    if (error & g->hw_mask)
        return fault(w, FAULT_HW_ERROR, id);
    present = pkt_value(g->protocol, g->flags, g->goal_size, d + g->pos_off);
    err = goal - present;
    abs_err = (uint32_t)(err < 0 ? -err : err);
    heavy = g->load_off != WATCH_NO_LOAD && load_magnitude(g, d + g->load_off) >= g->load_limit;
    if (!heavy) {
        w->stalling[j] = 0;
        return FAULT_NONE;
    }
    if (!w->stalling[j]) {
        w->stalling[j] = 1;
        w->stall_since[j] = now_ms;
        w->pos_lo[j] = w->pos_hi[j] = present;
        w->goal_lo[j] = w->goal_hi[j] = goal;
        w->err_min[j] = abs_err;
        return FAULT_NONE;
    }
    widen(&w->pos_lo[j], &w->pos_hi[j], present);
    widen(&w->goal_lo[j], &w->goal_hi[j], goal);
    if (abs_err < w->err_min[j])
        w->err_min[j] = abs_err;
    held = (uint32_t)(now_ms - w->stall_since[j]);
    frozen = (uint32_t)(w->pos_hi[j] - w->pos_lo[j]) < g->pos_err;
    not_following = frozen && ((uint32_t)(w->goal_hi[j] - w->goal_lo[j]) >= g->pos_err || w->err_min[j] > g->pos_err);
    if (held > g->stall_ms && not_following)
        return fault(w, FAULT_STALL, id);
    if (held > (uint32_t)WATCH_OVERLOAD_FACTOR * g->stall_ms)
        return fault(w, FAULT_OVERLOAD, id);
    return FAULT_NONE;
}
