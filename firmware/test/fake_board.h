/* A board in RAM for host tests: EEPROM array with a power-cut counter, captured bus packets
 * with their tick times, captured host replies. */
#ifndef GB_FAKE_BOARD_H
#define GB_FAKE_BOARD_H

#include <string.h>

#include "app.h"
#include "crc16.h"

#define FAKE_EEPROM 4096
#define FAKE_MAX_PACKETS 4096

typedef struct {
    uint8_t eeprom[FAKE_EEPROM];
    long writes;          /* EEPROM bytes written */
    long cut_after;       /* writes allowed before the power goes (-1: never) */
    uint8_t host[8192];   /* bytes the board sent the host */
    size_t host_len;
    uint32_t now_ms;
    uint32_t baud;
    size_t packets;
    uint32_t packet_ms[FAKE_MAX_PACKETS];
    uint8_t packet[FAKE_MAX_PACKETS > 64 ? 64 : 1][PKT_MAX_BYTES]; /* first packets kept whole */
    uint16_t packet_len[FAKE_MAX_PACKETS];
    uint8_t last_packet[PKT_MAX_BYTES];
    uint16_t last_len;
    int answer_reads;       /* servos answer Dynamixel 2.0 reads of 4 bytes */
    int32_t present[256];   /* present position by servo id */
    app_board_t board;
} fake_t;

static uint8_t fake_read(void *ctx, uint16_t a) { return ((fake_t *)ctx)->eeprom[a % FAKE_EEPROM]; }

static void fake_write(void *ctx, uint16_t a, uint8_t v)
{
    fake_t *f = ctx;
    if (f->cut_after >= 0 && f->writes >= f->cut_after)
        return; /* the power is gone: nothing more reaches the EEPROM */
    f->eeprom[a % FAKE_EEPROM] = v;
    f->writes++;
}

static void fake_host(void *ctx, const uint8_t *b, uint8_t n)
{
    fake_t *f = ctx;
    if (f->host_len + n <= sizeof f->host) {
        memcpy(f->host + f->host_len, b, n);
        f->host_len += n;
    }
}

static void fake_bus(void *ctx, const uint8_t *b, uint16_t n)
{
    fake_t *f = ctx;
    if (f->packets < FAKE_MAX_PACKETS) {
        f->packet_ms[f->packets] = f->now_ms;
        f->packet_len[f->packets] = n;
        if (f->packets < 64)
            memcpy(f->packet[f->packets], b, n);
    }
    memcpy(f->last_packet, b, n);
    f->last_len = n;
    f->packets++;
}

/* A servo's status reply to the Dynamixel 2.0 read just sent (4 bytes), if answer_reads. */
static uint16_t fake_bus_read(void *ctx, uint8_t *buf, uint16_t n, uint16_t timeout_ms)
{
    fake_t *f = ctx;
    uint8_t r[15];
    uint16_t crc, i;
    uint8_t id = f->last_packet[4];
    uint32_t v;
    (void)timeout_ms;
    if (!f->answer_reads || f->last_len != 14 || f->last_packet[7] != 0x02)
        return 0;
    v = (uint32_t)f->present[id];
    r[0] = 0xFF; r[1] = 0xFF; r[2] = 0xFD; r[3] = 0; r[4] = id; r[5] = 8; r[6] = 0; r[7] = 0x55; r[8] = 0;
    for (i = 0; i < 4; i++)
        r[9 + i] = (uint8_t)(v >> (8 * i));
    crc = crc16_update(0, r, 13);
    r[13] = (uint8_t)crc;
    r[14] = (uint8_t)(crc >> 8);
    for (i = 0; i < n && i < 15; i++)
        buf[i] = r[i];
    return i;
}

static void fake_baud(void *ctx, uint32_t baud) { ((fake_t *)ctx)->baud = baud; }

static uint32_t fake_now(void *ctx) { return ((fake_t *)ctx)->now_ms; }

static void fake_init(fake_t *f)
{
    memset(f, 0, sizeof *f);
    memset(f->eeprom, 0xFF, sizeof f->eeprom);
    f->cut_after = -1;
    f->board.host_write = fake_host;
    f->board.bus_write = fake_bus;
    f->board.bus_read = fake_bus_read;
    f->board.bus_set_baud = fake_baud;
    f->board.now_ms = fake_now;
    f->board.storage.read = fake_read;
    f->board.storage.write = fake_write;
    f->board.storage.ctx = f;
    f->board.board_name = "host-test";
    f->board.ctx = f;
}

#endif
