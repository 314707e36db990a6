/* Reading one register of one servo: the read instruction and its status reply.
 *
 * Dynamixel 2.0: FF FF FD 00 id 07 00 02 addr16 len16 crc16  ->  FF FF FD 00 id len16 55 err data crc16
 * Protocol 1.0 / Feetech: FF FF id 04 02 addr len chk  ->  FF FF id len err data chk
 * Used on play, to read the present pose for the ramp, and by the fault watch (watch.h). Requests are byte-identical to
 * dynamixel_sdk / scservo_sdk readTx (shared vectors); replies are checked against the Python
 * servo emulator's. */
#ifndef GB_SERVO_READ_H
#define GB_SERVO_READ_H

#include <stdint.h>

/* Encode a read of size bytes at addr from servo id; returns the length (0: does not fit). */
uint16_t pkt_read(uint8_t protocol, uint8_t id, uint16_t addr, uint8_t size, uint8_t *out, uint16_t cap);

/* Bytes of the status reply to such a read (without Dynamixel byte stuffing). */
uint16_t pkt_read_reply_bytes(uint8_t protocol, uint8_t size);

/* Check the framing and checksum of a reply from servo id to a read of size bytes; returns its
 * data (size bytes in buf) and *error, the status packet's error byte, or NULL. */
const uint8_t *pkt_read_reply(uint8_t protocol, uint8_t id, uint8_t size, const uint8_t *buf, uint16_t n,
                              uint8_t *error);

/* A register value of size bytes (2 or 4) at d, decoded as pkt_read_value does. */
int32_t pkt_value(uint8_t protocol, uint8_t flags, uint8_t size, const uint8_t *d);

/* Check a reply from servo id to a read of size bytes and decode its value: Dynamixel
 * little-endian (4 bytes signed), Feetech in the table's byte order with bit 15 the sign.
 * Returns 1 when the reply is whole, from that servo, error-free and its checksum right. */
int pkt_read_value(uint8_t protocol, uint8_t flags, uint8_t id, uint8_t size,
                   const uint8_t *buf, uint16_t n, int32_t *value);

#endif
