/* The board application: host link commands, staging of uploads, storage and the player,
 * over a small board interface so the same code runs on the ATmega2560 and in host tests.
 *
 * At power-on (app_init) the stored gait, if valid, starts playing by itself. */
#ifndef GB_APP_H
#define GB_APP_H

#include <stdint.h>

#include "gait_table.h"
#include "link.h"
#include "packets.h"
#include "player.h"
#include "storage.h"
#include "watch.h"

/* What the board provides. bus_write blocks until the last bit is out and then releases the
 * half-duplex buffer (and drops whatever the bus receiver heard meanwhile); bus_read waits up
 * to timeout_ms for n bytes and returns how many came (NULL: the board cannot read the bus);
 * host_write may block. */
typedef struct {
    void (*host_write)(void *ctx, const uint8_t *buf, uint8_t n);
    void (*bus_write)(void *ctx, const uint8_t *buf, uint16_t n);
    uint16_t (*bus_read)(void *ctx, uint8_t *buf, uint16_t n, uint16_t timeout_ms);
    void (*bus_set_baud)(void *ctx, uint32_t baud);
    uint32_t (*now_ms)(void *ctx);  /* the 1 ms tick counter */
    storage_io_t storage;
    const char *board_name; /* at most 16 characters */
    void *ctx;
} app_board_t;

/* How long a servo has to answer a read (its return delay plus the reply on the wire). */
#define APP_READ_TIMEOUT_MS SERVO_ANSWER_MS

typedef struct {
    const app_board_t *board;
    link_parser_t link;
    uint8_t synced;          /* a hello was accepted */
    uint8_t last_seq;        /* seq of the last frame executed */
    uint8_t reply[LINK_MAX_FRAME]; /* last reply, resent for a repeated seq */
    uint8_t reply_len;
    /* the gait in force */
    store_info_t store;
    gait_table_t gait;
    player_t player;
    uint8_t last_error;      /* reason of the last refusal, for status */
    /* upload staging */
    uint8_t staging[GT_MAX_BYTES];
    uint16_t staged;         /* bytes received */
    uint16_t stage_total;    /* bytes announced by upload_begin; 0: no upload open */
    uint32_t packets_sent;
    uint8_t autoplay;        /* start the stored gait at the first poll after boot */
    uint8_t ramped;          /* the last start read the present pose and ramps from it */
    int32_t goals[GT_MAX_JOINTS]; /* the goals last sent, for the watch's position error */
    watch_t watch;           /* the fault watch during playback (watch.h) */
    uint8_t torque_off_due;  /* a fault sent the stand pose: torque off at torque_off_ms */
    uint32_t torque_off_ms;
} app_t;

/* Load the stored gait; if valid it starts at the first app_poll (so the schedule begins
 * after the EEPROM was read, not before). */
void app_init(app_t *app, const app_board_t *board, uint32_t now_ms);

/* One byte from the host at now_ms. */
void app_host_byte(app_t *app, uint8_t b, uint32_t now_ms);

/* Call at least once a millisecond: link timeout, pose switches, the fault watch. */
void app_poll(app_t *app, uint32_t now_ms);

/* The status reply's layout (ST_* offsets, APP_STATUS_BYTES) is in protocol_gen.h. */

#endif
