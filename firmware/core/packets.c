#include "packets.h"

#include "crc16.h"

#define INST_SYNC_WRITE 0x83
#define BROADCAST_ID 0xFE

/* Append one goal value of `size` bytes in the requested byte order. */
static uint8_t *put_value(uint8_t *q, int32_t v, uint8_t size, int big_endian)
{
    uint32_t u = (uint32_t)v;
    uint8_t i;
    for (i = 0; i < size; i++) {
        uint8_t shift = (uint8_t)(8 * (big_endian ? size - 1 - i : i));
        *q++ = (uint8_t)(u >> shift);
    }
    return q;
}

/* Protocol 1.0 framing (Dynamixel 1.0 and Feetech). */
static uint16_t sync_write_p1(uint8_t flags, uint16_t addr, uint8_t size, const uint8_t *ids,
                              const int32_t *values, uint8_t n, uint8_t *out, uint16_t cap)
{
    uint16_t len = (uint16_t)(8u + (1u + size) * n);
    uint8_t *q = out;
    uint8_t sum = 0;
    uint16_t i;
    if (len > cap || addr > 255 || len - 4u > 255u)
        return 0;
    *q++ = 0xFF;
    *q++ = 0xFF;
    *q++ = BROADCAST_ID;
    *q++ = (uint8_t)(len - 4u); /* instruction + params + checksum */
    *q++ = INST_SYNC_WRITE;
    *q++ = (uint8_t)addr;
    *q++ = size;
    for (i = 0; i < n; i++) {
        *q++ = ids[i];
        q = put_value(q, values[i], size, flags & GT_FLAG_BIG_ENDIAN);
    }
    for (i = 2; i < len - 1u; i++)
        sum = (uint8_t)(sum + out[i]);
    *q = (uint8_t)~sum;
    return len;
}

/* Protocol 2.0: build unstuffed, then stuff from the instruction on, as the SDK does. */
static uint16_t sync_write_p2(uint16_t addr, uint8_t size, const uint8_t *ids,
                              const int32_t *values, uint8_t n, uint8_t *out, uint16_t cap)
{
    uint8_t raw[PKT_MAX_BYTES];
    uint16_t body = (uint16_t)(5u + (1u + size) * n); /* inst addr2 size2 params */
    uint16_t rawlen = (uint16_t)(7u + body);         /* header 7, without crc */
    uint16_t i, o, crc, stuffed_len;
    uint8_t *q = raw;
    if (rawlen + 2u > sizeof raw)
        return 0;
    *q++ = 0xFF;
    *q++ = 0xFF;
    *q++ = 0xFD;
    *q++ = 0x00;
    *q++ = BROADCAST_ID;
    *q++ = (uint8_t)(body + 2u);
    *q++ = (uint8_t)((body + 2u) >> 8);
    *q++ = INST_SYNC_WRITE;
    *q++ = (uint8_t)addr;
    *q++ = (uint8_t)(addr >> 8);
    *q++ = size;
    *q++ = 0;
    for (i = 0; i < n; i++) {
        *q++ = ids[i];
        q = put_value(q, values[i], size, 0);
    }
    if (cap < 7u)
        return 0;
    for (o = 0; o < 7; o++)
        out[o] = raw[o];
    for (i = 7; i < rawlen; i++) {
        if (o >= cap)
            return 0;
        out[o++] = raw[i];
        if (raw[i] == 0xFD && raw[i - 1] == 0xFF && raw[i - 2] == 0xFF) {
            if (o >= cap)
                return 0;
            out[o++] = 0xFD;
        }
    }
    if (o + 2u > cap)
        return 0;
    stuffed_len = (uint16_t)(o - 7u + 2u);
    out[5] = (uint8_t)stuffed_len;
    out[6] = (uint8_t)(stuffed_len >> 8);
    crc = crc16_update(0, out, o);
    out[o++] = (uint8_t)crc;
    out[o++] = (uint8_t)(crc >> 8);
    return o;
}

uint16_t pkt_sync_write(uint8_t protocol, uint8_t flags, uint16_t addr, uint8_t size,
                        const uint8_t *ids, const int32_t *values, uint8_t n,
                        uint8_t *out, uint16_t cap)
{
    if (n == 0 || (size != 1 && size != 2 && size != 4))
        return 0;
    switch (protocol) {
    case GT_PROTO_DXL2:
        return sync_write_p2(addr, size, ids, values, n, out, cap);
    case GT_PROTO_DXL1:
        return sync_write_p1(0, addr, size, ids, values, n, out, cap);
    case GT_PROTO_FEETECH:
        return sync_write_p1(flags, addr, size, ids, values, n, out, cap);
    default:
        return 0;
    }
}

uint16_t pkt_pose(const gait_table_t *t, const int32_t *goals, uint8_t *out, uint16_t cap)
{
    return pkt_sync_write(t->protocol, t->flags, t->goal_addr, t->goal_size, t->ids, goals,
                          t->n_joints, out, cap);
}
