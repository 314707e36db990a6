/* CRC-16 of Dynamixel Protocol 2.0 (polynomial 0x8005, initial value 0, not reflected).
 * "123456789" gives 0xFEE8. The host link uses the same CRC, so one routine serves both. */
#ifndef GB_CRC16_H
#define GB_CRC16_H

#include <stddef.h>
#include <stdint.h>

/* Continue a CRC over n bytes; start with crc = 0. */
uint16_t crc16_update(uint16_t crc, const uint8_t *data, size_t n);

#endif
