/* A board in RAM for host tests: EEPROM array with a power-cut counter, captured bus packets
 * with their tick times, captured host replies. */
#ifndef GB_FAKE_BOARD_H
#define GB_FAKE_BOARD_H

#include <string.h>

#include "app.h"
#include "crc16.h"

#define FAKE_EEPROM 4096
#define FAKE_MAX_PACKETS 4096
#define FAKE_KEPT 2048 /* packets kept whole */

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
    uint8_t packet[FAKE_KEPT][PKT_MAX_BYTES]; /* the first FAKE_KEPT packets, whole */
    uint16_t packet_len[FAKE_MAX_PACKETS];
    uint8_t last_packet[PKT_MAX_BYTES];
    uint16_t last_len;
    int answer_reads;       /* servos answer Dynamixel 2.0 reads (an X-series control table) */
    int32_t present[256];   /* present position by servo id */
    int follow;             /* servos take every goal of a sync write at once (present = goal) */
    uint8_t stuck[256];     /* ... except these, which keep their present position */
    int16_t load[256];      /* present load (X series: 0.1 %, register 126) */
    uint8_t error[256];     /* status-packet error byte (0x80: hardware alert) */
    uint8_t mute[256];      /* 1: this servo does not answer */
    long reads;             /* read requests seen */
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

/* Dynamixel 2.0 sync write of 4-byte goals at 116 (unstuffed): servos that follow take them. */
static void fake_take_goals(fake_t *f, const uint8_t *b, uint16_t n)
{
    uint16_t i;
    if (!f->follow || n < 14 || b[7] != 0x83 || b[8] != 116 || b[10] != 4)
        return;
    for (i = 12; i + 5u <= n - 2u; i += 5)
        if (!f->stuck[b[i]])
            f->present[b[i]] = (int32_t)((uint32_t)b[i + 1] | ((uint32_t)b[i + 2] << 8) |
                                         ((uint32_t)b[i + 3] << 16) | ((uint32_t)b[i + 4] << 24));
}

static void fake_bus(void *ctx, const uint8_t *b, uint16_t n)
{
    fake_t *f = ctx;
    if (f->packets < FAKE_MAX_PACKETS) {
        f->packet_ms[f->packets] = f->now_ms;
        f->packet_len[f->packets] = n;
        if (f->packets < FAKE_KEPT)
            memcpy(f->packet[f->packets], b, n);
    }
    memcpy(f->last_packet, b, n);
    f->last_len = n;
    f->packets++;
    if (n == 14 && b[7] == 0x02)
        f->reads++;
    fake_take_goals(f, b, n);
}

/* A servo's status reply to the Dynamixel 2.0 read just sent, from an X-series control table
 * (load at 126, position at 132), if answer_reads and the servo is not mute (a mute servo
 * costs the whole timeout, as on the wire). */
static uint16_t fake_bus_read(void *ctx, uint8_t *buf, uint16_t n, uint16_t timeout_ms)
{
    fake_t *f = ctx;
    uint8_t r[64], table[160];
    uint16_t crc, i, addr, size;
    uint8_t id = f->last_packet[4];
    uint32_t v;
    if (f->answer_reads && f->last_len == 14 && f->last_packet[7] == 0x02 && f->mute[id]) {
        f->now_ms += timeout_ms;
        return 0;
    }
    if (!f->answer_reads || f->last_len != 14 || f->last_packet[7] != 0x02)
        return 0;
    addr = (uint16_t)(f->last_packet[8] | (f->last_packet[9] << 8));
    size = f->last_packet[10];
    if (addr + size > sizeof table || size > 40)
        return 0;
    memset(table, 0, sizeof table);
    table[126] = (uint8_t)f->load[id];
    table[127] = (uint8_t)((uint16_t)f->load[id] >> 8);
    v = (uint32_t)f->present[id];
    for (i = 0; i < 4; i++)
        table[132 + i] = (uint8_t)(v >> (8 * i));
    r[0] = 0xFF; r[1] = 0xFF; r[2] = 0xFD; r[3] = 0; r[4] = id;
    r[5] = (uint8_t)(size + 4); r[6] = 0; r[7] = 0x55; r[8] = f->error[id];
    memcpy(r + 9, table + addr, size);
    crc = crc16_update(0, r, (size_t)(9 + size));
    r[9 + size] = (uint8_t)crc;
    r[10 + size] = (uint8_t)(crc >> 8);
    for (i = 0; i < n && i < 11u + size; i++)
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
