/* The gait table: what the host uploads, the board stores and the player executes.
 *
 * Goal ticks for up to GT_MAX_JOINTS joints x GT_MAX_POSES poses, the pose period in ms,
 * the servo protocol family, the goal-position register (address, size, byte order),
 * the servo ids and the bus baud rate. The host did every conversion (angle -> tick,
 * joint -> servo id); the board only executes the table.
 *
 * Serialised form (little-endian; the same bytes travel in `upload` and sit in EEPROM):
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
} gait_table_t;

/* Bytes of a serialised table with this shape. */
uint16_t gt_size(uint8_t n_joints, uint8_t n_poses);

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
