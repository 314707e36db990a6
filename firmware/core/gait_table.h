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

#define GT_FORMAT 1
#define GT_MAX_JOINTS 12
#define GT_MAX_POSES 8
#define GT_HEADER_BYTES 20
#define GT_NO_REGISTER 0xFFFFu
#define GT_MAX_BYTES (GT_HEADER_BYTES + GT_MAX_JOINTS + 4 * GT_MAX_JOINTS * GT_MAX_POSES)
#define GT_MIN_POSE_MS 20
#define GT_MAX_POSE_MS 60000

enum gt_protocol { GT_PROTO_DXL1 = 1, GT_PROTO_DXL2 = 2, GT_PROTO_FEETECH = 3 };
#define GT_FLAG_BIG_ENDIAN 0x01

/* Why a table was refused; sent to the host as the detail byte of BAD_TABLE. */
enum gt_error {
    GT_OK = 0,
    GT_ERR_LENGTH = 1,     /* byte count disagrees with n_joints / n_poses */
    GT_ERR_FORMAT = 2,     /* unknown format number */
    GT_ERR_PROTOCOL = 3,   /* unknown protocol family or flag */
    GT_ERR_JOINTS = 4,     /* n_joints not in 1..12 */
    GT_ERR_POSES = 5,      /* n_poses not in 1..8 */
    GT_ERR_GOAL = 6,       /* goal, torque or present register impossible for the protocol */
    GT_ERR_PERIOD = 7,     /* pose_ms out of range or shorter than one packet on the wire */
    GT_ERR_BAUD = 8,       /* baud rate not supported */
    GT_ERR_ID = 9,         /* servo id out of range or repeated */
    GT_ERR_TICK = 10       /* a goal does not fit the goal register */
};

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
