/* The player's schedule: pose i at start + i x pose_ms, no drift, late polls, stop, ramp. */
#include "check.h"

#include "player.h"

static gait_table_t table(uint8_t poses, uint16_t pose_ms, uint16_t ramp_ms)
{
    gait_table_t t;
    uint8_t p, j;
    memset(&t, 0, sizeof t);
    t.protocol = GT_PROTO_DXL2;
    t.n_joints = 3;
    t.n_poses = poses;
    t.goal_size = 4;
    t.goal_addr = 116;
    t.pose_ms = pose_ms;
    t.ramp_ms = ramp_ms;
    t.baud = 1000000;
    for (j = 0; j < 3; j++)
        t.ids[j] = (uint8_t)(j + 1);
    for (p = 0; p < poses; p++)
        for (j = 0; j < 3; j++)
            t.ticks[p][j] = 1000 * p + j;
    return t;
}

/* Polled every ms for 10 minutes: every switch exactly on schedule, poses in order. */
static void test_no_drift(void)
{
    gait_table_t t = table(8, 333, 0);
    player_t pl;
    int32_t goals[GT_MAX_JOINTS];
    uint8_t pose;
    uint32_t now, start = 4242, n = 0, bad_time = 0, bad_pose = 0;
    player_start(&pl, &t, start, 0);
    for (now = start; now < start + 600000u; now++) {
        if (player_poll(&pl, now, goals, &pose)) {
            if (now != start + n * 333u) bad_time++;
            if (pose != n % 8 || goals[2] != (int32_t)(1000 * (n % 8) + 2)) bad_pose++;
            n++;
        }
    }
    CHECK_EQ(bad_time, 0);
    CHECK_EQ(bad_pose, 0);
    CHECK_EQ(n, 600000u / 333u + 1u);
    CHECK_EQ(pl.switches, n);
}

/* A poll 1.5 periods late sends only the pose in force, and the phase is kept. */
static void test_late_poll(void)
{
    gait_table_t t = table(4, 100, 0);
    player_t pl;
    int32_t goals[GT_MAX_JOINTS];
    uint8_t pose;
    player_start(&pl, &t, 0, 0);
    CHECK(player_poll(&pl, 0, goals, &pose));
    CHECK_EQ(pose, 0);
    CHECK(!player_poll(&pl, 99, goals, &pose));
    CHECK(player_poll(&pl, 250, goals, &pose)); /* poses 1 (100) and 2 (200) due: send 2 only */
    CHECK_EQ(pose, 2);
    CHECK(!player_poll(&pl, 251, goals, &pose));
    CHECK(!player_poll(&pl, 299, goals, &pose));
    CHECK(player_poll(&pl, 300, goals, &pose));
    CHECK_EQ(pose, 3);
    CHECK(player_poll(&pl, 400, goals, &pose));
    CHECK_EQ(pose, 0);
}

/* The tick counter wraps after 49 days: the schedule does not notice. */
static void test_wrap(void)
{
    gait_table_t t = table(2, 50, 0);
    player_t pl;
    int32_t goals[GT_MAX_JOINTS];
    uint8_t pose;
    uint32_t start = 0xFFFFFF00u, now, n = 0, bad = 0;
    player_start(&pl, &t, start, 0);
    for (now = start; now != 0x00000200u; now++)
        if (player_poll(&pl, now, goals, &pose)) {
            if (now != start + n * 50u) bad++;
            n++;
        }
    CHECK_EQ(bad, 0);
    CHECK_EQ(n, (0x200u + 0x100u + 49u) / 50u);
}

static void test_stop(void)
{
    gait_table_t t = table(2, 50, 0);
    player_t pl;
    int32_t goals[GT_MAX_JOINTS];
    uint8_t pose;
    player_start(&pl, &t, 10, 0);
    CHECK(player_poll(&pl, 10, goals, &pose));
    player_stop(&pl);
    CHECK(!player_poll(&pl, 60, goals, &pose));
    CHECK(!player_poll(&pl, 1000, goals, &pose));
}

/* Ramp: linear from the present pose to pose 0 in 20 ms steps, then the gait on time. */
static void test_ramp(void)
{
    gait_table_t t = table(2, 100, 100);
    player_t pl;
    int32_t goals[GT_MAX_JOINTS], present[3] = {5000, 0, -500};
    uint8_t pose;
    uint32_t now, steps = 0, first_pose_ms = 0;
    int32_t last0 = present[0];
    int monotone = 1;
    player_start(&pl, &t, 0, present);
    for (now = 0; now <= 300; now++) {
        if (!player_poll(&pl, now, goals, &pose))
            continue;
        if (pose == 0xFF) {
            steps++;
            CHECK_EQ(now % PLAYER_RAMP_STEP_MS, 0);
            if (goals[0] > last0) monotone = 0;
            last0 = goals[0];
        } else if (!first_pose_ms) {
            first_pose_ms = now;
            CHECK_EQ(pose, 0);
            CHECK_EQ(goals[0], 0);
            CHECK_EQ(goals[2], 2);
        }
    }
    CHECK_EQ(steps, 4);             /* 20, 40, 60, 80 ms: 4 of 5 steps, the 5th is pose 0 */
    /* computed ahead with player_prepare: the same goals */
    {
        player_t a, b2;
        int32_t ga[GT_MAX_JOINTS], gb[GT_MAX_JOINTS];
        uint8_t pa, pb;
        int same_goals = 1;
        player_start(&a, &t, 0, present);
        player_start(&b2, &t, 0, present);
        player_prepare(&b2);
        for (now = 0; now <= 300; now++) {
            int ra = player_poll(&a, now, ga, &pa), rb = player_poll(&b2, now, gb, &pb);
            if (ra != rb || (ra && (pa != pb || memcmp(ga, gb, sizeof ga) != 0)))
                same_goals = 0;
            if (rb)
                player_prepare(&b2);
        }
        CHECK(same_goals);
    }
    CHECK_EQ(first_pose_ms, 100);
    CHECK(monotone);
    /* step 1 of 5 from 5000 to 0 */
    player_start(&pl, &t, 0, present);
    CHECK(!player_poll(&pl, 0, goals, &pose));
    CHECK(player_poll(&pl, 20, goals, &pose));
    CHECK_EQ(goals[0], 4000);
    CHECK_EQ(goals[2], -500 + (502 * 1) / 5);
    /* no present pose: no ramp, pose 0 at once */
    player_start(&pl, &t, 0, 0);
    CHECK(player_poll(&pl, 0, goals, &pose));
    CHECK_EQ(pose, 0);
}

int main(void)
{
    test_no_drift();
    test_late_poll();
    test_wrap();
    test_stop();
    test_ramp();
    return check_report("test_player");
}
