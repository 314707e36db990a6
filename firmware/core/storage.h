/* Storage of the committed gait in EEPROM: two slots, written alternately.
 *
 * Slot layout (slot s at s x STORE_SLOT_BYTES):
 *   0  u16  magic      STORE_MAGIC, written last of all
 *   2  u8   version    STORE_VERSION
 *   3  u8   reserved   0
 *   4  u16  generation one more than the slot it replaces (wraps)
 *   6  u16  length     bytes of gait table
 *   8  u16  data_crc   crc16 of the table bytes
 *  10  u16  head_crc   crc16 of bytes 2..9
 *  16  ..   the serialised gait table (gait_table.h)
 *
 * A commit writes the slot that does not hold the gait in force: first its magic is erased,
 * then the table, then the header, then the magic. Power lost at any byte leaves that slot
 * unreadable and the other slot, the previous gait, intact and chosen at the next boot. */
#ifndef GB_STORAGE_H
#define GB_STORAGE_H

#include <stdint.h>

#include "gait_table.h"

#define STORE_MAGIC 0x4247u /* "GB" */
#define STORE_VERSION 1
#define STORE_HEADER_BYTES 16
#define STORE_SLOT_BYTES 512
#define STORE_SLOTS 2
#define STORE_BYTES (STORE_SLOTS * STORE_SLOT_BYTES)

/* Byte access to the EEPROM (or a RAM array in tests). */
typedef struct {
    uint8_t (*read)(void *ctx, uint16_t addr);
    void (*write)(void *ctx, uint16_t addr, uint8_t value);
    void *ctx;
} storage_io_t;

typedef struct {
    uint8_t state;       /* enum store_state */
    uint8_t slot;        /* slot holding the gait in force (STORE_OK) */
    uint16_t generation; /* its generation */
    uint16_t crc;        /* crc16 of its table bytes */
} store_info_t;

/* Find the newest valid gait; on STORE_OK fills *gait. */
store_info_t store_load(const storage_io_t *io, gait_table_t *gait);

/* Write table bytes buf[0..n) as the new gait (after *current, from store_load or the last
 * store_save). Returns 1 and updates *current when the slot reads back correctly. */
int store_save(const storage_io_t *io, store_info_t *current, const uint8_t *buf, uint16_t n);

#endif
