#include "kt_crc16.h"

uint16_t kt_crc16_update(uint16_t crc, const uint8_t *p, size_t n)
{
    size_t i;
    unsigned b;
    for (i = 0; i < n; i++) {
        crc = (uint16_t)(crc ^ ((uint16_t)p[i] << 8));
        for (b = 0; b < 8; b++) {
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
        }
    }
    return crc;
}
