#include "storage.h"

#include "bytes.h"
#include "crc16.h"

/* Read n bytes at addr. */
static void read_bytes(const storage_io_t *io, uint16_t addr, uint8_t *buf, uint16_t n)
{
    uint16_t i;
    for (i = 0; i < n; i++)
        buf[i] = io->read(io->ctx, (uint16_t)(addr + i));
}

/* crc16 of n stored bytes at addr, read a byte at a time (no slot-sized buffer). */
static uint16_t stored_crc(const storage_io_t *io, uint16_t addr, uint16_t n)
{
    uint16_t crc = 0, i;
    for (i = 0; i < n; i++) {
        uint8_t b = io->read(io->ctx, (uint16_t)(addr + i));
        crc = crc16_update(crc, &b, 1);
    }
    return crc;
}

/* Examine slot s: STORE_NONE (never written), STORE_CORRUPT, or STORE_OK with its header. */
static uint8_t check_slot(const storage_io_t *io, uint8_t s, uint16_t *gen, uint16_t *len, uint16_t *crc)
{
    uint8_t h[STORE_HEADER_BYTES];
    uint16_t base = (uint16_t)(s * STORE_SLOT_BYTES);
    read_bytes(io, base, h, STORE_HEADER_BYTES);
    if (get_u16le(h) != STORE_MAGIC) {
        uint8_t i, blank = 1;
        for (i = 0; i < STORE_HEADER_BYTES; i++)
            blank &= h[i] == 0xFF;
        return blank ? STORE_NONE : STORE_CORRUPT;
    }
    if (h[2] != STORE_VERSION || get_u16le(h + 10) != crc16_update(0, h + 2, 8))
        return STORE_CORRUPT;
    *gen = get_u16le(h + 4);
    *len = get_u16le(h + 6);
    *crc = get_u16le(h + 8);
    if (*len > GT_MAX_BYTES || *len > STORE_SLOT_BYTES - STORE_HEADER_BYTES)
        return STORE_CORRUPT;
    if (stored_crc(io, (uint16_t)(base + STORE_HEADER_BYTES), *len) != *crc)
        return STORE_CORRUPT;
    return STORE_OK;
}

store_info_t store_load(const storage_io_t *io, gait_table_t *gait)
{
    store_info_t info;
    uint8_t st[STORE_SLOTS], s, best = 0xFF, seen = 0;
    uint16_t gen[STORE_SLOTS], len[STORE_SLOTS], crc[STORE_SLOTS];
    uint8_t buf[GT_MAX_BYTES];
    info.state = STORE_NONE;
    info.slot = 0;
    info.generation = 0;
    info.crc = 0;
    for (s = 0; s < STORE_SLOTS; s++) {
        st[s] = check_slot(io, s, &gen[s], &len[s], &crc[s]);
        if (st[s] != STORE_NONE)
            seen = 1;
        if (st[s] == STORE_OK && (best == 0xFF || (int16_t)(gen[s] - gen[best]) > 0))
            best = s;
    }
    /* Newest first; a slot whose table fails validation falls back to the other. */
    while (best != 0xFF) {
        read_bytes(io, (uint16_t)(best * STORE_SLOT_BYTES + STORE_HEADER_BYTES), buf, len[best]);
        if (gt_parse(buf, len[best], gait) == GT_OK) {
            info.state = STORE_OK;
            info.slot = best;
            info.generation = gen[best];
            info.crc = crc[best];
            return info;
        }
        st[best] = STORE_CORRUPT;
        best = 0xFF;
        for (s = 0; s < STORE_SLOTS; s++)
            if (st[s] == STORE_OK)
                best = s;
    }
    info.state = seen ? STORE_CORRUPT : STORE_NONE;
    return info;
}

int store_save(const storage_io_t *io, store_info_t *current, const uint8_t *buf, uint16_t n)
{
    uint8_t h[STORE_HEADER_BYTES];
    uint8_t s = current->state == STORE_OK ? (uint8_t)(1u - current->slot) : 0;
    uint16_t base = (uint16_t)(s * STORE_SLOT_BYTES);
    uint16_t gen = current->state == STORE_OK ? (uint16_t)(current->generation + 1u) : 1u;
    uint16_t crc = crc16_update(0, buf, n);
    uint16_t i, got_gen, got_len, got_crc;
    if (n > STORE_SLOT_BYTES - STORE_HEADER_BYTES)
        return 0;
    /* 1. Unmark the slot: from here on it is unreadable until step 4 completes. */
    io->write(io->ctx, base, 0xFF);
    io->write(io->ctx, (uint16_t)(base + 1u), 0xFF);
    /* 2. The table. */
    for (i = 0; i < n; i++)
        io->write(io->ctx, (uint16_t)(base + STORE_HEADER_BYTES + i), buf[i]);
    /* 3. The header but its magic. */
    for (i = 0; i < STORE_HEADER_BYTES; i++)
        h[i] = 0;
    h[2] = STORE_VERSION;
    put_u16le(h + 4, gen);
    put_u16le(h + 6, n);
    put_u16le(h + 8, crc);
    put_u16le(h + 10, crc16_update(0, h + 2, 8));
    for (i = 2; i < STORE_HEADER_BYTES; i++)
        io->write(io->ctx, (uint16_t)(base + i), h[i]);
    /* 4. The magic, low byte first: the slot becomes valid with the last byte written. */
    io->write(io->ctx, base, (uint8_t)STORE_MAGIC);
    io->write(io->ctx, (uint16_t)(base + 1u), (uint8_t)(STORE_MAGIC >> 8));
    if (check_slot(io, s, &got_gen, &got_len, &got_crc) != STORE_OK || got_gen != gen ||
        got_len != n || got_crc != crc)
        return 0;
    current->state = STORE_OK;
    current->slot = s;
    current->generation = gen;
    current->crc = crc;
    return 1;
}
