/* The C side's vectors for the Python tests (firmware/vectors/c_vectors.json): frames the
 * firmware encodes, tables it serialises, tables it refuses (with gt_parse's code) and a status
 * reply from the real app over the fake board, with the values each field must decode to.
 *
 *   make_vectors OUT.json            write the file
 *   make_vectors --check OUT.json    exit 1 if the file differs from what this build makes
 * (ctest runs --check on the committed file; tests/firmware/test_vectors.py reads it.) */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fake_board.h"

#include "bytes.h"
#include "crc16.h"

static char out[1 << 16];
static size_t out_len;

/* Append printf-style text to the output. */
static void emit(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    out_len += (size_t)vsnprintf(out + out_len, sizeof out - out_len, fmt, ap);
    va_end(ap);
}

/* Append n bytes as a quoted hex string. */
static void emit_hex(const uint8_t *b, size_t n)
{
    size_t i;
    emit("\"");
    for (i = 0; i < n; i++)
        emit("%02x", b[i]);
    emit("\"");
}

/* One frame line: seq, cmd, payload and the encoded frame. */
static void frame_vector(uint8_t seq, uint8_t cmd, const uint8_t *payload, uint8_t len, int last)
{
    uint8_t f[LINK_MAX_FRAME];
    uint8_t n = link_encode(seq, cmd, payload, len, f);
    emit("    {\"seq\": %u, \"cmd\": %u, \"payload\": ", seq, cmd);
    emit_hex(payload, len);
    emit(", \"frame\": ");
    emit_hex(f, n);
    emit("}%s\n", last ? "" : ",");
}

static void frames(void)
{
    uint8_t p[LINK_MAX_PAYLOAD];
    uint8_t i;
    for (i = 0; i < LINK_MAX_PAYLOAD; i++)
        p[i] = (uint8_t)(i * 37u + 5u);
    p[0] = R_OK;
    emit("  \"frames\": [\n");
    frame_vector(1, CMD_PLAY | LINK_REPLY_BIT, p, 1, 0);
    frame_vector(0, LINK_NAK, (const uint8_t[]){R_BAD_CRC}, 1, 0);
    frame_vector(200, CMD_COMMIT | LINK_REPLY_BIT, (const uint8_t[]){R_BAD_TABLE, GT_ERR_BAUD}, 2, 0);
    frame_vector(255, CMD_STATUS | LINK_REPLY_BIT, p, LINK_MAX_PAYLOAD, 0);
    frame_vector(17, CMD_UPLOAD_CHUNK, (const uint8_t[]){0x30, 0, LINK_START, LINK_START, 0}, 5, 1);
    emit("  ],\n");
}

/* The good tables the C side builds. */
static void make_table(int which, gait_table_t *t)
{
    uint8_t p, j;
    memset(t, 0, sizeof *t);
    t->torque_addr = GT_NO_REGISTER;
    t->present_addr = GT_NO_REGISTER;
    if (which == 0) { /* X series, 12 joints x 8 poses, negative 32-bit goals */
        t->protocol = GT_PROTO_DXL2; t->goal_size = 4; t->goal_addr = 116; t->torque_addr = 64;
        t->present_addr = 132; t->pose_ms = 333; t->ramp_ms = 1000; t->baud = 1000000ul;
        t->n_joints = GT_MAX_JOINTS; t->n_poses = GT_MAX_POSES;
    } else if (which == 1) { /* AX-12A, Protocol 1.0, highest id */
        t->protocol = GT_PROTO_DXL1; t->goal_size = 2; t->goal_addr = 30; t->torque_addr = 24;
        t->pose_ms = 250; t->baud = 57600ul; t->n_joints = 2; t->n_poses = 3;
    } else { /* Feetech SCS, big-endian, the largest goal */
        t->protocol = GT_PROTO_FEETECH; t->flags = GT_FLAG_BIG_ENDIAN; t->goal_size = 2; t->goal_addr = 42;
        t->torque_addr = 40; t->present_addr = 56; t->pose_ms = 40; t->baud = 500000ul;
        t->n_joints = 3; t->n_poses = 2;
    }
    if (which == 0) { /* the X-series watch: load 126, velocity 128, position 132 in one read */
        t->watch = 1; t->watch_addr = 126; t->watch_len = 10; t->pos_off = 6; t->load_off = 0; t->load_sign = 15;
        t->load_limit = 900; t->pos_err = 227; t->stall_ms = 1000; t->silent_max = 3; t->period_ms = 10;
        t->hw_mask = 0x80;
    } else if (which == 1) { /* the AX-12A watch: position 36, speed 38, load 40 (sign in bit 10) */
        t->watch = 1; t->watch_addr = 36; t->watch_len = 6; t->pos_off = 0; t->load_off = 4; t->load_sign = 10;
        t->load_limit = 920; t->pos_err = 68; t->stall_ms = 1000; t->silent_max = 3; t->period_ms = 10;
        t->hw_mask = 0x25;
    }
    for (j = 0; j < t->n_joints; j++) {
        t->ids[j] = (uint8_t)(which == 1 ? GT_MAX_ID_DXL1 - j : j + 1);
        t->stand[j] = which == 0 ? -2048 + j : 512 + j;
    }
    for (p = 0; p < t->n_poses; p++)
        for (j = 0; j < t->n_joints; j++)
            t->ticks[p][j] = which == 0 ? (int32_t)(p * 1000 + j * 77) - 4000
                                        : which == 1 ? (int32_t)(512 + 40 * p - 30 * j)
                                                     : (p == 1 && j == 2 ? (int32_t)GT_FEETECH_GOAL_MAX : 300 + p + j);
}

/* A table line: its bytes, the code gt_parse gives, and the fields for a good one. */
static void table_vector(const char *name, const uint8_t *b, uint16_t n, int last)
{
    gait_table_t t;
    enum gt_error err = gt_parse(b, n, &t);
    emit("    {\"name\": \"%s\", \"table\": ", name);
    emit_hex(b, n);
    emit(", \"error\": %d", (int)err);
    if (err == GT_OK)
        emit(", \"protocol\": %u, \"big_endian\": %u, \"n_joints\": %u, \"n_poses\": %u, \"goal_address\": %u, "
             "\"goal_size\": %u, \"pose_ms\": %u, \"ramp_ms\": %u, \"baud\": %lu, \"first_id\": %u, "
             "\"last_tick\": %ld, \"watch\": %u, \"watch_address\": %u, \"watch_len\": %u, "
             "\"load_limit\": %u, \"hw_mask\": %u, \"last_stand\": %ld",
             t.protocol, t.flags & GT_FLAG_BIG_ENDIAN, t.n_joints, t.n_poses, t.goal_addr, t.goal_size,
             t.pose_ms, t.ramp_ms, (unsigned long)t.baud, t.ids[0],
             (long)t.ticks[t.n_poses - 1][t.n_joints - 1], t.watch, t.watch ? t.watch_addr : 0u, t.watch_len,
             t.load_limit, t.hw_mask, (long)t.stand[t.n_joints - 1]);
    emit("}%s\n", last ? "" : ",");
}

/* Edit one byte of good[] and emit the result as a table the board must refuse. */
static void bad_vector(const char *name, const uint8_t *good, uint16_t n, uint16_t at, uint8_t value)
{
    uint8_t b[GT_MAX_BYTES];
    memcpy(b, good, n);
    b[at] = value;
    table_vector(name, b, n, 0);
}

static void tables(void)
{
    static const char *names[] = {"c_dxl2_full", "c_ax12_top_id", "c_scs_big_endian"};
    uint8_t b[3][GT_MAX_BYTES];
    uint16_t n[3];
    gait_table_t t;
    int k;
    emit("  \"tables\": [\n");
    for (k = 0; k < 3; k++) {
        make_table(k, &t);
        n[k] = gt_serialise(&t, b[k], sizeof b[k]);
        table_vector(names[k], b[k], n[k], 0);
    }
    bad_vector("c_bad_flags", b[2], n[2], 2, 0x03);
    bad_vector("c_bad_joints_zero", b[1], n[1], 3, 0);
    bad_vector("c_bad_poses_nine", b[1], n[1], 4, 9);
    bad_vector("c_bad_goal_addr_p1", b[1], n[1], 7, 1);           /* goal address 286 on Protocol 1.0 */
    bad_vector("c_bad_pose_ms_long", b[1], n[1], 9, 0xEB);         /* 60 250 ms */
    bad_vector("c_bad_id_dxl2_253", b[0], n[0], GT_HEADER_BYTES + 3, 253);
    bad_vector("c_bad_id_p1_254", b[1], n[1], GT_HEADER_BYTES, 254);
    bad_vector("c_bad_tick_feetech_sign", b[2], n[2], (uint16_t)(n[2] - 3), 0x80); /* goal 32768+ */
    bad_vector("c_bad_tick_ax12_negative", b[1], n[1], (uint16_t)(gt_size(2, 3) - 1u), 0xFF);
    bad_vector("c_bad_baud", b[1], n[1], 12, 0x01);
    bad_vector("c_bad_watch_len", b[1], n[1], gt_size(2, 3) + 2u, WATCH_MAX_READ + 1u);
    bad_vector("c_bad_watch_load_off", b[1], n[1], gt_size(2, 3) + 4u, 5);
    bad_vector("c_bad_watch_silent_max", b[0], n[0], gt_size(GT_MAX_JOINTS, GT_MAX_POSES) + 12u, 0);
    bad_vector("c_bad_stand_tick", b[1], n[1], (uint16_t)(n[1] - 1), 0x80);
    table_vector("c_bad_length", b[1], (uint16_t)(n[1] - 2), 1);
    emit("  ],\n");
}

/* Drive the real app: hello, upload the full X-series table, commit, play, 1 s of playback,
 * then servo 5 raises its hardware alert and the watch stops the gait; 200 ms later, status.
 * Emit the status reply frame and what each field must read. */
static void status(void)
{
    static fake_t f;
    static app_t app;
    gait_table_t t;
    uint8_t table[GT_MAX_BYTES], frame[LINK_MAX_FRAME], p[LINK_MAX_PAYLOAD];
    uint16_t n, off;
    uint8_t seq = 0, k;
    size_t i, start;
    fake_init(&f);
    f.answer_reads = 1;
    f.follow = 1;
    app_init(&app, &f.board, 0);
    make_table(0, &t);
    n = gt_serialise(&t, table, sizeof table);
#define SEND(cmd, payload, len) do { \
        uint8_t fl_ = link_encode(seq++, (cmd), (payload), (len), frame); \
        for (k = 0; k < fl_; k++) app_host_byte(&app, frame[k], f.now_ms); \
    } while (0)
    SEND(CMD_HELLO, p, 0);
    put_u16le(p, n);
    SEND(CMD_UPLOAD_BEGIN, p, 2);
    for (off = 0; off < n; off = (uint16_t)(off + LINK_CHUNK_MAX)) {
        uint16_t c = (uint16_t)(n - off < LINK_CHUNK_MAX ? n - off : LINK_CHUNK_MAX);
        put_u16le(p, off);
        memcpy(p + 2, table + off, c);
        SEND(CMD_UPLOAD_CHUNK, p, (uint8_t)(c + 2));
    }
    put_u16le(p, crc16_update(0, table, n));
    SEND(CMD_COMMIT, p, 2);
    SEND(CMD_PLAY, p, 0);
    for (i = 0; i < 1200; i++) {
        f.now_ms++;
        f.error[5] = i < 1000 ? 0 : 0x80;
        app_poll(&app, f.now_ms);
    }
    start = f.host_len;
    SEND(CMD_STATUS, p, 0);
#undef SEND
    emit("  \"status\": [\n    {\"frame\": ");
    emit_hex(f.host + start, f.host_len - start);
    emit(", \"state\": \"%s\", \"stored\": \"ok\",", app.player.playing ? "playing" : "idle");
    emit(" \"fault\": \"%s\", \"fault_id\": %u,", app.watch.fault == FAULT_HW_ERROR ? "hw_error" : "?",
         app.watch.fault_id);
    emit(" \"gait_crc\": %u, \"n_joints\": %u, \"n_poses\": %u, "
         "\"pose_ms\": %u, \"pose\": %u, \"last_error\": \"ok\", \"uptime_ms\": %lu, \"switches\": %lu, "
         "\"staged\": 0, \"stage_total\": 0, \"generation\": %u, \"packets_sent\": %lu, \"ramped\": %s}\n  ]\n",
         app.store.crc, t.n_joints, t.n_poses, t.pose_ms, app.player.pose, (unsigned long)f.now_ms,
         (unsigned long)app.player.switches, app.store.generation, (unsigned long)app.packets_sent,
         app.ramped ? "true" : "false");
}

int main(int argc, char **argv)
{
    int check = argc > 2 && strcmp(argv[1], "--check") == 0;
    const char *path = argv[argc - 1];
    FILE *fp;
    if (argc < 2) {
        fprintf(stderr, "usage: make_vectors [--check] OUT.json\n");
        return 2;
    }
    emit("{\n  \"format\": \"gaitbot.firmware-c-vectors/1\",\n");
    emit("  \"generator\": \"firmware/test/make_vectors.c (ctest c_vectors checks it)\",\n");
    frames();
    tables();
    status();
    emit("}\n");
    if (check) {
        static char have[sizeof out];
        size_t got;
        fp = fopen(path, "rb");
        got = fp ? fread(have, 1, sizeof have, fp) : 0;
        if (fp)
            fclose(fp);
        if (got != out_len || memcmp(have, out, out_len) != 0) {
            printf("%s differs from what make_vectors makes: run make -C firmware vectors\n", path);
            return 1;
        }
        printf("%s: up to date\n", path);
        return 0;
    }
    fp = fopen(path, "wb");
    if (!fp || fwrite(out, 1, out_len, fp) != out_len) {
        fprintf(stderr, "make_vectors: cannot write %s\n", path);
        return 1;
    }
    fclose(fp);
    printf("wrote %s\n", path);
    return 0;
}
