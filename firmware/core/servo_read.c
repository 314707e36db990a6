#include "servo_read.h"

#include "crc16.h"
#include "gait_table.h"

#define INST_READ 0x02
#define INST_STATUS 0x55

uint16_t pkt_read(uint8_t protocol, uint8_t id, uint16_t addr, uint8_t size, uint8_t *out, uint16_t cap)
{
    uint16_t crc;
    uint8_t i, sum = 0;
    if (protocol == GT_PROTO_DXL2) {
        if (cap < 14)
            return 0;
        out[0] = 0xFF; out[1] = 0xFF; out[2] = 0xFD; out[3] = 0x00;
        out[4] = id; out[5] = 7; out[6] = 0; out[7] = INST_READ;
        out[8] = (uint8_t)addr; out[9] = (uint8_t)(addr >> 8);
        out[10] = size; out[11] = 0;
        crc = crc16_update(0, out, 12); /* no parameter here can form FF FF FD: no stuffing */
        out[12] = (uint8_t)crc;
        out[13] = (uint8_t)(crc >> 8);
        return 14;
    }
    if (cap < 8 || addr > 255)
        return 0;
    out[0] = 0xFF; out[1] = 0xFF; out[2] = id; out[3] = 4; out[4] = INST_READ;
    out[5] = (uint8_t)addr; out[6] = size;
    for (i = 2; i < 7; i++)
        sum = (uint8_t)(sum + out[i]);
    out[7] = (uint8_t)~sum;
    return 8;
}

uint16_t pkt_read_reply_bytes(uint8_t protocol, uint8_t size)
{
    return (uint16_t)(protocol == GT_PROTO_DXL2 ? 11u + size : 6u + size);
}

const uint8_t *pkt_read_reply(uint8_t protocol, uint8_t id, uint8_t size, const uint8_t *buf, uint16_t n,
                              uint8_t *error)
{
    uint8_t i, sum = 0;
    if (size < 1 || n != pkt_read_reply_bytes(protocol, size))
        return 0;
    if (protocol == GT_PROTO_DXL2) {
        uint16_t crc = crc16_update(0, buf, (uint16_t)(n - 2u));
        if (buf[0] != 0xFF || buf[1] != 0xFF || buf[2] != 0xFD || buf[3] != 0 || buf[4] != id ||
            buf[5] != 4u + size || buf[6] != 0 || buf[7] != INST_STATUS ||
            buf[n - 2] != (uint8_t)crc || buf[n - 1] != (uint8_t)(crc >> 8))
            return 0;
        *error = buf[8];
        return buf + 9;
    }
    for (i = 2; i < n - 1u; i++)
        sum = (uint8_t)(sum + buf[i]);
    sum = (uint8_t)~sum; /* the checksum */
    if (buf[0] != 0xFF || buf[1] != 0xFF || buf[2] != id || buf[3] != size + 2u || buf[n - 1] != sum)
        return 0;
    *error = buf[4];
    return buf + 5;
}

int32_t pkt_value(uint8_t protocol, uint8_t flags, uint8_t size, const uint8_t *d)
{
    uint32_t u = 0;
    uint8_t i;
    if (protocol == GT_PROTO_DXL2) {
        for (i = 0; i < size; i++)
            u |= (uint32_t)d[i] << (8 * i);
        return size == 4 ? (int32_t)u : (int32_t)(uint16_t)u;
    }
    if (protocol == GT_PROTO_FEETECH && (flags & GT_FLAG_BIG_ENDIAN))
        u = ((uint32_t)d[0] << 8) | d[1];
    else
        u = (uint32_t)d[0] | ((uint32_t)d[1] << 8);
    if (protocol == GT_PROTO_FEETECH && (u & 0x8000u))
        return -(int32_t)(u & 0x7FFFu); /* sign-magnitude */
    return (int32_t)u;
}

int pkt_read_value(uint8_t protocol, uint8_t flags, uint8_t id, uint8_t size,
                   const uint8_t *buf, uint16_t n, int32_t *value)
{
    uint8_t error = 0;
    const uint8_t *d = (size == 2 || size == 4) ? pkt_read_reply(protocol, id, size, buf, n, &error) : 0;
    /* Dynamixel 2.0: bit 7 of the error byte is a hardware alert, the position is still good */
    if (!d || (protocol == GT_PROTO_DXL2 ? (error & 0x7F) : error) != 0)
        return 0;
    *value = pkt_value(protocol, flags, size, d);
    return 1;
}
