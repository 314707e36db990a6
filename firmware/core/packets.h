/* Servo bus packets: the sync writes that set every joint's goal in one packet.
 *
 * Dynamixel Protocol 2.0: FF FF FD 00 FE len_lo len_hi 83 addr_lo addr_hi size_lo size_hi
 *   {id value...}... crc_lo crc_hi, byte-stuffed (FF FF FD -> FF FF FD FD) from the instruction on,
 *   CRC-16 over the stuffed packet. Dynamixel Protocol 1.0 and Feetech SCS/STS:
 *   FF FF FE len 83 addr size {id value...}... chk, chk = ~(sum from id to the last value).
 * Values are little-endian except Feetech SCS (big-endian, table flag GT_FLAG_BIG_ENDIAN).
 * Byte-identical to dynamixel_sdk / scservo_sdk GroupSyncWrite (checked by shared vectors). */
#ifndef GB_PACKETS_H
#define GB_PACKETS_H

#include <stdint.h>

#include "gait_table.h"

/* Largest sync write we build: 12 servos x 5 bytes, 14 bytes of frame, stuffing margin. */
#define PKT_MAX_BYTES 128

/* Encode a sync write of values[0..n) to ids[0..n) at register addr (size bytes each).
 * protocol: GT_PROTO_*; flags: GT_FLAG_BIG_ENDIAN or 0. Returns the packet length, or 0 if
 * it does not fit in cap or the arguments are impossible. */
uint16_t pkt_sync_write(uint8_t protocol, uint8_t flags, uint16_t addr, uint8_t size,
                        const uint8_t *ids, const int32_t *values, uint8_t n,
                        uint8_t *out, uint16_t cap);

/* The sync write that sets pose `pose` of table t. */
uint16_t pkt_pose(const gait_table_t *t, const int32_t *goals, uint8_t *out, uint16_t cap);

#endif
