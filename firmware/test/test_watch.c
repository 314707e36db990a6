/* The fault watch over the fake board's servos (X-series control tables that take every goal,
 * can be stuck, loaded, mute or report a hardware alert): the reads stay off the pose schedule,
 * and a hardware error, a stall and a silent servo each stop playback with the stand pose,
 * torque off a second later and the reason in the status reply. */
#include "check.h"
#include "fake_board.h"

#include "bytes.h"
#include "crc16.h"

#define POSE_MS 200
#define N 4

static fake_t F;
static app_t A;
static gait_table_t T;

/* A 4-servo XL430 table with the watch: read 126..135 (load, velocity, position) every 10 ms. */
static void make_table(int watch)
{
    uint8_t p, j;
    memset(&T, 0, sizeof T);
    T.protocol = GT_PROTO_DXL2; T.goal_size = 4; T.goal_addr = 116; T.torque_addr = 64;
    T.present_addr = GT_NO_REGISTER; T.pose_ms = POSE_MS; T.baud = 1000000ul;
    T.n_joints = N; T.n_poses = 4;
    for (j = 0; j < N; j++) {
        T.ids[j] = (uint8_t)(j + 1);
        T.stand[j] = 2048;
        for (p = 0; p < 4; p++)
            T.ticks[p][j] = 2048 + 300 * (p % 2 ? 1 : -1) + 10 * j;
    }
    T.watch = (uint8_t)watch; T.watch_addr = 126; T.watch_len = 10; T.pos_off = 6; T.load_off = 0;
    T.load_sign = 15; T.load_limit = 900; T.pos_err = 100; T.stall_ms = 500; T.silent_max = 3;
    T.period_ms = 10; T.hw_mask = 0x80;
}

/* Store the table and power the board on: it plays the gait by itself. */
static void boot(void)
{
    uint8_t buf[GT_MAX_BYTES];
    uint16_t n = gt_serialise(&T, buf, sizeof buf);
    store_info_t none = {STORE_NONE, 1, 0, 0};
    fake_init(&F);
    CHECK(n > 0);
    CHECK(store_save(&F.board.storage, &none, buf, n));
    F.answer_reads = 1;
    F.follow = 1;
    app_init(&A, &F.board, 0);
    app_poll(&A, 0);
}

/* Advance ms by ms, polling; a silent read costs the fake its whole timeout (see mute_costs). */
static void run_until(uint32_t t)
{
    while (F.now_ms < t) {
        F.now_ms++;
        app_poll(&A, F.now_ms);
    }
}

static int is_goal_packet(size_t k) { return F.packet[k][7] == 0x83 && F.packet[k][8] == 116; }

/* The status reply's fault and fault_id, asked for over the link. */
static void status_fault(uint8_t *fault, uint8_t *id)
{
    uint8_t frame[LINK_MAX_FRAME];
    uint8_t n, k;
    size_t start;
    link_parser_t lp;
    n = link_encode(0, CMD_HELLO, 0, 0, frame);
    for (k = 0; k < n; k++)
        app_host_byte(&A, frame[k], F.now_ms);
    start = F.host_len;
    n = link_encode(1, CMD_STATUS, 0, 0, frame);
    for (k = 0; k < n; k++)
        app_host_byte(&A, frame[k], F.now_ms);
    link_init(&lp);
    *fault = *id = 0xEE;
    for (; start < F.host_len; start++)
        if (link_feed(&lp, F.host[start], F.now_ms) == LINK_FRAME && lp.frame.cmd == (CMD_STATUS | LINK_REPLY_BIT)) {
            CHECK_EQ(lp.frame.len, 1 + APP_STATUS_BYTES);
            *fault = lp.frame.payload[1 + ST_FAULT];
            *id = lp.frame.payload[1 + ST_FAULT_ID];
        }
}

/* Goal packets sent (torque packets are shorter, reads 14 bytes), each checked on its tick. */
static long poses_on_time(void)
{
    size_t k;
    long poses = 0;
    for (k = 0; k < F.packets && k < FAKE_MAX_PACKETS; k++)
        if (F.packet_len[k] == 14 + 5 * N) {
            CHECK_EQ((F.packet_ms[k] - F.packet_ms[1]) % POSE_MS, 0);
            poses++;
        }
    return poses;
}

/* Healthy servos: no fault in 10 s, at most one read every period_ms, every pose on its tick. */
static void test_healthy_servos_play_on(void)
{
    uint8_t fault, id;
    make_table(1);
    boot();
    run_until(10000);
    CHECK(A.player.playing);
    CHECK_EQ(A.watch.fault, FAULT_NONE);
    CHECK(F.reads > 10000 / 10 / 2);
    CHECK(F.reads <= 10000 / 10);
    CHECK_EQ(poses_on_time(), 10000 / POSE_MS);
    status_fault(&fault, &id);
    CHECK_EQ(fault, FAULT_NONE);
}

/* Without the watch block the board reads nothing while it plays. */
static void test_no_watch_block_no_reads(void)
{
    make_table(0);
    boot();
    run_until(3000);
    CHECK_EQ(F.reads, 0);
    CHECK(A.player.playing);
}

/* After a fault (packets from index first on): the stand pose right after the read that found
 * it, torque off WATCH_STAND_MS later, then nothing more. */
static void check_stop_after(size_t first)
{
    size_t k, stand = 0, off = 0;
    uint8_t want[PKT_MAX_BYTES];
    uint16_t n = pkt_sync_write(T.protocol, 0, 116, 4, T.ids, T.stand, N, want, sizeof want);
    for (k = first; k < F.packets && k < FAKE_KEPT; k++) {
        if (F.packet[k][7] == 0x83 && F.packet[k][8] == 64)
            off = k;
        else if (is_goal_packet(k))
            stand = k;
    }
    CHECK(stand > first);
    CHECK(off > stand);
    CHECK_EQ(off + 1, F.packets); /* nothing after the torque off */
    CHECK_EQ(F.packet_len[stand], n);
    CHECK_MEM(F.packet[stand], want, n, "stand pose");
    CHECK(F.packet_len[stand - 1] == 14 && F.packet_ms[stand - 1] == F.packet_ms[stand]); /* right after a read */
    CHECK_EQ(F.packet[off][13], 0); /* torque off, servo 1 */
    CHECK_EQ(F.packet_ms[off] - F.packet_ms[stand], WATCH_STAND_MS);
}

static void test_hardware_error_stops(void)
{
    uint8_t fault, id;
    size_t from;
    make_table(1);
    boot();
    run_until(1000);
    F.error[3] = 0x80; /* servo 3 raises its hardware alert */
    from = F.packets;
    run_until(1100);
    CHECK_EQ(A.watch.fault, FAULT_HW_ERROR);
    CHECK_EQ(A.watch.fault_id, 3);
    CHECK(!A.player.playing);
    run_until(4000);
    CHECK(F.packets < FAKE_KEPT);
    check_stop_after(from);
    status_fault(&fault, &id);
    CHECK_EQ(fault, FAULT_HW_ERROR);
    CHECK_EQ(id, 3);
    /* play again: the fault is cleared and the gait runs */
    F.error[3] = 0;
    {
        uint8_t frame[LINK_MAX_FRAME];
        uint8_t n = link_encode(2, CMD_PLAY, 0, 0, frame), k;
        for (k = 0; k < n; k++)
            app_host_byte(&A, frame[k], F.now_ms);
    }
    run_until(5000);
    CHECK(A.player.playing);
    CHECK_EQ(A.watch.fault, FAULT_NONE);
}

/* Stuck far from the goal at near-limit load: a stall after stall_ms, not before. */
static void test_stall_stops_after_the_timeout(void)
{
    make_table(1);
    boot();
    run_until(1000);
    F.stuck[2] = 1;
    F.present[2] = 2048 + 1000; /* far from every pose */
    F.load[2] = -950;           /* two's complement: |load| counts */
    run_until(1000 + T.stall_ms);
    CHECK_EQ(A.watch.fault, FAULT_NONE);
    CHECK(A.player.playing);
    run_until(1000 + T.stall_ms + 200);
    CHECK_EQ(A.watch.fault, FAULT_STALL);
    CHECK_EQ(A.watch.fault_id, 2);
    CHECK(!A.player.playing);
}

/* Far from the goal but lightly loaded (slow): no stall; loaded at the limit on its goal (following
 * it): no stall, but an overload after WATCH_OVERLOAD_FACTOR x stall_ms. */
static void test_far_or_loaded_alone_is_no_stall(void)
{
    make_table(1);
    boot();
    F.stuck[2] = 1;
    F.present[2] = 2048 + 1000;
    F.load[2] = 500;
    run_until(6000);
    CHECK_EQ(A.watch.fault, FAULT_NONE);
    CHECK(A.player.playing);
    F.load[1] = 990;
    run_until(6000 + T.stall_ms + 200);
    CHECK_EQ(A.watch.fault, FAULT_NONE);
    run_until(6000 + WATCH_OVERLOAD_FACTOR * T.stall_ms + 200);
    CHECK_EQ(A.watch.fault, FAULT_OVERLOAD);
    CHECK_EQ(A.watch.fault_id, 1);
    CHECK(!A.player.playing);
}

/* A horn frozen between its goals, never pos_err from either (the old rule, "far for stall_ms",
 * never fired), at full load: the goals moved, the horn did not: a stall (issue 26). */
static void test_goals_passing_near_a_frozen_horn_stall(void)
{
    make_table(1);
    T.pos_err = 350; /* the goals sit 300 ticks either side of the frozen horn */
    boot();
    run_until(1000);
    F.stuck[2] = 1;
    F.present[2] = 2048 + 10; /* servo 2 is joint 1: goals 2048 + 10 ± 300 */
    F.load[2] = 950;
    run_until(1000 + T.stall_ms + 200);
    CHECK_EQ(A.watch.fault, FAULT_STALL);
    CHECK_EQ(A.watch.fault_id, 2);
    CHECK(!A.player.playing);
}

static void test_silent_servo_stops(void)
{
    make_table(1);
    boot();
    run_until(1000);
    F.mute[4] = 1;
    run_until(1000 + 3 * N * 10 + 2 * POSE_MS);
    CHECK_EQ(A.watch.fault, FAULT_SILENT);
    CHECK_EQ(A.watch.fault_id, 4);
    CHECK(!A.player.playing);
}

/* Two silent reads in a row, then a good one: the count starts again, no fault. */
static void test_two_silences_are_forgiven(void)
{
    int i;
    make_table(1);
    boot();
    for (i = 0; i < 60; i++) {
        long before = F.reads;
        F.mute[4] = (uint8_t)(i % 3 != 2); /* mute for two reads of servo 4 in three */
        while (F.reads < before + N)
            run_until(F.now_ms + 1);
    }
    CHECK_EQ(A.watch.fault, FAULT_NONE);
    CHECK(A.player.playing);
    CHECK(poses_on_time() > 5); /* each silence cost a whole timeout, yet no pose went out late */
}

/* The table refuses an impossible watch block. */
static void test_bad_watch_blocks_are_refused(void)
{
    uint8_t buf[GT_MAX_BYTES];
    gait_table_t out;
    uint16_t n;
    make_table(1);
    n = gt_serialise(&T, buf, sizeof buf);
    CHECK_EQ(n, gt_size(N, 4) + gt_watch_size(N));
    CHECK_EQ(gt_parse(buf, n, &out), GT_OK);
    CHECK_EQ(out.watch, 1);
    CHECK_EQ(out.stand[3], 2048);
    T.pos_off = 8; /* a 4-byte position past the 10-byte read */
    n = gt_serialise(&T, buf, sizeof buf);
    CHECK_EQ(gt_parse(buf, n, &out), GT_ERR_WATCH);
    make_table(1);
    T.silent_max = 0;
    n = gt_serialise(&T, buf, sizeof buf);
    CHECK_EQ(gt_parse(buf, n, &out), GT_ERR_WATCH);
    CHECK_EQ(gt_parse(buf, (uint16_t)(n - 1), &out), GT_ERR_LENGTH);
}

int main(void)
{
    test_healthy_servos_play_on();
    test_no_watch_block_no_reads();
    test_hardware_error_stops();
    test_stall_stops_after_the_timeout();
    test_far_or_loaded_alone_is_no_stall();
    test_goals_passing_near_a_frozen_horn_stall();
    test_silent_servo_stops();
    test_two_silences_are_forgiven();
    test_bad_watch_blocks_are_refused();
    return check_report("test_watch");
}
