/* CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR.
 * Check value: "123456789" -> 0x29B1. Bitwise (no 512-byte table): the frame is 26 bytes,
 * so the loop costs a few hundred cycles per frame and no flash. */
#ifndef KT_CRC16_H
#define KT_CRC16_H

#include <stddef.h>
#include <stdint.h>

#define KT_CRC16_INIT 0xFFFFu

uint16_t kt_crc16_update(uint16_t crc, const uint8_t *p, size_t n);

static inline uint16_t kt_crc16(const uint8_t *p, size_t n)
{
    return kt_crc16_update(KT_CRC16_INIT, p, n);
}

#endif
