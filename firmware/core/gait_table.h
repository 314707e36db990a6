/* The gait table: what the host uploads, the board stores and the player executes.
 *
 * Goal ticks for up to GT_MAX_JOINTS joints x GT_MAX_POSES poses, the pose period in ms,
 * the servo protocol family, the goal-position register (address, size, byte order),
 * the servo ids and the bus baud rate. The host did every conversion (angle -> tick,
 * joint -> servo id); the board only executes the table.
 *
 * Serialised form (little-endian; the same bytes travel in `upload` and sit in EEPROM; the
 * header offsets are GTH_* in protocol_gen.h, from firmware/protocol.toml [[table_header]]):
 *   0  u8   format        GT_FORMAT (1)
 *   1  u8   protocol      GT_PROTO_DXL1 / GT_PROTO_DXL2 / GT_PROTO_FEETECH
 *   2  u8   flags         bit 0: goal value big-endian (Feetech SCS series)
 *   3  u8   n_joints      1..GT_MAX_JOINTS
 *   4  u8   n_poses       1..GT_MAX_POSES
 *   5  u8   goal_size     bytes of the goal register: 2 or 4
 *   6  u16  goal_addr     goal-position register address
 *   8  u16  pose_ms       how long each pose is held, ms
 *  10  u16  ramp_ms       ramp from the present pose to pose 0 on start, ms (0: none)
 *  12  u32  baud          servo bus baud rate, bit/s
 *  16  u16  torque_addr   torque-enable register (1 byte), written 1 on play; GT_NO_REGISTER: none
 *  18  u16  present_addr  present-position register (goal_size bytes), for the ramp; GT_NO_REGISTER
 *  20  u8   ids[n_joints]
 *  20+n_joints  i32 ticks[n_poses][n_joints]  goal ticks, pose-major
 * then, optionally (a table WATCH_BLOCK_BYTES + 4 x n_joints bytes longer), the fault watch:
 *  +0  u16  watch_addr    first register of the block each watch read fetches
 *  +2  u8   watch_len     bytes read, 1..WATCH_MAX_READ
 *  +3  u8   pos_off       offset of the present position (goal_size bytes) in that block
 *  +4  u8   load_off      offset of the present load (2 bytes), WATCH_NO_LOAD: none
 *  +5  u8   load_sign     15: two's complement; else sign-magnitude, the sign in this bit
 *  +6  u16  load_limit    |load| at or above this is "near the limit" (raw units)
 *  +8  u16  pos_err       |goal - present| above this many ticks is "far from the goal"
 * +10  u16  stall_ms      both for longer than this: a stall
 * +12  u8   silent_max    this many reads in a row without a good reply: a silent servo
 * +13  u8   period_ms     one servo read at most every period_ms, servos in turn
 * +14  u8   hw_mask       status-packet error bits that mean a hardware error
 * +15  i32  stand[n_joints]  the stand pose a fault sends before torque off
 */
#ifndef GB_GAIT_TABLE_H
#define GB_GAIT_TABLE_H

#include <stddef.h>
#include <stdint.h>

#include "protocol_gen.h" /* GT_* limits, enum gt_protocol, enum gt_error (why a table is refused:
                             * BAD_TABLE's detail byte) */

typedef struct {
    uint8_t protocol;
    uint8_t flags;
    uint8_t n_joints;
    uint8_t n_poses;
    uint8_t goal_size;
    uint16_t goal_addr;
    uint16_t pose_ms;
    uint16_t ramp_ms;
    uint32_t baud;
    uint16_t torque_addr;
    uint16_t present_addr;
    uint8_t ids[GT_MAX_JOINTS];
    int32_t ticks[GT_MAX_POSES][GT_MAX_JOINTS];
    uint8_t watch;         /* 1: the table has the fault-watch block below */
    uint16_t watch_addr;
    uint8_t watch_len;
    uint8_t pos_off;
    uint8_t load_off;
    uint8_t load_sign;
    uint16_t load_limit;
    uint16_t pos_err;
    uint16_t stall_ms;
    uint8_t silent_max;
    uint8_t period_ms;
    uint8_t hw_mask;
    int32_t stand[GT_MAX_JOINTS];
} gait_table_t;

/* Bytes of a serialised table with this shape, without the fault-watch block. */
uint16_t gt_size(uint8_t n_joints, uint8_t n_poses);

/* Bytes the fault-watch block adds (with the stand pose). */
uint16_t gt_watch_size(uint8_t n_joints);

/* Parse and validate n serialised bytes into *out; returns GT_OK or the first problem.
 * *out is written only when the table is valid. */
enum gt_error gt_parse(const uint8_t *buf, uint16_t n, gait_table_t *out);

/* Serialise a table; returns the byte count (cap too small: 0). */
uint16_t gt_serialise(const gait_table_t *t, uint8_t *buf, uint16_t cap);

/* Validate a parsed table; GT_OK or the first problem. */
enum gt_error gt_validate(const gait_table_t *t);

/* Bytes of one sync-write packet for this table, before Dynamixel byte stuffing. */
uint16_t gt_packet_bytes(const gait_table_t *t);

#endif
