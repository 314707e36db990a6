#include "app.h"

#include "bytes.h"
#include "crc16.h"
#include "servo_read.h"
#include "version.h"

/* Send a reply (cmd | LINK_REPLY_BIT, reason, data) and keep it for a repeated seq. */
static void reply(app_t *app, uint8_t seq, uint8_t cmd, uint8_t reason, const uint8_t *data, uint8_t n)
{
    uint8_t payload[LINK_MAX_PAYLOAD];
    uint8_t i;
    payload[0] = reason;
    for (i = 0; i < n && i + 1u < LINK_MAX_PAYLOAD; i++)
        payload[i + 1] = data[i];
    app->reply_len = link_encode(seq, (uint8_t)(cmd | LINK_REPLY_BIT), payload, (uint8_t)(i + 1u), app->reply);
    app->board->host_write(app->board->ctx, app->reply, app->reply_len);
    if (reason != R_OK)
        app->last_error = reason;
}

/* Refuse a frame without executing it: not kept, seq unchanged. */
static void refuse(app_t *app, uint8_t seq, uint8_t cmd, uint8_t reason)
{
    uint8_t saved[LINK_MAX_FRAME];
    uint8_t saved_len = app->reply_len, i;
    for (i = 0; i < saved_len; i++)
        saved[i] = app->reply[i];
    reply(app, seq, cmd, reason, 0, 0);
    for (i = 0; i < saved_len; i++)
        app->reply[i] = saved[i];
    app->reply_len = saved_len;
}

/* hello: link version, firmware version, capacity, board name. */
static void cmd_hello(app_t *app, const link_frame_t *f)
{
    uint8_t d[26];
    uint8_t n = 0;
    const char *name = app->board->board_name;
    if (f->len != 0) {
        reply(app, f->seq, f->cmd, R_BAD_LENGTH, 0, 0);
        return;
    }
    d[n++] = LINK_PROTOCOL_VERSION;
    d[n++] = FW_VERSION_MAJOR;
    d[n++] = FW_VERSION_MINOR;
    d[n++] = FW_VERSION_PATCH;
    d[n++] = GT_MAX_JOINTS;
    d[n++] = GT_MAX_POSES;
    put_u16le(d + n, GT_MAX_BYTES);
    n += 2;
    d[n++] = LINK_CHUNK_MAX;
    d[n++] = 0; /* name length, filled below */
    while (name && *name && n < sizeof d)
        d[n++] = (uint8_t)*name++;
    d[9] = (uint8_t)(n - 10u);
    reply(app, f->seq, f->cmd, R_OK, d, n);
}

/* upload_begin: open the staging buffer for `total` bytes. */
static void cmd_upload_begin(app_t *app, const link_frame_t *f)
{
    uint16_t total;
    uint8_t d[3];
    if (f->len != 2) {
        reply(app, f->seq, f->cmd, R_BAD_LENGTH, 0, 0);
        return;
    }
    total = get_u16le(f->payload);
    if (total > GT_MAX_BYTES) {
        reply(app, f->seq, f->cmd, R_TOO_BIG, 0, 0);
        return;
    }
    if (total < GT_HEADER_BYTES) {
        reply(app, f->seq, f->cmd, R_BAD_LENGTH, 0, 0);
        return;
    }
    app->stage_total = total;
    app->staged = 0;
    put_u16le(d, total);
    d[2] = LINK_CHUNK_MAX;
    reply(app, f->seq, f->cmd, R_OK, d, 3);
}

/* upload_chunk: the next bytes of the table, strictly in order. */
static void cmd_upload_chunk(app_t *app, const link_frame_t *f)
{
    uint16_t offset, n, i;
    uint8_t d[2];
    if (f->len < 3 || f->len > 2 + LINK_CHUNK_MAX) {
        reply(app, f->seq, f->cmd, R_BAD_LENGTH, 0, 0);
        return;
    }
    if (app->stage_total == 0) {
        reply(app, f->seq, f->cmd, R_NO_UPLOAD, 0, 0);
        return;
    }
    offset = get_u16le(f->payload);
    n = (uint16_t)(f->len - 2u);
    if (offset != app->staged) {
        reply(app, f->seq, f->cmd, R_OUT_OF_ORDER, 0, 0);
        return;
    }
    if ((uint32_t)offset + n > app->stage_total) {
        reply(app, f->seq, f->cmd, R_TOO_BIG, 0, 0);
        return;
    }
    for (i = 0; i < n; i++)
        app->staging[offset + i] = f->payload[2 + i];
    app->staged = (uint16_t)(offset + n);
    put_u16le(d, app->staged);
    reply(app, f->seq, f->cmd, R_OK, d, 2);
}

/* commit: check the staged table, store it, make it the gait in force (stopped). */
static void cmd_commit(app_t *app, const link_frame_t *f)
{
    gait_table_t t;
    enum gt_error err;
    uint8_t d[4];
    if (f->len != 2) {
        reply(app, f->seq, f->cmd, R_BAD_LENGTH, 0, 0);
        return;
    }
    if (app->stage_total == 0) {
        reply(app, f->seq, f->cmd, R_NO_UPLOAD, 0, 0);
        return;
    }
    if (app->staged != app->stage_total) {
        reply(app, f->seq, f->cmd, R_INCOMPLETE, 0, 0);
        return;
    }
    if (crc16_update(0, app->staging, app->staged) != get_u16le(f->payload)) {
        reply(app, f->seq, f->cmd, R_TABLE_CRC, 0, 0);
        return;
    }
    err = gt_parse(app->staging, app->staged, &t);
    if (err != GT_OK) {
        d[0] = (uint8_t)err;
        reply(app, f->seq, f->cmd, R_BAD_TABLE, d, 1);
        return;
    }
    app->autoplay = 0;
    player_stop(&app->player); /* the bus is quiet while EEPROM is written (~3.4 ms a byte) */
    if (!store_save(&app->board->storage, &app->store, app->staging, app->staged)) {
        reply(app, f->seq, f->cmd, R_STORAGE, 0, 0);
        return;
    }
    app->gait = t;
    app->stage_total = 0;
    app->staged = 0;
    put_u16le(d, app->store.crc);
    put_u16le(d + 2, app->store.generation);
    reply(app, f->seq, f->cmd, R_OK, d, 4);
}

/* Read every servo's present position into present[]; 1 if all answered (else: no ramp). */
static int read_present(app_t *app, int32_t *present)
{
    const gait_table_t *g = &app->gait;
    uint8_t req[16], rep[24];
    uint8_t j;
    uint16_t want = pkt_read_reply_bytes(g->protocol, g->goal_size);
    if (!app->board->bus_read || g->present_addr == GT_NO_REGISTER || want > sizeof rep)
        return 0;
    for (j = 0; j < g->n_joints; j++) {
        uint16_t n = pkt_read(g->protocol, g->ids[j], g->present_addr, g->goal_size, req, sizeof req);
        uint16_t got;
        if (!n)
            return 0;
        app->board->bus_write(app->board->ctx, req, n);
        got = app->board->bus_read(app->board->ctx, rep, want, APP_READ_TIMEOUT_MS);
        if (!pkt_read_value(g->protocol, g->flags, g->ids[j], g->goal_size, rep, got, &present[j]))
            return 0;
        /* a 2-byte goal register cannot take a negative (multi-turn) start: no ramp then */
        if (g->goal_size == 2 && (present[j] < 0 || present[j] > (g->protocol == GT_PROTO_FEETECH ? (int32_t)GT_FEETECH_GOAL_MAX : 0xFFFF)))
            return 0;
    }
    return 1;
}

/* One sync write of values to every servo's register addr (size bytes); counts the packet. */
static void send_all(app_t *app, uint16_t addr, uint8_t size, const int32_t *values)
{
    const gait_table_t *g = &app->gait;
    uint8_t pkt[PKT_MAX_BYTES];
    uint16_t n = pkt_sync_write(g->protocol, g->flags, addr, size, g->ids, values, g->n_joints, pkt, sizeof pkt);
    if (n) {
        app->board->bus_write(app->board->ctx, pkt, n);
        app->packets_sent++;
    }
}

/* Set every servo's torque-enable register to on (1) or off (0), if the table has one. */
static void send_torque(app_t *app, uint8_t on)
{
    int32_t v[GT_MAX_JOINTS];
    uint8_t j;
    if (app->gait.torque_addr == GT_NO_REGISTER)
        return;
    for (j = 0; j < GT_MAX_JOINTS; j++)
        v[j] = on;
    send_all(app, app->gait.torque_addr, 1, v);
}

/* Send goals to the goal register and keep them as the goals in force. */
static void send_goals(app_t *app, const int32_t *goals)
{
    uint8_t j;
    send_all(app, app->gait.goal_addr, app->gait.goal_size, goals);
    for (j = 0; j < app->gait.n_joints; j++)
        app->goals[j] = goals[j];
}

/* Start the gait in force from pose 0: bus baud, the present pose if the table ramps, torque
 * on for every servo, then the player. The schedule starts on the tick after all that bus
 * traffic, so every goal, the first included, goes out on a tick boundary. */
static void start_playing(app_t *app)
{
    const gait_table_t *g = &app->gait;
    int32_t present[GT_MAX_JOINTS];
    uint32_t start;
    app->board->bus_set_baud(app->board->ctx, g->baud);
    app->ramped = g->ramp_ms >= PLAYER_RAMP_STEP_MS && read_present(app, present);
    app->torque_off_due = 0;
    send_torque(app, 1);
    start = app->board->now_ms(app->board->ctx) + 1u;
    player_start(&app->player, &app->gait, start, app->ramped ? present : 0);
    player_prepare(&app->player);
    watch_start(&app->watch, g, start);
}

/* A fault: stop the gait, send the stand pose, torque off WATCH_STAND_MS later. */
static void fault_stop(app_t *app, uint32_t now_ms)
{
    player_stop(&app->player);
    send_goals(app, app->gait.stand);
    app->torque_off_due = 1;
    app->torque_off_ms = now_ms + WATCH_STAND_MS;
}

/* Read the next servo's watch block and judge it; a fault stops playback. */
static void watch_step(app_t *app)
{
    const gait_table_t *g = &app->gait;
    uint8_t req[16], rep[32];
    uint16_t n = pkt_read(g->protocol, g->ids[app->watch.next], g->watch_addr, g->watch_len, req, sizeof req);
    uint16_t got = 0;
    if (n) {
        app->board->bus_write(app->board->ctx, req, n);
        got = app->board->bus_read(app->board->ctx, rep, pkt_read_reply_bytes(g->protocol, g->watch_len),
                                   watch_timeout_ms(g));
    }
    if (watch_judge(&app->watch, g, app->goals[app->watch.next], rep, got, app->board->now_ms(app->board->ctx)))
        fault_stop(app, app->board->now_ms(app->board->ctx));
}

static void cmd_play(app_t *app, const link_frame_t *f)
{
    if (f->len != 0) {
        reply(app, f->seq, f->cmd, R_BAD_LENGTH, 0, 0);
        return;
    }
    if (app->store.state != STORE_OK) {
        reply(app, f->seq, f->cmd, R_NO_GAIT, 0, 0);
        return;
    }
    app->autoplay = 0;
    if (!app->player.playing)
        start_playing(app);
    reply(app, f->seq, f->cmd, R_OK, 0, 0);
}

/* One sync write the host asks for (servo-side limits, gains, torque, the EEPROM lock) on the
 * stored gait's bus, with its protocol, byte order and baud: upload sets the servos as deploy
 * does. Idle only: never between two pose switches. */
static void cmd_servo_write(app_t *app, const link_frame_t *f)
{
    uint8_t ids[GT_MAX_JOINTS], pkt[PKT_MAX_BYTES], i, n;
    int32_t values[GT_MAX_JOINTS];
    uint16_t len;
    n = f->len >= 4 ? f->payload[3] : 0;
    if (f->len < 4 || n < 1 || n > GT_MAX_JOINTS || f->len != 4u + 5u * n) {
        reply(app, f->seq, f->cmd, R_BAD_LENGTH, 0, 0);
        return;
    }
    if (app->store.state != STORE_OK) {
        reply(app, f->seq, f->cmd, R_NO_GAIT, 0, 0);
        return;
    }
    if (app->player.playing) {
        reply(app, f->seq, f->cmd, R_PLAYING, 0, 0);
        return;
    }
    for (i = 0; i < n; i++) {
        const uint8_t *e = f->payload + 4 + 5 * i;
        ids[i] = e[0];
        values[i] = (int32_t)((uint32_t)e[1] | ((uint32_t)e[2] << 8) | ((uint32_t)e[3] << 16) | ((uint32_t)e[4] << 24));
    }
    len = pkt_sync_write(app->gait.protocol, app->gait.flags, (uint16_t)(f->payload[0] | (f->payload[1] << 8)), f->payload[2],
                         ids, values, n, pkt, sizeof pkt);
    if (!len) {
        reply(app, f->seq, f->cmd, R_BAD_LENGTH, 0, 0);
        return;
    }
    app->autoplay = 0;
    app->board->bus_set_baud(app->board->ctx, app->gait.baud);
    app->board->bus_write(app->board->ctx, pkt, len);
    app->packets_sent++;
    reply(app, f->seq, f->cmd, R_OK, 0, 0);
}

static void cmd_stop(app_t *app, const link_frame_t *f)
{
    if (f->len != 0) {
        reply(app, f->seq, f->cmd, R_BAD_LENGTH, 0, 0);
        return;
    }
    app->autoplay = 0;
    player_stop(&app->player);
    reply(app, f->seq, f->cmd, R_OK, 0, 0);
}

static void cmd_status(app_t *app, const link_frame_t *f, uint32_t now_ms)
{
    uint8_t d[APP_STATUS_BYTES];
    int ok = app->store.state == STORE_OK;
    if (f->len != 0) {
        reply(app, f->seq, f->cmd, R_BAD_LENGTH, 0, 0);
        return;
    }
    d[ST_STATE] = app->player.playing ? APP_PLAYING : APP_IDLE;
    d[ST_STORED] = app->store.state;
    put_u16le(d + ST_GAIT_CRC, ok ? app->store.crc : 0);
    d[ST_N_JOINTS] = ok ? app->gait.n_joints : 0;
    d[ST_N_POSES] = ok ? app->gait.n_poses : 0;
    put_u16le(d + ST_POSE_MS, ok ? app->gait.pose_ms : 0);
    d[ST_POSE] = app->player.pose;
    d[ST_LAST_ERROR] = app->last_error;
    put_u32le(d + ST_UPTIME_MS, now_ms);
    put_u32le(d + ST_SWITCHES, app->player.switches);
    put_u16le(d + ST_STAGED, app->staged);
    put_u16le(d + ST_STAGE_TOTAL, app->stage_total);
    put_u16le(d + ST_GENERATION, ok ? app->store.generation : 0);
    put_u32le(d + ST_PACKETS_SENT, app->packets_sent);
    d[ST_RAMPED] = app->ramped;
    d[ST_FAULT] = app->watch.fault;
    d[ST_FAULT_ID] = app->watch.fault_id;
    reply(app, f->seq, f->cmd, R_OK, d, APP_STATUS_BYTES);
}

/* Run a frame that passed its CRC; sequence rules in PROTOCOL.md. */
static void on_frame(app_t *app, const link_frame_t *f, uint32_t now_ms)
{
    if (f->cmd != CMD_HELLO) {
        if (!app->synced) {
            refuse(app, f->seq, f->cmd, R_NOT_SYNCED);
            return;
        }
        if (f->seq == app->last_seq) { /* the host missed our reply: say it again */
            app->board->host_write(app->board->ctx, app->reply, app->reply_len);
            return;
        }
        if (f->seq != (uint8_t)(app->last_seq + 1u)) {
            refuse(app, f->seq, f->cmd, R_SEQ_GAP);
            return;
        }
    }
    app->last_seq = f->seq;
    switch (f->cmd) {
    case CMD_HELLO:
        app->synced = 1;
        cmd_hello(app, f);
        break;
    case CMD_UPLOAD_BEGIN:
        cmd_upload_begin(app, f);
        break;
    case CMD_UPLOAD_CHUNK:
        cmd_upload_chunk(app, f);
        break;
    case CMD_COMMIT:
        cmd_commit(app, f);
        break;
    case CMD_PLAY:
        cmd_play(app, f);
        break;
    case CMD_STOP:
        cmd_stop(app, f);
        break;
    case CMD_STATUS:
        cmd_status(app, f, now_ms);
        break;
    case CMD_SERVO_WRITE:
        cmd_servo_write(app, f);
        break;
    default:
        reply(app, f->seq, f->cmd, R_UNKNOWN_CMD, 0, 0);
        break;
    }
}

void app_init(app_t *app, const app_board_t *board, uint32_t now_ms)
{
    app->board = board;
    link_init(&app->link);
    app->synced = 0;
    app->last_seq = 0;
    app->reply_len = 0;
    app->last_error = R_OK;
    app->staged = 0;
    app->stage_total = 0;
    app->packets_sent = 0;
    app->ramped = 0;
    app->player.playing = 0;
    app->player.ramping = 0;
    app->player.pose = 0;
    app->player.switches = 0;
    app->watch.fault = FAULT_NONE;
    app->watch.fault_id = 0;
    app->torque_off_due = 0;
    (void)now_ms;
    app->store = store_load(&board->storage, &app->gait);
    app->autoplay = app->store.state == STORE_OK;
}

void app_host_byte(app_t *app, uint8_t b, uint32_t now_ms)
{
    enum link_event ev = link_feed(&app->link, b, now_ms);
    if (ev == LINK_FRAME)
        on_frame(app, &app->link.frame, now_ms);
    else if (ev == LINK_ERROR)
        refuse(app, 0, LINK_NAK & (uint8_t)~LINK_REPLY_BIT, app->link.error);
}

void app_poll(app_t *app, uint32_t now_ms)
{
    int32_t goals[GT_MAX_JOINTS];
    uint8_t pose;
    if (link_poll(&app->link, now_ms) == LINK_ERROR)
        refuse(app, 0, LINK_NAK & (uint8_t)~LINK_REPLY_BIT, app->link.error);
    if (app->autoplay) {
        app->autoplay = 0;
        start_playing(app);
    }
    if (player_poll(&app->player, now_ms, goals, &pose)) {
        send_goals(app, goals);
        player_prepare(&app->player);
    }
    if (app->player.playing && app->board->bus_read &&
        watch_due(&app->watch, &app->gait, now_ms, app->player.next_ms))
        watch_step(app);
    if (app->torque_off_due && (int32_t)(now_ms - app->torque_off_ms) >= 0) {
        app->torque_off_due = 0;
        send_torque(app, 0);
    }
}
