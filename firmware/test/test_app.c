/* The board application over a fake board: every command, every refusal, sequence rules,
 * power-on playback, and a random-frames fuzz (no crash, no state change from a bad frame). */
#include <stdlib.h>

#include "check.h"
#include "fake_board.h"

#include "bytes.h"
#include "crc16.h"

static fake_t F;
static app_t A;
static uint8_t seq;

/* Feed bytes one per 0 ms; the board is polled after each. */
static void feed(const uint8_t *b, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        app_host_byte(&A, b[i], F.now_ms);
        app_poll(&A, F.now_ms);
    }
}

/* Advance time ms by ms, polling. */
static void run_ms(uint32_t ms)
{
    while (ms--) {
        F.now_ms++;
        app_poll(&A, F.now_ms);
    }
}

/* The last reply frame the board sent: its cmd, reason and data. */
typedef struct { int ok; uint8_t seq, cmd, reason, len; uint8_t data[LINK_MAX_PAYLOAD]; } reply_t;

static reply_t last_reply(void)
{
    reply_t r;
    link_parser_t lp;
    size_t i;
    memset(&r, 0, sizeof r);
    link_init(&lp);
    for (i = 0; i < F.host_len; i++)
        if (link_feed(&lp, F.host[i], 0) == LINK_FRAME) {
            r.ok = 1;
            r.seq = lp.frame.seq;
            r.cmd = lp.frame.cmd;
            r.reason = lp.frame.len ? lp.frame.payload[0] : 0xEE;
            r.len = (uint8_t)(lp.frame.len ? lp.frame.len - 1 : 0);
            memcpy(r.data, lp.frame.payload + 1, r.len);
        }
    return r;
}

static reply_t send_seq(uint8_t s, uint8_t cmd, const uint8_t *payload, uint8_t n)
{
    uint8_t frame[LINK_MAX_FRAME];
    uint8_t len = link_encode(s, cmd, payload, n, frame);
    F.host_len = 0;
    feed(frame, len);
    return last_reply();
}

static reply_t send(uint8_t cmd, const uint8_t *payload, uint8_t n)
{
    return send_seq(++seq, cmd, payload, n);
}

static uint16_t make_table(uint8_t *buf, int32_t base, uint16_t pose_ms)
{
    gait_table_t t;
    uint8_t p, j;
    memset(&t, 0, sizeof t);
    t.protocol = GT_PROTO_DXL2;
    t.n_joints = 12;
    t.n_poses = 8;
    t.goal_size = 4;
    t.goal_addr = 116;
    t.pose_ms = pose_ms;
    t.baud = 1000000;
    t.torque_addr = 64;
    t.present_addr = 132;
    for (j = 0; j < 12; j++)
        t.ids[j] = (uint8_t)(j + 1);
    for (p = 0; p < 8; p++)
        for (j = 0; j < 12; j++)
            t.ticks[p][j] = base + 10 * p + j;
    return gt_serialise(&t, buf, GT_MAX_BYTES);
}

static int upload(const uint8_t *buf, uint16_t n)
{
    uint8_t p[LINK_MAX_PAYLOAD];
    uint16_t off;
    reply_t r;
    put_u16le(p, n);
    if (send(CMD_UPLOAD_BEGIN, p, 2).reason != R_OK)
        return 0;
    for (off = 0; off < n; off = (uint16_t)(off + LINK_CHUNK_MAX)) {
        uint16_t k = (uint16_t)(n - off < LINK_CHUNK_MAX ? n - off : LINK_CHUNK_MAX);
        put_u16le(p, off);
        memcpy(p + 2, buf + off, k);
        if (send(CMD_UPLOAD_CHUNK, p, (uint8_t)(k + 2)).reason != R_OK)
            return 0;
    }
    put_u16le(p, crc16_update(0, buf, n));
    r = send(CMD_COMMIT, p, 2);
    return r.reason == R_OK;
}

static void boot(void)
{
    app_init(&A, &F.board, F.now_ms);
    seq = 0;
}

static void hello(void)
{
    reply_t r = send_seq(seq = 0, CMD_HELLO, 0, 0);
    CHECK(r.ok);
    CHECK_EQ(r.reason, R_OK);
}

static void test_hello_and_empty_board(void)
{
    reply_t r;
    fake_init(&F);
    boot();
    r = send(CMD_STATUS, 0, 0);
    CHECK_EQ(r.reason, R_NOT_SYNCED);
    hello();
    r = last_reply();
    CHECK_EQ(r.cmd, CMD_HELLO | LINK_REPLY_BIT);
    CHECK_EQ(r.data[0], LINK_PROTOCOL_VERSION);
    CHECK_EQ(r.data[4], GT_MAX_JOINTS);
    CHECK_EQ(r.data[5], GT_MAX_POSES);
    CHECK_EQ(get_u16le(r.data + 6), GT_MAX_BYTES);
    CHECK_EQ(r.data[9], 9);
    CHECK_MEM(r.data + 10, "host-test", 9, "board name");
    r = send(CMD_STATUS, 0, 0);
    CHECK_EQ(r.reason, R_OK);
    CHECK_EQ(r.len, APP_STATUS_BYTES);
    CHECK_EQ(r.data[0], APP_IDLE);
    CHECK_EQ(r.data[1], STORE_NONE);
    CHECK_EQ(send(CMD_PLAY, 0, 0).reason, R_NO_GAIT);
    run_ms(1000);
    CHECK_EQ(F.packets, 0);
}

static void test_upload_commit_play_reboot(void)
{
    uint8_t t[GT_MAX_BYTES];
    uint16_t n = make_table(t, 1000, 100);
    reply_t r;
    size_t i;
    fake_init(&F);
    boot();
    hello();
    CHECK(upload(t, n));
    r = last_reply();
    CHECK_EQ(get_u16le(r.data), crc16_update(0, t, n));
    r = send(CMD_STATUS, 0, 0);
    CHECK_EQ(r.data[0], APP_IDLE); /* committed, not yet playing */
    CHECK_EQ(r.data[1], STORE_OK);
    CHECK_EQ(r.data[4], 12);
    CHECK_EQ(get_u16le(r.data + 6), 100);
    CHECK_EQ(send(CMD_PLAY, 0, 0).reason, R_OK);
    CHECK_EQ(F.baud, 1000000);
    run_ms(1002);
    CHECK_EQ(F.packets, 12); /* torque on, then poses at 1, 101, ..., 1001 ms */
    CHECK_EQ(F.packet_len[0], 14 + 2 * 12);     /* a 1-byte sync write to 12 servos */
    CHECK_EQ(F.packet[0][8], 64);               /* at the torque-enable register */
    CHECK_EQ(F.packet[0][12], 1);               /* servo 1: on */
    CHECK_EQ(F.packet_ms[1], F.packet_ms[0] + 1); /* pose 0 on the next tick */
    for (i = 2; i < F.packets; i++)
        CHECK_EQ(F.packet_ms[i] - F.packet_ms[1], 100 * (i - 1));
    CHECK_EQ(send(CMD_STOP, 0, 0).reason, R_OK);
    run_ms(500);
    CHECK_EQ(F.packets, 12);
    /* power off and on: the gait plays by itself */
    F.packets = 0;
    boot();
    run_ms(250);
    CHECK_EQ(F.packets, 4);
    hello();
    r = send(CMD_STATUS, 0, 0);
    CHECK_EQ(r.data[0], APP_PLAYING);
    CHECK_EQ(r.data[1], STORE_OK);
    CHECK_EQ(get_u32le(r.data + 24), 4);
}

/* Snapshot of everything a refused frame must leave alone. */
typedef struct {
    uint8_t eeprom[FAKE_EEPROM];
    uint16_t staged, total;
    uint8_t playing, synced, last_seq, store_state;
    uint8_t staging[GT_MAX_BYTES];
} snap_t;

static void snap(snap_t *s)
{
    memcpy(s->eeprom, F.eeprom, sizeof s->eeprom);
    s->staged = A.staged;
    s->total = A.stage_total;
    s->playing = A.player.playing;
    s->synced = A.synced;
    s->last_seq = A.last_seq;
    s->store_state = A.store.state;
    memcpy(s->staging, A.staging, sizeof s->staging);
}

static int same(const snap_t *s)
{
    return memcmp(s->eeprom, F.eeprom, sizeof s->eeprom) == 0 && s->staged == A.staged &&
           s->total == A.stage_total && s->playing == A.player.playing && s->synced == A.synced &&
           s->last_seq == A.last_seq && s->store_state == A.store.state &&
           memcmp(s->staging, A.staging, sizeof s->staging) == 0;
}

static void test_refusals(void)
{
    uint8_t t[GT_MAX_BYTES], u[GT_MAX_BYTES], p[LINK_MAX_PAYLOAD], frame[LINK_MAX_FRAME];
    uint16_t n = make_table(t, 1000, 100);
    snap_t s;
    reply_t r;
    uint8_t len;
    fake_init(&F);
    boot();
    hello();
    CHECK(upload(t, n));
    CHECK_EQ(send(CMD_PLAY, 0, 0).reason, R_OK);
    make_table(u, 3000, 100);

    /* bad CRC: NAK, nothing changes */
    put_u16le(p, n);
    len = link_encode((uint8_t)(seq + 1), CMD_UPLOAD_BEGIN, p, 2, frame);
    frame[len - 1] ^= 0x40;
    snap(&s);
    F.host_len = 0;
    feed(frame, len);
    r = last_reply();
    CHECK_EQ(r.cmd, LINK_NAK);
    CHECK_EQ(r.reason, R_BAD_CRC);
    CHECK(same(&s));

    /* length byte over the maximum */
    frame[0] = LINK_START;
    frame[1] = LINK_MAX_PAYLOAD + 1;
    F.host_len = 0;
    feed(frame, 2);
    CHECK_EQ(last_reply().reason, R_BAD_LENGTH);
    CHECK(same(&s));

    /* a wrong length for the command (good CRC): refused, executed as a refusal */
    r = send(CMD_PLAY, p, 1);
    CHECK_EQ(r.reason, R_BAD_LENGTH);
    s.last_seq = A.last_seq;
    CHECK(same(&s));

    /* truncated: half a frame, then silence */
    len = link_encode((uint8_t)(seq + 1), CMD_STOP, 0, 0, frame);
    F.host_len = 0;
    feed(frame, 3);
    run_ms(LINK_TIMEOUT_MS + 2);
    CHECK_EQ(last_reply().reason, R_TIMEOUT);
    CHECK(same(&s));
    CHECK(A.player.playing);

    /* sequence gap */
    r = send_seq((uint8_t)(seq + 2), CMD_STOP, 0, 0);
    CHECK_EQ(r.reason, R_SEQ_GAP);
    CHECK(same(&s));
    CHECK(A.player.playing);

    /* oversize table */
    put_u16le(p, GT_MAX_BYTES + 1);
    CHECK_EQ(send(CMD_UPLOAD_BEGIN, p, 2).reason, R_TOO_BIG);
    s.last_seq = A.last_seq;
    CHECK(same(&s));

    /* chunk before begin, commit before begin */
    put_u16le(p, 0);
    CHECK_EQ(send(CMD_UPLOAD_CHUNK, p, 10).reason, R_NO_UPLOAD);
    CHECK_EQ(send(CMD_COMMIT, p, 2).reason, R_NO_UPLOAD);

    /* out of order: chunk 2 before chunk 1; then chunk past the total */
    put_u16le(p, n);
    CHECK_EQ(send(CMD_UPLOAD_BEGIN, p, 2).reason, R_OK);
    put_u16le(p, LINK_CHUNK_MAX);
    memcpy(p + 2, u + LINK_CHUNK_MAX, LINK_CHUNK_MAX);
    CHECK_EQ(send(CMD_UPLOAD_CHUNK, p, LINK_CHUNK_MAX + 2).reason, R_OUT_OF_ORDER);
    CHECK_EQ(A.staged, 0);
    put_u16le(p, 0);
    memcpy(p + 2, u, LINK_CHUNK_MAX);
    CHECK_EQ(send(CMD_UPLOAD_CHUNK, p, LINK_CHUNK_MAX + 2).reason, R_OK);
    /* the same chunk again under a new seq: out of order (offset 0 is not next) */
    CHECK_EQ(send(CMD_UPLOAD_CHUNK, p, LINK_CHUNK_MAX + 2).reason, R_OUT_OF_ORDER);
    /* commit now: incomplete */
    put_u16le(p, crc16_update(0, u, n));
    CHECK_EQ(send(CMD_COMMIT, p, 2).reason, R_INCOMPLETE);
    CHECK(A.player.playing);
    CHECK_EQ(A.gait.ticks[0][0], 1000);

    /* whole upload with a wrong table CRC at commit */
    put_u16le(p, n);
    send(CMD_UPLOAD_BEGIN, p, 2);
    {
        uint16_t off;
        for (off = 0; off < n; off = (uint16_t)(off + LINK_CHUNK_MAX)) {
            uint16_t k = (uint16_t)(n - off < LINK_CHUNK_MAX ? n - off : LINK_CHUNK_MAX);
            put_u16le(p, off);
            memcpy(p + 2, u + off, k);
            CHECK_EQ(send(CMD_UPLOAD_CHUNK, p, (uint8_t)(k + 2)).reason, R_OK);
        }
    }
    snap(&s);
    put_u16le(p, (uint16_t)(crc16_update(0, u, n) ^ 1));
    CHECK_EQ(send(CMD_COMMIT, p, 2).reason, R_TABLE_CRC);
    CHECK(memcmp(s.eeprom, F.eeprom, sizeof s.eeprom) == 0);
    CHECK(A.player.playing);

    /* an invalid table (duplicate id) with a right CRC: BAD_TABLE + the reason */
    u[GT_HEADER_BYTES + 1] = u[GT_HEADER_BYTES];
    CHECK(!upload(u, n));
    r = last_reply();
    CHECK_EQ(r.reason, R_BAD_TABLE);
    CHECK_EQ(r.data[0], GT_ERR_ID);
    CHECK(memcmp(s.eeprom, F.eeprom, sizeof s.eeprom) == 0);
    CHECK(A.player.playing);
    CHECK_EQ(A.gait.ticks[0][0], 1000);

    /* unknown command */
    CHECK_EQ(send(0x33, 0, 0).reason, R_UNKNOWN_CMD);
}

/* A repeated seq (the host missed the reply) gets the same reply, not a second run. */
static void test_duplicate_seq(void)
{
    uint8_t t[GT_MAX_BYTES], p[LINK_MAX_PAYLOAD];
    uint16_t n = make_table(t, 1000, 100);
    reply_t r1, r2;
    fake_init(&F);
    boot();
    hello();
    put_u16le(p, n);
    CHECK_EQ(send(CMD_UPLOAD_BEGIN, p, 2).reason, R_OK);
    put_u16le(p, 0);
    memcpy(p + 2, t, LINK_CHUNK_MAX);
    r1 = send(CMD_UPLOAD_CHUNK, p, LINK_CHUNK_MAX + 2);
    r2 = send_seq(seq, CMD_UPLOAD_CHUNK, p, LINK_CHUNK_MAX + 2);
    CHECK_EQ(r1.reason, R_OK);
    CHECK_EQ(r2.reason, R_OK);
    CHECK_EQ(r2.seq, r1.seq);
    CHECK_EQ(get_u16le(r2.data), LINK_CHUNK_MAX);
    CHECK_EQ(A.staged, LINK_CHUNK_MAX); /* not appended twice */
}

/* Power lost in the middle of a commit: the previous gait plays after the reboot. */
static void test_power_cut_commit(void)
{
    uint8_t t[GT_MAX_BYTES], u[GT_MAX_BYTES];
    uint16_t n = make_table(t, 1000, 100);
    fake_init(&F);
    boot();
    hello();
    CHECK(upload(t, n));
    make_table(u, 3000, 100);
    F.writes = 0;
    F.cut_after = 200;
    upload(u, n); /* the board "dies" 200 bytes into the EEPROM write */
    F.cut_after = -1;
    F.packets = 0;
    boot();
    run_ms(10);
    CHECK_EQ(A.store.state, STORE_OK);
    CHECK_EQ(A.gait.ticks[0][0], 1000);
    CHECK_EQ(F.packets, 2); /* torque on, pose 0 */
}

/* Random frames: random bytes, and good frames with one byte changed. No crash; a frame
 * that fails its CRC changes nothing. */
static void test_fuzz(void)
{
    uint8_t t[GT_MAX_BYTES], frame[LINK_MAX_FRAME + 8], p[LINK_MAX_PAYLOAD];
    uint16_t n = make_table(t, 1000, 100);
    snap_t s;
    unsigned long i, bad = 0, changed = 0, naks = 0;
    srand(12345);
    fake_init(&F);
    boot();
    hello();
    CHECK(upload(t, n));
    send(CMD_PLAY, 0, 0);
    for (i = 0; i < 20000; i++) {
        uint8_t len, k, cmd = (uint8_t)(1 + rand() % 8);
        uint8_t plen = (uint8_t)(rand() % (LINK_MAX_PAYLOAD + 1));
        for (k = 0; k < plen; k++)
            p[k] = (uint8_t)rand();
        len = link_encode((uint8_t)(A.last_seq + 1), cmd, p, plen, frame);
        if (i % 2) {
            uint8_t at = (uint8_t)(1 + rand() % (len - 1)), x = (uint8_t)(1 + rand() % 255);
            frame[at] ^= x; /* one damaged byte: CRC-16 catches every single-byte error */
        } else {
            for (k = 0; k < len; k++)
                frame[k] = (uint8_t)rand();
            frame[0] = LINK_START;
        }
        snap(&s);
        F.host_len = 0;
        feed(frame, len);
        run_ms(LINK_TIMEOUT_MS + 2); /* flush a frame left half-read */
        {
            reply_t r = last_reply();
            /* a bad frame is refused with a NAK and changes nothing */
            if (r.ok && r.cmd == LINK_NAK) {
                naks++;
                if (!same(&s))
                    bad++;
            } else if (!same(&s)) {
                changed++; /* a random frame that passed its CRC and ran */
            }
        }
        if (i % 500 == 0) { /* stay synced so frames reach the command layer now and then */
            hello();
        }
    }
    CHECK_EQ(bad, 0);
    CHECK(naks > 10000);
    CHECK(changed < 50);
    /* and the board still works */
    hello();
    CHECK_EQ(send(CMD_STATUS, 0, 0).reason, R_OK);
    CHECK_EQ(A.store.state, STORE_OK);
    CHECK_EQ(A.gait.ticks[0][0], 1000);
}

/* Ramp: the board reads every servo's present position, then moves from there to pose 0. */
static void test_ramp_from_present_pose(void)
{
    uint8_t t[GT_MAX_BYTES];
    uint16_t n = make_table(t, 1000, 100);
    reply_t r;
    size_t k;
    t[10] = 100; /* ramp_ms = 100 */
    t[11] = 0;
    fake_init(&F);
    for (k = 1; k <= 12; k++)
        F.present[k] = 3000 + (int32_t)k;
    F.answer_reads = 1;
    boot();
    hello();
    CHECK(upload(t, n));
    F.packets = 0;
    CHECK_EQ(send(CMD_PLAY, 0, 0).reason, R_OK);
    CHECK_EQ(F.packets, 13); /* 12 reads, torque on */
    for (k = 0; k < 12; k++) {
        CHECK_EQ(F.packet_len[k], 14);
        CHECK_EQ(F.packet[k][4], k + 1);
        CHECK_EQ(F.packet[k][8], 132);
    }
    run_ms(23);
    CHECK_EQ(F.packets, 14); /* 1 ms after torque + 20 ms: the first ramp step: 1/5 of the way from present to pose 0 */
    CHECK_EQ(get_u32le(F.last_packet + 13), (uint32_t)(3001 + (1000 - 3001) / 5));
    run_ms(100);
    CHECK_EQ(F.packets, 18); /* 4 steps, then pose 0 */
    CHECK_EQ(get_u32le(F.last_packet + 13), 1000);
    CHECK_EQ(F.packet_ms[17] - F.packet_ms[13], 80);
    r = send(CMD_STATUS, 0, 0);
    CHECK_EQ(r.data[28], 1);
    /* silent servos: no ramp, pose 0 straight away */
    send(CMD_STOP, 0, 0);
    F.answer_reads = 0;
    F.packets = 0;
    CHECK_EQ(send(CMD_PLAY, 0, 0).reason, R_OK);
    CHECK_EQ(F.packets, 2); /* one read unanswered, torque on */
    run_ms(5);
    CHECK_EQ(F.packets, 3);
    CHECK_EQ(get_u32le(F.last_packet + 13), 1000);
    CHECK_EQ(send(CMD_STATUS, 0, 0).data[28], 0);
}

int main(void)
{
    test_hello_and_empty_board();
    test_upload_commit_play_reboot();
    test_refusals();
    test_duplicate_seq();
    test_power_cut_commit();
    test_fuzz();
    test_ramp_from_present_pose();
    return check_report("test_app");
}
