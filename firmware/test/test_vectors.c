/* The firmware's encoders against the shared vectors (firmware/vectors/vectors.json), which
 * hold what dynamixel_sdk / scservo_sdk put on the wire and what gaitbot.board frames. */
#include <stdlib.h>

#include "check.h"
#include "json_min.h"

#include "crc16.h"
#include "gait_table.h"
#include "link.h"
#include "packets.h"
#include "servo_read.h"

static void test_crc(const jnode *v)
{
    size_t i;
    unsigned char buf[512];
    for (i = 0; i < json_len(v); i++) {
        const jnode *c = json_at(v, i);
        long n = json_hex(json_get(c, "data"), buf, sizeof buf);
        CHECK(n >= 0);
        CHECK_EQ(crc16_update(0, buf, (size_t)n), (long long)json_get(c, "crc")->num);
    }
}

static void test_sync_writes(const jnode *v)
{
    size_t i, k;
    for (i = 0; i < json_len(v); i++) {
        const jnode *c = json_at(v, i);
        const jnode *ids = json_get(c, "ids"), *vals = json_get(c, "values");
        uint8_t id[GT_MAX_JOINTS], want[PKT_MAX_BYTES], got[PKT_MAX_BYTES];
        int32_t val[GT_MAX_JOINTS];
        long n = json_hex(json_get(c, "packet"), want, sizeof want);
        uint16_t m;
        size_t count = json_len(ids);
        CHECK(count <= GT_MAX_JOINTS && count == json_len(vals));
        for (k = 0; k < count; k++) {
            id[k] = (uint8_t)json_at(ids, k)->num;
            val[k] = (int32_t)(long long)json_at(vals, k)->num;
        }
        m = pkt_sync_write((uint8_t)json_get(c, "protocol")->num,
                           json_get(c, "big_endian")->num ? GT_FLAG_BIG_ENDIAN : 0,
                           (uint16_t)json_get(c, "address")->num, (uint8_t)json_get(c, "size")->num,
                           id, val, (uint8_t)count, got, sizeof got);
        CHECK_EQ(m, n);
        CHECK_MEM(got, want, (size_t)n, json_get(c, "name")->str);
    }
}

/* The fault-watch block Python wrote (null: none) is the one gt_parse read. */
static void check_watch(const jnode *w, const gait_table_t *t, const char *name)
{
    size_t j;
    const jnode *load;
    CHECK(w != NULL);
    if (!w || w->type == J_NULL) {
        CHECK_EQ(t->watch, 0);
        return;
    }
    if (!t->watch)
        fprintf(stderr, "table %s: no watch block parsed\n", name);
    CHECK_EQ(t->watch, 1);
    CHECK_EQ(t->watch_addr, json_get(w, "address")->num);
    CHECK_EQ(t->watch_len, json_get(w, "length")->num);
    CHECK_EQ(t->pos_off, json_get(w, "position_offset")->num);
    load = json_get(w, "load_offset");
    CHECK_EQ(t->load_off, load->type == J_NULL ? WATCH_NO_LOAD : (unsigned)load->num);
    CHECK_EQ(t->load_sign, json_get(w, "load_sign_bit")->num);
    CHECK_EQ(t->load_limit, json_get(w, "load_limit")->num);
    CHECK_EQ(t->pos_err, json_get(w, "position_error")->num);
    CHECK_EQ(t->stall_ms, json_get(w, "stall_ms")->num);
    CHECK_EQ(t->silent_max, json_get(w, "silent_max")->num);
    CHECK_EQ(t->period_ms, json_get(w, "period_ms")->num);
    CHECK_EQ(t->hw_mask, json_get(w, "hw_mask")->num);
    CHECK_EQ(json_len(json_get(w, "stand")), t->n_joints);
    for (j = 0; j < t->n_joints; j++)
        CHECK_EQ(t->stand[j], json_at(json_get(w, "stand"), j)->num);
}

static void test_tables(const jnode *v)
{
    size_t i, p;
    for (i = 0; i < json_len(v); i++) {
        const jnode *c = json_at(v, i);
        const char *name = json_get(c, "name")->str;
        uint8_t buf[GT_MAX_BYTES + 8], again[GT_MAX_BYTES + 8];
        long n = json_hex(json_get(c, "table"), buf, sizeof buf);
        gait_table_t t;
        enum gt_error err = gt_parse(buf, (uint16_t)n, &t);
        int want_err = (int)json_get(c, "error")->num;
        if ((int)err != want_err)
            fprintf(stderr, "table %s: gt_parse gave %d, expected %d\n", name, err, want_err);
        CHECK_EQ(err, want_err);
        if (want_err != 0 || err != GT_OK)
            continue;
        CHECK_EQ(t.protocol, json_get(c, "protocol")->num);
        CHECK_EQ(t.n_joints, json_get(c, "n_joints")->num);
        CHECK_EQ(t.n_poses, json_get(c, "n_poses")->num);
        CHECK_EQ(t.pose_ms, json_get(c, "pose_ms")->num);
        CHECK_EQ(t.ramp_ms, json_get(c, "ramp_ms")->num);
        CHECK_EQ(t.baud, json_get(c, "baud")->num);
        CHECK_EQ(gt_serialise(&t, again, sizeof again), n);
        CHECK_MEM(again, buf, (size_t)n, name);
        CHECK_EQ(t.torque_addr, json_get(c, "torque_address")->num);
        CHECK_EQ(t.present_addr, json_get(c, "present_address")->num);
        {
            uint8_t want[PKT_MAX_BYTES], got[PKT_MAX_BYTES];
            int32_t on[GT_MAX_JOINTS];
            long w = json_hex(json_get(c, "torque_packet"), want, sizeof want);
            uint16_t g;
            for (p = 0; p < GT_MAX_JOINTS; p++)
                on[p] = 1;
            g = pkt_sync_write(t.protocol, t.flags, t.torque_addr, 1, t.ids, on, t.n_joints, got, sizeof got);
            CHECK_EQ(g, w);
            CHECK_MEM(got, want, (size_t)w, "torque packet");
        }
        check_watch(json_get(c, "watch"), &t, name);
        CHECK_EQ(json_len(json_get(c, "pose_packets")), t.n_poses);
        for (p = 0; p < t.n_poses; p++) {
            uint8_t want[PKT_MAX_BYTES], got[PKT_MAX_BYTES];
            long w = json_hex(json_at(json_get(c, "pose_packets"), p), want, sizeof want);
            uint16_t g = pkt_pose(&t, t.ticks[p], got, sizeof got);
            CHECK_EQ(g, w);
            CHECK_MEM(got, want, (size_t)w, name);
            /* gt_packet_bytes is the unstuffed length, used to budget the wire time */
            CHECK(g >= gt_packet_bytes(&t));
        }
    }
}

static void test_frames(const jnode *v)
{
    size_t i, k;
    for (i = 0; i < json_len(v); i++) {
        const jnode *c = json_at(v, i);
        uint8_t payload[LINK_MAX_PAYLOAD], want[LINK_MAX_FRAME], got[LINK_MAX_FRAME];
        long pn = json_hex(json_get(c, "payload"), payload, sizeof payload);
        long fn = json_hex(json_get(c, "frame"), want, sizeof want);
        uint8_t seq = (uint8_t)json_get(c, "seq")->num, cmd = (uint8_t)json_get(c, "cmd")->num;
        link_parser_t lp;
        enum link_event ev = LINK_NONE;
        CHECK_EQ(link_encode(seq, cmd, payload, (uint8_t)pn, got), fn);
        CHECK_MEM(got, want, (size_t)fn, "frame");
        /* and the parser reads the Python-encoded frame back */
        link_init(&lp);
        for (k = 0; k < (size_t)fn; k++) {
            ev = link_feed(&lp, want[k], 0);
            if (k + 1 < (size_t)fn)
                CHECK_EQ(ev, LINK_NONE);
        }
        CHECK_EQ(ev, LINK_FRAME);
        CHECK_EQ(lp.frame.seq, seq);
        CHECK_EQ(lp.frame.cmd, cmd);
        CHECK_EQ(lp.frame.len, pn);
        CHECK_MEM(lp.frame.payload, payload, (size_t)pn, "parsed payload");
    }
}

/* Read requests byte-identical to the SDKs' readTx; the emulator's replies decode to the position. */
static void test_reads(const jnode *v)
{
    size_t i;
    for (i = 0; i < json_len(v); i++) {
        const jnode *c = json_at(v, i);
        uint8_t want[32], got[32], rep[32];
        uint8_t proto = (uint8_t)json_get(c, "protocol")->num, id = (uint8_t)json_get(c, "id")->num;
        uint8_t size = (uint8_t)json_get(c, "size")->num;
        uint8_t flags = json_get(c, "big_endian")->num ? GT_FLAG_BIG_ENDIAN : 0;
        long w = json_hex(json_get(c, "request"), want, sizeof want);
        long rn = json_hex(json_get(c, "reply"), rep, sizeof rep);
        uint16_t g = pkt_read(proto, id, (uint16_t)json_get(c, "address")->num, size, got, sizeof got);
        int32_t value = -1;
        CHECK_EQ(g, w);
        CHECK_MEM(got, want, (size_t)w, json_get(c, "name")->str);
        CHECK_EQ(rn, pkt_read_reply_bytes(proto, size));
        CHECK(pkt_read_value(proto, flags, id, size, rep, (uint16_t)rn, &value));
        CHECK_EQ(value, json_get(c, "position")->num);
        /* a damaged reply, a reply from another servo, a short reply: refused */
        rep[rn - 2] ^= 1;
        CHECK(!pkt_read_value(proto, flags, id, size, rep, (uint16_t)rn, &value));
        rep[rn - 2] ^= 1;
        CHECK(!pkt_read_value(proto, flags, (uint8_t)(id + 1), size, rep, (uint16_t)rn, &value));
        CHECK(!pkt_read_value(proto, flags, id, size, rep, (uint16_t)(rn - 1), &value));
    }
}

int main(int argc, char **argv)
{
    const char *path = argc > 1 ? argv[1] : "vectors/vectors.json";
    jnode *root = json_parse_file(path);
    const char *keys[] = {"crc16", "sync_write", "tables", "frames", "reads"};
    size_t i;
    if (!root) {
        printf("test_vectors: cannot read %s\n", path);
        return 1;
    }
    for (i = 0; i < 5; i++) {
        CHECK(json_get(root, keys[i]) != NULL);
        CHECK(json_len(json_get(root, keys[i])) > 0);
    }
    test_crc(json_get(root, "crc16"));
    test_sync_writes(json_get(root, "sync_write"));
    test_tables(json_get(root, "tables"));
    test_frames(json_get(root, "frames"));
    test_reads(json_get(root, "reads"));
    return check_report("test_vectors");
}
