/* The host link framing (firmware/PROTOCOL.md has the whole wire format).
 *
 *   A5 | len | seq | cmd | payload[len] | crc_lo crc_hi
 *
 * len counts the payload only (0..LINK_MAX_PAYLOAD); the CRC-16 (crc16.h) covers len, seq,
 * cmd and the payload. A reply echoes seq and sets bit 7 of cmd; its first payload byte is a
 * reason code (LINK_OK or why the command was refused). */
#ifndef GB_LINK_H
#define GB_LINK_H

#include <stdint.h>

#include "protocol_gen.h" /* LINK_* limits, enum link_cmd, enum link_reason */

#define LINK_MAX_FRAME (LINK_MAX_PAYLOAD + LINK_OVERHEAD)

typedef struct {
    uint8_t seq;
    uint8_t cmd;
    uint8_t len;
    uint8_t payload[LINK_MAX_PAYLOAD];
} link_frame_t;

enum link_event { LINK_NONE = 0, LINK_FRAME = 1, LINK_ERROR = 2 };

typedef struct {
    uint8_t state;
    uint8_t got;            /* payload bytes so far */
    uint16_t crc_rx;
    uint32_t last_ms;
    link_frame_t frame;     /* the frame being read / just read */
    uint8_t error;          /* enum link_reason of the last LINK_ERROR */
} link_parser_t;

void link_init(link_parser_t *lp);

/* Feed one byte received at now_ms. Returns LINK_FRAME when lp->frame holds a whole good
 * frame, LINK_ERROR when a frame was dropped (lp->error says why), else LINK_NONE. */
enum link_event link_feed(link_parser_t *lp, uint8_t b, uint32_t now_ms);

/* Call now and then: a frame left half-read for LINK_TIMEOUT_MS is dropped (LINK_ERROR). */
enum link_event link_poll(link_parser_t *lp, uint32_t now_ms);

/* Encode a frame into out (LINK_MAX_FRAME bytes); returns its length, 0 if len too big. */
uint8_t link_encode(uint8_t seq, uint8_t cmd, const uint8_t *payload, uint8_t len, uint8_t *out);

#endif
