#include "crc16.h"

/* Bitwise, most significant bit first: no 512-byte table in a chip with 8 KiB of RAM. */
uint16_t crc16_update(uint16_t crc, const uint8_t *data, size_t n)
{
    size_t i;
    uint8_t bit;
    for (i = 0; i < n; i++) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (bit = 0; bit < 8; bit++) {
            if (crc & 0x8000u)
                crc = (uint16_t)((crc << 1) ^ 0x8005u);
            else
                crc = (uint16_t)(crc << 1);
        }
    }
    return crc;
}
