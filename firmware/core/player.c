#include "player.h"

/* True when tick time a is at or after b (wrap-safe over the 49-day counter). */
static int reached(uint32_t now, uint32_t when)
{
    return (int32_t)(now - when) >= 0;
}

void player_start(player_t *pl, const gait_table_t *gait, uint32_t now_ms, const int32_t *present)
{
    uint8_t j;
    pl->gait = gait;
    pl->playing = 1;
    pl->pose = 0;
    pl->switches = 0;
    pl->ramp_step = 0;
    pl->ramp_steps = 0;
    pl->ramping = 0;
    pl->ramp_start_ms = now_ms;
    pl->next_ms = now_ms;
    pl->ready_step = 0;
    if (present && gait->ramp_ms >= PLAYER_RAMP_STEP_MS) {
        for (j = 0; j < gait->n_joints; j++)
            pl->from[j] = present[j];
        pl->ramping = 1;
        pl->ramp_steps = (uint16_t)(gait->ramp_ms / PLAYER_RAMP_STEP_MS);
        pl->next_ms = now_ms + PLAYER_RAMP_STEP_MS;
    }
}

void player_stop(player_t *pl)
{
    pl->playing = 0;
    pl->ramping = 0;
}

/* Ramp step s of n: from + (to - from) * s / n, rounded toward zero. 32-bit when it cannot
 * overflow (|to - from| < 2^19, s < 2^12: every real gait; 64-bit division costs an AVR ~1000
 * cycles a joint), 64-bit otherwise. */
static void ramp_goals(const player_t *pl, uint16_t s, int32_t *goals)
{
    uint8_t j;
    for (j = 0; j < pl->gait->n_joints; j++) {
        int32_t a = pl->from[j], b = pl->gait->ticks[0][j];
        int32_t lim = (int32_t)1 << 19;
        if (a > -lim && a < lim && b > -lim && b < lim && pl->ramp_steps < 4096u)
            goals[j] = a + (b - a) * (int32_t)s / (int32_t)pl->ramp_steps;
        else
            goals[j] = (int32_t)((int64_t)a + ((int64_t)b - a) * s / pl->ramp_steps);
    }
}

int player_poll(player_t *pl, uint32_t now_ms, int32_t *goals, uint8_t *pose_out)
{
    const gait_table_t *g = pl->gait;
    uint8_t j;
    if (!pl->playing || !reached(now_ms, pl->next_ms))
        return 0;
    if (pl->ramping) {
        uint16_t s = (uint16_t)((now_ms - pl->ramp_start_ms) / PLAYER_RAMP_STEP_MS);
        if (s < pl->ramp_steps) {
            pl->ramp_step = s;
            if (pl->ready_step == s) {
                for (j = 0; j < g->n_joints; j++)
                    goals[j] = pl->ready[j];
            } else {
                ramp_goals(pl, s, goals);
            }
            pl->ready_step = 0;
            pl->next_ms = pl->ramp_start_ms + (uint32_t)(s + 1u) * PLAYER_RAMP_STEP_MS;
            *pose_out = 0xFF;
            return 1;
        }
        /* The ramp's last step is pose 0 itself, sent on the gait's schedule. */
        pl->ramping = 0;
        pl->next_ms = pl->ramp_start_ms + (uint32_t)pl->ramp_steps * PLAYER_RAMP_STEP_MS;
    }
    /* Skip switches missed by a late poll; keep the schedule's phase. */
    while (reached(now_ms, pl->next_ms + g->pose_ms)) {
        pl->next_ms += g->pose_ms;
        pl->switches++;
    }
    pl->pose = (uint8_t)(pl->switches % g->n_poses);
    for (j = 0; j < g->n_joints; j++)
        goals[j] = g->ticks[pl->pose][j];
    pl->switches++;
    pl->next_ms += g->pose_ms;
    *pose_out = pl->pose;
    return 1;
}

void player_prepare(player_t *pl)
{
    uint16_t s;
    if (!pl->playing || !pl->ramping)
        return;
    s = (uint16_t)((pl->next_ms - pl->ramp_start_ms) / PLAYER_RAMP_STEP_MS);
    if (s >= 1 && s < pl->ramp_steps && pl->ready_step != s) {
        ramp_goals(pl, s, pl->ready);
        pl->ready_step = s;
    }
}
