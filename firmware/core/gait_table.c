#include "gait_table.h"

#include "bytes.h"

uint16_t gt_size(uint8_t n_joints, uint8_t n_poses)
{
    return (uint16_t)(GT_HEADER_BYTES + n_joints + 4u * n_joints * n_poses);
}

uint16_t gt_watch_size(uint8_t n_joints)
{
    return (uint16_t)(WATCH_BLOCK_BYTES + 4u * n_joints);
}

uint16_t gt_packet_bytes(const gait_table_t *t)
{
    uint16_t per_servo = (uint16_t)(1u + t->goal_size);
    if (t->protocol == GT_PROTO_DXL2)
        return (uint16_t)(14u + per_servo * t->n_joints); /* FF FF FD 00 id len2 inst addr2 size2 .. crc2 */
    return (uint16_t)(8u + per_servo * t->n_joints);      /* FF FF id len inst addr size .. chk */
}

/* True for a baud rate of the protocol file's list (protocol.toml [table] bauds). */
static int baud_supported(uint32_t baud)
{
    static const uint32_t rates[GT_N_BAUDS] = GT_BAUDS;
    size_t i;
    for (i = 0; i < GT_N_BAUDS; i++)
        if (rates[i] == baud)
            return 1;
    return 0;
}

/* Largest servo id the protocol allows (protocol.toml [[protocols]] max_id). */
static uint8_t max_id(uint8_t protocol)
{
    if (protocol == GT_PROTO_DXL2)
        return GT_MAX_ID_DXL2;
    return protocol == GT_PROTO_DXL1 ? GT_MAX_ID_DXL1 : GT_MAX_ID_FEETECH;
}

/* True when goal v fits the table's goal register (Feetech: sign-magnitude, 0..32767 only). */
static int tick_fits(const gait_table_t *t, int32_t v)
{
    int32_t hi = t->protocol == GT_PROTO_FEETECH ? (int32_t)GT_FEETECH_GOAL_MAX : 0xFFFF;
    return t->goal_size != 2 || (v >= 0 && v <= hi);
}

/* Check the fault-watch block: a read the protocol can frame, fields inside it, a stand pose
 * the goal register takes. */
static enum gt_error validate_watch(const gait_table_t *t)
{
    uint8_t j;
    if (t->watch_len < 1 || t->watch_len > WATCH_MAX_READ || t->pos_off + t->goal_size > t->watch_len ||
        (t->load_off != WATCH_NO_LOAD && t->load_off + 2u > t->watch_len) || t->load_sign > 15 ||
        t->silent_max < 1 || t->period_ms < 1 ||
        (t->protocol != GT_PROTO_DXL2 && t->watch_addr + t->watch_len > 256u))
        return GT_ERR_WATCH;
    for (j = 0; j < t->n_joints; j++)
        if (!tick_fits(t, t->stand[j]))
            return GT_ERR_TICK;
    return GT_OK;
}

enum gt_error gt_validate(const gait_table_t *t)
{
    uint8_t p, j, k;
    uint32_t packet_us;
    if (t->protocol < GT_PROTO_DXL1 || t->protocol > GT_PROTO_FEETECH)
        return GT_ERR_PROTOCOL;
    if (t->flags & ~GT_FLAG_BIG_ENDIAN)
        return GT_ERR_PROTOCOL;
    if ((t->flags & GT_FLAG_BIG_ENDIAN) && t->protocol != GT_PROTO_FEETECH)
        return GT_ERR_PROTOCOL; /* only Feetech SCS servos are big-endian */
    if (t->n_joints < 1 || t->n_joints > GT_MAX_JOINTS)
        return GT_ERR_JOINTS;
    if (t->n_poses < 1 || t->n_poses > GT_MAX_POSES)
        return GT_ERR_POSES;
    if (t->goal_size != 2 && t->goal_size != 4)
        return GT_ERR_GOAL;
    if (t->protocol != GT_PROTO_DXL2 &&
        (t->goal_size != 2 || t->goal_addr > 255 ||
         (t->torque_addr != GT_NO_REGISTER && t->torque_addr > 255) ||
         (t->present_addr != GT_NO_REGISTER && t->present_addr > 255)))
        return GT_ERR_GOAL; /* Protocol 1.0 framing: one address byte, 2-byte goals */
    if (t->pose_ms < GT_MIN_POSE_MS || t->pose_ms > GT_MAX_POSE_MS)
        return GT_ERR_PERIOD;
    if (!baud_supported(t->baud))
        return GT_ERR_BAUD;
    /* One packet must fit well inside a pose: 10 bits a byte, worst-case stuffing, x2 margin. */
    packet_us = (uint32_t)((gt_packet_bytes(t) + t->n_joints) * 10ull * 1000000ull / t->baud);
    if (2ull * packet_us > 1000ull * t->pose_ms)
        return GT_ERR_PERIOD;
    for (j = 0; j < t->n_joints; j++) {
        if (t->ids[j] > max_id(t->protocol))
            return GT_ERR_ID;
        for (k = 0; k < j; k++)
            if (t->ids[k] == t->ids[j])
                return GT_ERR_ID;
    }
    for (p = 0; p < t->n_poses; p++)
        for (j = 0; j < t->n_joints; j++)
            if (!tick_fits(t, t->ticks[p][j]))
                return GT_ERR_TICK;
    return t->watch ? validate_watch(t) : GT_OK;
}

/* Read the fault-watch block at q (present: the table is long enough to have one). */
static void parse_watch(gait_table_t *t, const uint8_t *q, int present)
{
    uint8_t j;
    t->watch = (uint8_t)(present != 0);
    t->watch_addr = present ? get_u16le(q) : GT_NO_REGISTER;
    t->watch_len = present ? q[2] : 0;
    t->pos_off = present ? q[3] : 0;
    t->load_off = present ? q[4] : WATCH_NO_LOAD;
    t->load_sign = present ? q[5] : 15;
    t->load_limit = present ? get_u16le(q + 6) : 0;
    t->pos_err = present ? get_u16le(q + 8) : 0;
    t->stall_ms = present ? get_u16le(q + 10) : 0;
    t->silent_max = present ? q[12] : 0;
    t->period_ms = present ? q[13] : 0;
    t->hw_mask = present ? q[14] : 0;
    for (j = 0; j < GT_MAX_JOINTS; j++)
        t->stand[j] = present && j < t->n_joints ? (int32_t)get_u32le(q + WATCH_BLOCK_BYTES + 4u * j) : 0;
}

enum gt_error gt_parse(const uint8_t *buf, uint16_t n, gait_table_t *out)
{
    gait_table_t t;
    uint8_t p, j;
    const uint8_t *q;
    enum gt_error err;
    if (n < GT_HEADER_BYTES)
        return GT_ERR_LENGTH;
    if (buf[GTH_FORMAT] != GT_FORMAT)
        return GT_ERR_FORMAT;
    t.protocol = buf[GTH_PROTOCOL];
    t.flags = buf[GTH_FLAGS];
    t.n_joints = buf[GTH_N_JOINTS];
    t.n_poses = buf[GTH_N_POSES];
    t.goal_size = buf[GTH_GOAL_SIZE];
    t.goal_addr = get_u16le(buf + GTH_GOAL_ADDR);
    t.pose_ms = get_u16le(buf + GTH_POSE_MS);
    t.ramp_ms = get_u16le(buf + GTH_RAMP_MS);
    t.baud = get_u32le(buf + GTH_BAUD);
    t.torque_addr = get_u16le(buf + GTH_TORQUE_ADDR);
    t.present_addr = get_u16le(buf + GTH_PRESENT_ADDR);
    if (t.n_joints < 1 || t.n_joints > GT_MAX_JOINTS)
        return GT_ERR_JOINTS;
    if (t.n_poses < 1 || t.n_poses > GT_MAX_POSES)
        return GT_ERR_POSES;
    if (n != gt_size(t.n_joints, t.n_poses) && n != gt_size(t.n_joints, t.n_poses) + gt_watch_size(t.n_joints))
        return GT_ERR_LENGTH;
    for (j = 0; j < GT_MAX_JOINTS; j++)
        t.ids[j] = j < t.n_joints ? buf[GT_HEADER_BYTES + j] : 0;
    q = buf + GT_HEADER_BYTES + t.n_joints;
    for (p = 0; p < GT_MAX_POSES; p++) {
        for (j = 0; j < GT_MAX_JOINTS; j++) {
            if (p < t.n_poses && j < t.n_joints) {
                t.ticks[p][j] = (int32_t)get_u32le(q);
                q += 4;
            } else {
                t.ticks[p][j] = 0;
            }
        }
    }
    parse_watch(&t, q, n != gt_size(t.n_joints, t.n_poses));
    err = gt_validate(&t);
    if (err == GT_OK)
        *out = t;
    return err;
}

/* Write the fault-watch block at q. */
static void serialise_watch(const gait_table_t *t, uint8_t *q)
{
    uint8_t j;
    put_u16le(q, t->watch_addr);
    q[2] = t->watch_len;
    q[3] = t->pos_off;
    q[4] = t->load_off;
    q[5] = t->load_sign;
    put_u16le(q + 6, t->load_limit);
    put_u16le(q + 8, t->pos_err);
    put_u16le(q + 10, t->stall_ms);
    q[12] = t->silent_max;
    q[13] = t->period_ms;
    q[14] = t->hw_mask;
    for (j = 0; j < t->n_joints; j++)
        put_u32le(q + WATCH_BLOCK_BYTES + 4u * j, (uint32_t)t->stand[j]);
}

uint16_t gt_serialise(const gait_table_t *t, uint8_t *buf, uint16_t cap)
{
    uint16_t n = (uint16_t)(gt_size(t->n_joints, t->n_poses) + (t->watch ? gt_watch_size(t->n_joints) : 0u));
    uint8_t p, j;
    uint8_t *q;
    if (t->n_joints > GT_MAX_JOINTS || t->n_poses > GT_MAX_POSES || cap < n)
        return 0;
    buf[GTH_FORMAT] = GT_FORMAT;
    buf[GTH_PROTOCOL] = t->protocol;
    buf[GTH_FLAGS] = t->flags;
    buf[GTH_N_JOINTS] = t->n_joints;
    buf[GTH_N_POSES] = t->n_poses;
    buf[GTH_GOAL_SIZE] = t->goal_size;
    put_u16le(buf + GTH_GOAL_ADDR, t->goal_addr);
    put_u16le(buf + GTH_POSE_MS, t->pose_ms);
    put_u16le(buf + GTH_RAMP_MS, t->ramp_ms);
    put_u32le(buf + GTH_BAUD, t->baud);
    put_u16le(buf + GTH_TORQUE_ADDR, t->torque_addr);
    put_u16le(buf + GTH_PRESENT_ADDR, t->present_addr);
    for (j = 0; j < t->n_joints; j++)
        buf[GT_HEADER_BYTES + j] = t->ids[j];
    q = buf + GT_HEADER_BYTES + t->n_joints;
    for (p = 0; p < t->n_poses; p++)
        for (j = 0; j < t->n_joints; j++, q += 4)
            put_u32le(q, (uint32_t)t->ticks[p][j]);
    if (t->watch)
        serialise_watch(t, q);
    return n;
}
