/* The real firmware ELF in simavr: upload, commit, reboot, playback for 60 s of simulated
 * time with every packet compared to the SDK's (shared vectors) and every pose switch timed;
 * refused uploads; power cut in the middle of a commit.
 *
 * Usage: test_sim FIRMWARE.elf [vectors.json] */
#include <stdlib.h>

#include "check.h"
#include "harness.h"
#include "json_min.h"

#include "bytes.h"
#include "crc16.h"
#include "gait_table.h"
#include "link.h"
#include "packets.h"
#include "storage.h"

static const char *ELF;
static const jnode *TABLES;
static uint8_t seq;
static size_t stack_peak; /* deepest stack over the commits (upload, commit, play) */

typedef struct { int ok; uint8_t cmd, reason, len; uint8_t data[LINK_MAX_PAYLOAD]; } reply_t;

/* Servos on the bus that answer reads after a 500 us return delay: their present position (at
 * the read's first bytes) and, in Protocol 1.0 framing, a load at bytes 4..5 and an error byte;
 * a mute servo answers nothing. */
typedef struct {
    sim_t *s;
    int protocol;
    uint8_t flags;
    int32_t present[256];
    uint16_t load[256];
    uint8_t error[256];
    uint8_t mute[256];
    uint8_t win[14];
    long reads;
    long reply_bytes;
} responder_t;

/* A 2-byte register value in the table's byte order. */
static void put_value(uint8_t *d, uint16_t v, uint8_t flags)
{
    d[(flags & GT_FLAG_BIG_ENDIAN) ? 1 : 0] = (uint8_t)v;
    d[(flags & GT_FLAG_BIG_ENDIAN) ? 0 : 1] = (uint8_t)(v >> 8);
}

static void respond(void *ctx, const sim_byte_t *b)
{
    responder_t *r = ctx;
    uint8_t rep[32], *w = r->win;
    uint16_t n = 0, crc;
    uint8_t i, id, size, sum = 0;
    memmove(r->win, r->win + 1, sizeof r->win - 1);
    r->win[sizeof r->win - 1] = b->byte;
    if (r->protocol == GT_PROTO_DXL2) {
        if (!(w[0] == 0xFF && w[1] == 0xFF && w[2] == 0xFD && w[3] == 0 && w[5] == 7 && w[6] == 0 &&
              w[7] == 0x02 && crc16_update(0, w, 12) == (uint16_t)(w[12] | (w[13] << 8))))
            return;
        id = w[4];
        size = w[10];
        rep[0] = 0xFF; rep[1] = 0xFF; rep[2] = 0xFD; rep[3] = 0; rep[4] = id;
        rep[5] = (uint8_t)(4 + size); rep[6] = 0; rep[7] = 0x55; rep[8] = 0;
        for (i = 0; i < size; i++)
            rep[9 + i] = (uint8_t)((uint32_t)r->present[id] >> (8 * i));
        crc = crc16_update(0, rep, 9u + size);
        rep[9 + size] = (uint8_t)crc;
        rep[10 + size] = (uint8_t)(crc >> 8);
        n = (uint16_t)(11 + size);
    } else {
        w += 6; /* the last 8 bytes */
        for (i = 2; i < 7; i++)
            sum = (uint8_t)(sum + w[i]);
        sum = (uint8_t)~sum;
        if (!(w[0] == 0xFF && w[1] == 0xFF && w[3] == 4 && w[4] == 0x02 && w[7] == sum))
            return;
        id = w[2];
        size = w[6];
        if (size < 2 || size > 16)
            return;
        memset(rep, 0, sizeof rep);
        rep[0] = 0xFF; rep[1] = 0xFF; rep[2] = id; rep[3] = (uint8_t)(size + 2); rep[4] = r->error[id];
        put_value(rep + 5, (uint16_t)r->present[id], r->flags);
        if (size >= 6)
            put_value(rep + 9, r->load[id], r->flags);
        sum = 0;
        for (i = 2; i < 5 + size; i++)
            sum = (uint8_t)(sum + rep[i]);
        rep[5 + size] = (uint8_t)~sum;
        n = (uint16_t)(6 + size);
    }
    r->reads++;
    if (r->mute[id])
        return;
    r->reply_bytes += n;
    sim_bus_reply(r->s, rep, n, sim_frequency(r->s) / 2000u);
}

/* Send a frame and run until a reply comes (at most 200 ms simulated). */
static reply_t transact_seq(sim_t *s, uint8_t sq, uint8_t cmd, const uint8_t *p, uint8_t n)
{
    uint8_t frame[LINK_MAX_FRAME];
    uint8_t len = link_encode(sq, cmd, p, n, frame);
    reply_t r;
    link_parser_t lp;
    size_t i, got = 0;
    int ms;
    memset(&r, 0, sizeof r);
    sim_host_clear(s);
    sim_send(s, frame, len);
    link_init(&lp);
    for (ms = 0; ms < 200 && !r.ok; ms++) {
        const uint8_t *out;
        size_t on;
        if (sim_run_ms(s, 1) != 0)
            break;
        out = sim_host_out(s, &on);
        for (i = got; i < on; i++)
            if (link_feed(&lp, out[i], 0) == LINK_FRAME) {
                r.ok = 1;
                r.cmd = lp.frame.cmd;
                r.reason = lp.frame.payload[0];
                r.len = (uint8_t)(lp.frame.len - 1);
                memcpy(r.data, lp.frame.payload + 1, r.len);
            }
        got = on;
    }
    return r;
}

static reply_t transact(sim_t *s, uint8_t cmd, const uint8_t *p, uint8_t n)
{
    return transact_seq(s, ++seq, cmd, p, n);
}

static void hello(sim_t *s)
{
    reply_t r = transact_seq(s, seq = 0, CMD_HELLO, 0, 0);
    CHECK(r.ok && r.reason == R_OK);
}

/* upload_begin + chunks; returns the last reason. */
static uint8_t upload_only(sim_t *s, const uint8_t *t, uint16_t n)
{
    uint8_t p[LINK_MAX_PAYLOAD];
    uint16_t off;
    reply_t r;
    put_u16le(p, n);
    r = transact(s, CMD_UPLOAD_BEGIN, p, 2);
    if (!r.ok || r.reason != R_OK)
        return r.ok ? r.reason : 0xEE;
    for (off = 0; off < n; off = (uint16_t)(off + LINK_CHUNK_MAX)) {
        uint16_t k = (uint16_t)(n - off < LINK_CHUNK_MAX ? n - off : LINK_CHUNK_MAX);
        put_u16le(p, off);
        memcpy(p + 2, t + off, k);
        r = transact(s, CMD_UPLOAD_CHUNK, p, (uint8_t)(k + 2));
        if (!r.ok || r.reason != R_OK)
            return r.ok ? r.reason : 0xEE;
    }
    return R_OK;
}

static uint8_t upload_commit(sim_t *s, const uint8_t *t, uint16_t n)
{
    uint8_t p[2];
    reply_t r;
    uint8_t why = upload_only(s, t, n);
    if (why != R_OK)
        return why;
    put_u16le(p, crc16_update(0, t, n));
    r = transact(s, CMD_COMMIT, p, 2);
    return r.ok ? r.reason : 0xEE;
}

static const jnode *table_named(const char *name)
{
    size_t i;
    for (i = 0; i < json_len(TABLES); i++)
        if (strcmp(json_get(json_at(TABLES, i), "name")->str, name) == 0)
            return json_at(TABLES, i);
    fprintf(stderr, "vectors: no table %s\n", name);
    exit(1);
}

/* Split the bus capture into packets by their framing: Dynamixel 2.0 FF FF FD 00 id len16 ..,
 * Protocol 1.0 / Feetech FF FF id len .. . A byte that starts no packet is a packet of one. */
typedef struct { size_t first, n; } span_t;

static size_t packets(const sim_byte_t *b, size_t n, span_t *out, size_t cap, int protocol)
{
    size_t i = 0, k = 0;
    while (i < n && k < cap) {
        size_t len = 1;
        if (protocol == GT_PROTO_DXL2 && i + 7 <= n && b[i].byte == 0xFF && b[i + 1].byte == 0xFF &&
            b[i + 2].byte == 0xFD)
            len = 7u + (size_t)(b[i + 5].byte | (b[i + 6].byte << 8));
        else if (protocol != GT_PROTO_DXL2 && i + 4 <= n && b[i].byte == 0xFF && b[i + 1].byte == 0xFF)
            len = 4u + b[i + 3].byte;
        if (i + len > n)
            len = n - i;
        out[k].first = i;
        out[k].n = len;
        k++;
        i += len;
    }
    return k;
}

/* Play a stored table for seconds and check every packet and every switch time.
 * Returns the worst pose-switch error in microseconds. */
static double check_playback(sim_t *s, const jnode *tv, double seconds, const char *what)
{
    static span_t sp[4096];
    const jnode *pp = json_get(tv, "pose_packets");
    size_t n_poses = json_len(pp), nb, np, k, bad_bytes = 0, bad_dir = 0;
    uint32_t pose_ms = (uint32_t)json_get(tv, "pose_ms")->num, hz = sim_frequency(s);
    const sim_byte_t *b;
    double worst_us = 0, window_ms = seconds * 1000.0 + pose_ms / 2.0;
    uint64_t t0, c0 = sim_cycle(s);
    sim_bus_clear(s);
    CHECK_EQ(sim_run_ms(s, window_ms), 0); /* ends mid-pose: no packet cut in two */
    b = sim_bus(s, &nb);
    np = packets(b, nb, sp, 4096, (int)json_get(tv, "protocol")->num);
    if (np < 2) {
        CHECK(np >= 2);
        return 1e9;
    }
    /* unanswered reads of the present pose (no servo model here), the torque-enable sync write,
     * then the poses */
    while (np > 2 && ((sp[0].n == 14 && b[sp[0].first + 7].byte == 0x02) ||
                      (sp[0].n == 8 && b[sp[0].first + 4].byte == 0x02))) {
        memmove(sp, sp + 1, (np - 1) * sizeof *sp);
        np--;
    }
    {
        uint8_t want[256];
        long wn = json_hex(json_get(tv, "torque_packet"), want, sizeof want);
        size_t i, bad = (long)sp[0].n != wn;
        for (i = 0; !bad && i < sp[0].n; i++)
            bad += b[sp[0].first + i].byte != want[i];
        CHECK_EQ(bad, 0);
        memmove(sp, sp + 1, (np - 1) * sizeof *sp);
        np--;
    }
    t0 = b[sp[0].first].cycle;
    CHECK_EQ(np, (size_t)((window_ms - (double)(t0 - c0) * 1000.0 / hz) / pose_ms) + 1);
    for (k = 0; k < np; k++) {
        uint8_t want[256];
        long wn = json_hex(json_at(pp, k % n_poses), want, sizeof want);
        size_t i;
        double err_us = ((double)b[sp[k].first].cycle - (double)t0 - (double)k * pose_ms * (hz / 1000)) * 1e6 / hz;
        if (err_us < 0)
            err_us = -err_us;
        if (err_us > worst_us)
            worst_us = err_us;
        if ((long)sp[k].n != wn) {
            bad_bytes++;
            continue;
        }
        for (i = 0; i < sp[k].n; i++) {
            if (b[sp[k].first + i].byte != want[i])
                bad_bytes++;
            if (!b[sp[k].first + i].dir)
                bad_dir++;
        }
    }
    CHECK_EQ(bad_bytes, 0);
    CHECK_EQ(bad_dir, 0);
    CHECK(worst_us <= 1000.0);
    printf("%s: %zu packets in %.0f s simulated, all byte-identical to the SDK's; worst pose-switch error %.1f us\n",
           what, np, seconds, worst_us);
    return worst_us;
}

/* Commit a table on an erased board, return the EEPROM image. */
static uint8_t *commit_image(const jnode *tv, size_t *size)
{
    uint8_t t[GT_MAX_BYTES], *img;
    long n = json_hex(json_get(tv, "table"), t, sizeof t);
    sim_t *s = sim_open(ELF, NULL, 0);
    CHECK(s != NULL);
    sim_run_ms(s, 5);
    hello(s);
    CHECK_EQ(upload_commit(s, t, (uint16_t)n), R_OK);
    sim_run_ms(s, 50);
    if (sim_stack_peak(s) > stack_peak)
        stack_peak = sim_stack_peak(s);
    *size = sim_eeprom_size(s);
    img = malloc(*size);
    sim_eeprom_get(s, img, *size);
    sim_close(s);
    return img;
}

static void test_empty_board(void)
{
    sim_t *s = sim_open(ELF, NULL, 0);
    reply_t r;
    size_t nb;
    CHECK(s != NULL);
    CHECK_EQ(sim_eeprom_size(s), 4096);
    CHECK_EQ(sim_run_ms(s, 100), 0);
    sim_bus(s, &nb);
    CHECK_EQ(nb, 0);
    r = transact(s, CMD_STATUS, 0, 0);
    CHECK(r.ok);
    CHECK_EQ(r.reason, R_NOT_SYNCED);
    hello(s);
    r = transact(s, CMD_STATUS, 0, 0);
    CHECK_EQ(r.reason, R_OK);
    CHECK_EQ(r.data[1], STORE_NONE);
    CHECK_EQ(transact(s, CMD_PLAY, 0, 0).reason, R_NO_GAIT);
    sim_close(s);
}

/* The acceptance run: upload -> EEPROM -> reboot -> 60 s of playback. */
static void test_upload_reboot_play_60s(void)
{
    const jnode *tv = table_named("xl430_quadruped");
    size_t size;
    uint8_t *img = commit_image(tv, &size);
    sim_t *s = sim_open(ELF, img, size); /* the reboot */
    reply_t r;
    double worst;
    CHECK(s != NULL);
    worst = check_playback(s, tv, 60.0, "xl430_quadruped (Dynamixel 2.0, 8 servos, 1 Mbps, 333 ms poses)");
    hello(s);
    r = transact(s, CMD_STATUS, 0, 0);
    CHECK_EQ(r.data[0], 1);
    CHECK_EQ(r.data[1], STORE_OK);
    printf("FIGURE pose_switch_worst_error_us %.1f\n", worst);
    sim_close(s);
    free(img);
}

static void test_other_protocols(void)
{
    const char *names[] = {"ax12_three_poses", "sts_full", "scs_big_endian"};
    size_t i;
    for (i = 0; i < 3; i++) {
        const jnode *tv = table_named(names[i]);
        size_t size;
        uint8_t *img = commit_image(tv, &size);
        sim_t *s = sim_open(ELF, img, size);
        check_playback(s, tv, 3.0, names[i]);
        sim_close(s);
        free(img);
    }
}

/* Corrupt, truncated, out-of-order and oversize uploads: refused, stored gait intact, playing. */
static void test_refused_uploads(void)
{
    const jnode *tv = table_named("xl430_quadruped"), *other = table_named("ax12_three_poses");
    uint8_t t[GT_MAX_BYTES], frame[LINK_MAX_FRAME], p[LINK_MAX_PAYLOAD];
    uint8_t *before, *after;
    size_t size;
    long n = json_hex(json_get(other, "table"), t, sizeof t);
    uint8_t *img = commit_image(tv, &size);
    sim_t *s = sim_open(ELF, img, size);
    reply_t r;
    uint8_t len;
    sim_run_ms(s, 10);
    hello(s);
    before = malloc(size);
    after = malloc(size);
    sim_eeprom_get(s, before, size);

    /* corrupt: a chunk frame with a flipped payload bit */
    put_u16le(p, (uint16_t)n);
    CHECK_EQ(transact(s, CMD_UPLOAD_BEGIN, p, 2).reason, R_OK);
    put_u16le(p, 0);
    memcpy(p + 2, t, 20);
    len = link_encode((uint8_t)(seq + 1), CMD_UPLOAD_CHUNK, p, 22, frame);
    frame[10] ^= 0x08;
    sim_host_clear(s);
    sim_send(s, frame, len);
    sim_run_ms(s, 20);
    {
        size_t on;
        const uint8_t *out = sim_host_out(s, &on);
        link_parser_t lp;
        size_t i;
        int nak = 0;
        link_init(&lp);
        for (i = 0; i < on; i++)
            if (link_feed(&lp, out[i], 0) == LINK_FRAME && lp.frame.cmd == LINK_NAK && lp.frame.payload[0] == R_BAD_CRC)
                nak = 1;
        CHECK(nak);
    }
    /* truncated: half a frame and silence */
    len = link_encode((uint8_t)(seq + 1), CMD_UPLOAD_CHUNK, p, 22, frame);
    sim_host_clear(s);
    sim_send(s, frame, 9);
    sim_run_ms(s, LINK_TIMEOUT_MS + 10);
    {
        size_t on;
        const uint8_t *out = sim_host_out(s, &on);
        CHECK(on >= 7 && out[1] == 1 && out[3] == LINK_NAK && out[4] == R_TIMEOUT);
    }
    /* out of order: chunk at 48 first */
    put_u16le(p, LINK_CHUNK_MAX);
    memcpy(p + 2, t + LINK_CHUNK_MAX, 10);
    CHECK_EQ(transact(s, CMD_UPLOAD_CHUNK, p, 12).reason, R_OUT_OF_ORDER);
    /* sequence gap */
    r = transact_seq(s, (uint8_t)(seq + 5), CMD_STOP, 0, 0);
    CHECK_EQ(r.reason, R_SEQ_GAP);
    /* commit of the unfinished upload */
    put_u16le(p, crc16_update(0, t, (size_t)n));
    CHECK_EQ(transact(s, CMD_COMMIT, p, 2).reason, R_INCOMPLETE);
    /* oversize */
    put_u16le(p, GT_MAX_BYTES + 1);
    CHECK_EQ(transact(s, CMD_UPLOAD_BEGIN, p, 2).reason, R_TOO_BIG);
    sim_eeprom_get(s, after, size);
    CHECK_MEM(after, before, size, "EEPROM unchanged by refused uploads");
    /* every command and a refused commit ran: the deepest the stack went */
    printf("FIGURE stack_peak_bytes %zu\n", sim_stack_peak(s));
    CHECK(sim_stack_peak(s) > 100 && sim_stack_peak(s) < 4096);
    r = transact(s, CMD_STATUS, 0, 0);
    CHECK_EQ(r.data[0], 1); /* still playing */
    CHECK_EQ(r.data[1], STORE_OK);
    CHECK_EQ(get_u16le(r.data + 2), crc16_update(0, img + STORE_HEADER_BYTES, get_u16le(img + 6)));
    sim_close(s);
    /* and after a reboot the old gait still plays, packet for packet */
    s = sim_open(ELF, after, size);
    check_playback(s, tv, 2.0, "after refused uploads");
    sim_close(s);
    free(before);
    free(after);
    free(img);
}

/* Power lost k EEPROM bytes into a commit: the old gait plays after the reboot. */
static void test_power_cut_mid_commit(void)
{
    const jnode *old = table_named("xl430_quadruped"), *neu = table_named("sts_full");
    uint8_t t[GT_MAX_BYTES], p[2];
    long n = json_hex(json_get(neu, "table"), t, sizeof t);
    size_t size;
    uint8_t *img = commit_image(old, &size), *cut_img = malloc(size);
    long total, cuts[6], c;
    int i;
    /* how many EEPROM bytes a whole commit changes */
    {
        sim_t *s = sim_open(ELF, img, size);
        sim_run_ms(s, 10);
        hello(s);
        CHECK_EQ(upload_only(s, t, (uint16_t)n), R_OK);
        put_u16le(p, crc16_update(0, t, (size_t)n));
        link_encode(++seq, CMD_COMMIT, p, 2, cut_img); /* cut_img as a frame buffer */
        sim_send(s, cut_img, 8);
        total = sim_run_until_eeprom_changes(s, 1 << 20, 16000000ull / 10);
        sim_close(s);
    }
    CHECK(total > 300);
    cuts[0] = 1; cuts[1] = 2; cuts[2] = 100; cuts[3] = total / 2; cuts[4] = total - 2; cuts[5] = total - 1;
    for (i = 0; i < 6; i++) {
        sim_t *s = sim_open(ELF, img, size);
        uint8_t frame[LINK_MAX_FRAME];
        sim_run_ms(s, 10);
        hello(s);
        CHECK_EQ(upload_only(s, t, (uint16_t)n), R_OK);
        link_encode(++seq, CMD_COMMIT, p, 2, frame);
        sim_send(s, frame, 8);
        c = sim_run_until_eeprom_changes(s, cuts[i], 16000000ull / 10);
        CHECK_EQ(c, cuts[i]);
        sim_eeprom_get(s, cut_img, size); /* the power goes here */
        sim_close(s);
        CHECK(memcmp(cut_img, img, size) != 0); /* the EEPROM really is half-written */
        s = sim_open(ELF, cut_img, size);
        check_playback(s, old, 1.0, "old gait after a power cut mid-commit");
        sim_close(s);
    }
    printf("power cut after 1, 2, 100, %ld, %ld, %ld of %ld EEPROM bytes: the old gait played each time\n",
           total / 2, total - 2, total - 1, total);
    free(img);
    free(cut_img);
}

/* The ramp: the board reads each servo's present position, then moves from it to pose 0 in
 * 20 ms steps over ramp_ms, then plays the gait on schedule. */
static void test_ramp_from_present_pose(void)
{
    static span_t sp[4096];
    static responder_t r;
    const jnode *tv = table_named("sts_full");
    uint8_t t[GT_MAX_BYTES];
    long n = json_hex(json_get(tv, "table"), t, sizeof t);
    gait_table_t g;
    size_t size, nb, np, k, j, bad = 0, bad_t = 0;
    uint8_t *img = commit_image(tv, &size);
    sim_t *s = sim_open(ELF, img, size);
    const sim_byte_t *b;
    uint32_t hz = sim_frequency(s);
    uint64_t pose0;
    CHECK_EQ(gt_parse(t, (uint16_t)n, &g), GT_OK);
    memset(&r, 0, sizeof r);
    r.s = s;
    r.protocol = g.protocol;
    r.flags = g.flags;
    for (j = 0; j < g.n_joints; j++)
        r.present[g.ids[j]] = 1000 + 100 * (int32_t)j;
    sim_on_bus_byte(s, respond, &r);
    CHECK_EQ(sim_run_ms(s, 1000), 0);
    b = sim_bus(s, &nb);
    np = packets(b, nb, sp, 4096, g.protocol);
    CHECK_EQ(r.reads, g.n_joints);
    /* 12 reads, torque on, 24 ramp steps, pose 0 at +500 ms and poses 1..4 */
    CHECK(np >= 12 + 1 + 24 + 5);
    if (np < 12 + 1 + 24 + 5)
        return;
    pose0 = b[sp[13 + 24].first].cycle;
    for (k = 0; k < 25; k++) {
        const span_t *p = &sp[13 + k];
        for (j = 0; j < g.n_joints; j++) {
            int64_t from = r.present[g.ids[j]], to = g.ticks[0][j];
            int32_t want = (int32_t)(from + (to - from) * (int64_t)(k + 1) / 25);
            int32_t got = b[p->first + 8 + 3 * j].byte | (b[p->first + 9 + 3 * j].byte << 8);
            if (got != want)
                bad++;
        }
        /* step k + 1 at (k + 1) x 20 ms, pose 0 at 500 ms (pose 0 takes ~45 us more to compute:
         * two 32-bit divisions on an 8-bit core; 100 us allowed) */
        {
            double dt_us = ((double)pose0 - (double)b[p->first].cycle) * 1e6 / hz - (24.0 - k) * 20000.0;
            if (dt_us > 100 || dt_us < -100) {
                if (!bad_t)
                    fprintf(stderr, "ramp step %zu: %.1f us off\n", k + 1, dt_us);
                bad_t++;
            }
        }
    }
    CHECK_EQ(bad, 0);
    CHECK_EQ(bad_t, 0);
    for (k = 0; k < 6 && getenv("RAMP_DEBUG"); k++)
        fprintf(stderr, "packet %zu: %zu bytes at %.1f us after pose 0\n", 13 + 22 + k, sp[13 + 22 + k].n,
                ((double)b[sp[13 + 22 + k].first].cycle - (double)pose0) * 1e6 / hz);
    for (k = 1; k <= 4; k++) /* the gait after the ramp, on schedule */
        CHECK(llabs((long long)(b[sp[13 + 24 + k].first].cycle - pose0) - (long long)k * 100 * (hz / 1000)) < (long long)hz / 10000);
    hello(s);
    CHECK_EQ(transact(s, CMD_STATUS, 0, 0).data[28], 1);
    printf("ramp: %ld present positions read, 24 ramp steps every 20 ms, then the gait on time\n", r.reads);
    printf("FIGURE stack_peak_ramp_bytes %zu\n", sim_stack_peak(s));
    sim_close(s);
    free(img);
}

/* A Protocol 1.0-framed packet of span p: its instruction and first parameter. */
static int p1_is(const sim_byte_t *b, const span_t *p, uint8_t inst, uint8_t addr)
{
    return p->n >= 8 && b[p->first + 4].byte == inst && b[p->first + 5].byte == addr;
}

/* Whether span p holds exactly the n bytes of want. */
static int span_is(const sim_byte_t *b, const span_t *p, const uint8_t *want, size_t n)
{
    size_t i;
    if (p->n != n)
        return 0;
    for (i = 0; i < n; i++)
        if (b[p->first + i].byte != want[i])
            return 0;
    return 1;
}

/* The fault watch on the real ELF (the Python-made table "sts_watched": 4 Feetech servos, one
 * read every 10 ms): 20 s of healthy servos, every pose on time; then servo 3 reports an
 * overload: stand pose, torque off 1 s later, the reason in status. */
static void test_fault_watch(void)
{
    static span_t sp[8192];
    static responder_t r;
    const jnode *tv = table_named("sts_watched");
    uint8_t t[GT_MAX_BYTES], want[PKT_MAX_BYTES];
    long n = json_hex(json_get(tv, "table"), t, sizeof t);
    gait_table_t g;
    size_t size, nb, np, k, j, goals = 0, reads = 0, last_goal = 0, off = 0;
    uint8_t *img = commit_image(tv, &size);
    sim_t *s = sim_open(ELF, img, size);
    const sim_byte_t *b;
    uint32_t hz = sim_frequency(s);
    uint64_t t0 = 0;
    double worst_us = 0, read_us = 0;
    int32_t zero[GT_MAX_JOINTS] = {0};
    reply_t st;
    CHECK_EQ(gt_parse(t, (uint16_t)n, &g), GT_OK);
    CHECK_EQ(g.watch, 1);
    memset(&r, 0, sizeof r);
    r.s = s;
    r.protocol = g.protocol;
    r.flags = g.flags;
    for (j = 0; j < g.n_joints; j++)
        r.present[g.ids[j]] = g.ticks[0][j];
    sim_on_bus_byte(s, respond, &r);
    CHECK_EQ(sim_run_ms(s, 20000 + g.pose_ms / 2), 0);
    b = sim_bus(s, &nb);
    np = packets(b, nb, sp, 8192, g.protocol);
    for (k = 0; k < np; k++) {
        if (p1_is(b, &sp[k], 0x02, (uint8_t)g.watch_addr)) {
            reads++;
        } else if (p1_is(b, &sp[k], 0x83, (uint8_t)g.goal_addr)) {
            double err_us;
            if (!goals)
                t0 = b[sp[k].first].cycle;
            err_us = ((double)b[sp[k].first].cycle - (double)t0 - (double)goals * g.pose_ms * (hz / 1000)) * 1e6 / hz;
            if ((err_us < 0 ? -err_us : err_us) > worst_us)
                worst_us = err_us < 0 ? -err_us : err_us;
            goals++;
        }
    }
    /* a read on the wire: request, the servo's 500 us, reply (simavr: 11 bits a byte) */
    read_us = (double)reads * 500.0 + (double)(reads * 8 + (size_t)r.reply_bytes) * 11e6 / g.baud;
    CHECK_EQ(goals, 20000 / g.pose_ms + 1);
    CHECK(worst_us <= 1000.0);
    CHECK(reads >= 20000u / g.period_ms / 2u && reads <= (20000u + g.pose_ms / 2u) / g.period_ms + 1u);
    hello(s);
    st = transact(s, CMD_STATUS, 0, 0);
    CHECK_EQ(st.data[ST_STATE], APP_PLAYING);
    CHECK_EQ(st.data[ST_FAULT], FAULT_NONE);
    printf("fault watch: %zu reads in 20 s (%.0f a second), %.1f %% of the bus; %zu poses, worst switch error %.1f us\n",
           reads, reads / 20.0, read_us / 200000.0, goals, worst_us);
    printf("FIGURE pose_switch_worst_error_watched_us %.1f\n", worst_us);
    printf("FIGURE watch_bus_percent %.1f\n", read_us / 200000.0);
    /* servo 3 latches an overload: the stand pose, torque off a second later, the reason */
    r.error[3] = 0x20;
    sim_bus_clear(s);
    CHECK_EQ(sim_run_ms(s, 1500), 0);
    b = sim_bus(s, &nb);
    np = packets(b, nb, sp, 8192, g.protocol);
    for (k = 0; k < np; k++) {
        if (p1_is(b, &sp[k], 0x83, (uint8_t)g.goal_addr))
            last_goal = k;
        if (p1_is(b, &sp[k], 0x83, (uint8_t)g.torque_addr))
            off = k;
    }
    n = pkt_sync_write(g.protocol, g.flags, g.goal_addr, g.goal_size, g.ids, g.stand, g.n_joints, want, sizeof want);
    CHECK(span_is(b, &sp[last_goal], want, (size_t)n));
    n = pkt_sync_write(g.protocol, g.flags, g.torque_addr, 1, g.ids, zero, g.n_joints, want, sizeof want);
    CHECK(off > last_goal && span_is(b, &sp[off], want, (size_t)n));
    CHECK_EQ(off + 1, np);
    CHECK(llabs((long long)(b[sp[off].first].cycle - b[sp[last_goal].first].cycle) -
                (long long)WATCH_STAND_MS * (hz / 1000)) < (long long)hz / 1000);
    st = transact(s, CMD_STATUS, 0, 0);
    CHECK_EQ(st.data[ST_STATE], APP_IDLE);
    CHECK_EQ(st.data[ST_FAULT], FAULT_HW_ERROR);
    CHECK_EQ(st.data[ST_FAULT_ID], 3);
    printf("fault watch: servo 3's overload -> stand pose, torque off %.1f ms later, status fault %u servo %u\n",
           (double)(b[sp[off].first].cycle - b[sp[last_goal].first].cycle) * 1000.0 / hz, st.data[ST_FAULT],
           st.data[ST_FAULT_ID]);
    sim_close(s);
    free(img);
}

int main(int argc, char **argv)
{
    jnode *root;
    if (argc < 2) {
        fprintf(stderr, "usage: test_sim FIRMWARE.elf [vectors.json]\n");
        return 2;
    }
    ELF = argv[1];
    root = json_parse_file(argc > 2 ? argv[2] : VECTORS_JSON);
    if (!root)
        return 1;
    TABLES = json_get(root, "tables");
    test_empty_board();
    test_upload_reboot_play_60s();
    test_other_protocols();
    test_refused_uploads();
    test_power_cut_mid_commit();
    test_ramp_from_present_pose();
    test_fault_watch();
    printf("FIGURE stack_peak_after_commit_bytes %zu\n", stack_peak);
    return check_report("test_sim");
}
