#include "link.h"

#include "crc16.h"

enum { S_START, S_LEN, S_SEQ, S_CMD, S_PAYLOAD, S_CRC_LO, S_CRC_HI };

void link_init(link_parser_t *lp)
{
    lp->state = S_START;
    lp->got = 0;
    lp->crc_rx = 0;
    lp->last_ms = 0;
    lp->error = R_OK;
}

/* CRC over len, seq, cmd, payload of the frame held in lp. */
static uint16_t frame_crc(const link_frame_t *f)
{
    uint8_t head[3];
    uint16_t crc;
    head[0] = f->len;
    head[1] = f->seq;
    head[2] = f->cmd;
    crc = crc16_update(0, head, 3);
    return crc16_update(crc, f->payload, f->len);
}

/* Drop the frame in progress and report why. */
static enum link_event fail(link_parser_t *lp, uint8_t reason)
{
    lp->state = S_START;
    lp->error = reason;
    return LINK_ERROR;
}

enum link_event link_feed(link_parser_t *lp, uint8_t b, uint32_t now_ms)
{
    enum link_event ev = link_poll(lp, now_ms);
    if (ev != LINK_NONE) {
        /* The stale frame is reported; this byte starts afresh on the next call. */
        lp->last_ms = now_ms;
        if (b == LINK_START)
            lp->state = S_LEN;
        return ev;
    }
    lp->last_ms = now_ms;
    switch (lp->state) {
    case S_START:
        if (b == LINK_START)
            lp->state = S_LEN;
        return LINK_NONE; /* bytes between frames are noise: skipped */
    case S_LEN:
        if (b > LINK_MAX_PAYLOAD)
            return fail(lp, R_BAD_LENGTH);
        lp->frame.len = b;
        lp->state = S_SEQ;
        return LINK_NONE;
    case S_SEQ:
        lp->frame.seq = b;
        lp->state = S_CMD;
        return LINK_NONE;
    case S_CMD:
        lp->frame.cmd = b;
        lp->got = 0;
        lp->state = lp->frame.len ? S_PAYLOAD : S_CRC_LO;
        return LINK_NONE;
    case S_PAYLOAD:
        lp->frame.payload[lp->got++] = b;
        if (lp->got == lp->frame.len)
            lp->state = S_CRC_LO;
        return LINK_NONE;
    case S_CRC_LO:
        lp->crc_rx = b;
        lp->state = S_CRC_HI;
        return LINK_NONE;
    default: /* S_CRC_HI */
        lp->crc_rx |= (uint16_t)((uint16_t)b << 8);
        lp->state = S_START;
        if (lp->crc_rx != frame_crc(&lp->frame))
            return fail(lp, R_BAD_CRC);
        return LINK_FRAME;
    }
}

enum link_event link_poll(link_parser_t *lp, uint32_t now_ms)
{
    if (lp->state != S_START && (uint32_t)(now_ms - lp->last_ms) > LINK_TIMEOUT_MS)
        return fail(lp, R_TIMEOUT);
    return LINK_NONE;
}

uint8_t link_encode(uint8_t seq, uint8_t cmd, const uint8_t *payload, uint8_t len, uint8_t *out)
{
    link_frame_t f;
    uint8_t i;
    uint16_t crc;
    if (len > LINK_MAX_PAYLOAD)
        return 0;
    f.len = len;
    f.seq = seq;
    f.cmd = cmd;
    for (i = 0; i < len; i++)
        f.payload[i] = payload[i];
    crc = frame_crc(&f);
    out[0] = LINK_START;
    out[1] = len;
    out[2] = seq;
    out[3] = cmd;
    for (i = 0; i < len; i++)
        out[4 + i] = payload[i];
    out[4 + len] = (uint8_t)crc;
    out[5 + len] = (uint8_t)(crc >> 8);
    return (uint8_t)(len + LINK_OVERHEAD);
}
