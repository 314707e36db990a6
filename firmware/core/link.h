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

#define LINK_START 0xA5
#define LINK_MAX_PAYLOAD 64
#define LINK_OVERHEAD 6
#define LINK_MAX_FRAME (LINK_MAX_PAYLOAD + LINK_OVERHEAD)
#define LINK_TIMEOUT_MS 50   /* a frame whose next byte is this late is dropped */
#define LINK_REPLY_BIT 0x80
#define LINK_NAK 0xFF        /* reply cmd for a frame that could not be read */
#define LINK_PROTOCOL_VERSION 1
#define LINK_CHUNK_MAX 48    /* gait-table bytes per upload chunk */

/* Commands (host -> board). */
enum link_cmd {
    CMD_HELLO = 0x01,        /* -> version, board, capacity; resynchronises seq */
    CMD_UPLOAD_BEGIN = 0x02, /* u16 total bytes */
    CMD_UPLOAD_CHUNK = 0x03, /* u16 offset, data[1..LINK_CHUNK_MAX] */
    CMD_COMMIT = 0x04,       /* u16 crc16 of the whole table */
    CMD_PLAY = 0x05,
    CMD_STOP = 0x06,
    CMD_STATUS = 0x07
};

/* Reason codes: the first payload byte of every reply. */
enum link_reason {
    R_OK = 0,
    R_BAD_CRC = 1,       /* frame CRC wrong: resend */
    R_BAD_LENGTH = 2,    /* len over LINK_MAX_PAYLOAD, or wrong for the command */
    R_TIMEOUT = 3,       /* frame cut short */
    R_SEQ_GAP = 4,       /* seq is not last + 1 */
    R_NOT_SYNCED = 5,    /* send hello first */
    R_UNKNOWN_CMD = 6,
    R_TOO_BIG = 7,       /* table over capacity or chunk past the announced total */
    R_OUT_OF_ORDER = 8,  /* chunk offset is not the next byte expected */
    R_NO_UPLOAD = 9,     /* chunk or commit without upload_begin */
    R_INCOMPLETE = 10,   /* commit before every byte arrived */
    R_TABLE_CRC = 11,    /* commit crc disagrees with the bytes received */
    R_BAD_TABLE = 12,    /* table invalid; second byte: enum gt_error */
    R_STORAGE = 13,      /* EEPROM write did not read back */
    R_NO_GAIT = 14       /* play with no valid gait stored */
};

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
