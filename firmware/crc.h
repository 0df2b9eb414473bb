/* crc.h - CRC-16/XMODEM (poly 0x1021, init 0, no reflection): _crc_xmodem_update on the AVR,
 * a bit-identical portable version on the host. Check value 0x31C3 for "123456789". */
#ifndef ESACO_CRC_H
#define ESACO_CRC_H

#include <stdint.h>

#ifdef __AVR__
#include <util/crc16.h>
#define crc_xmodem_update(crc, b) _crc_xmodem_update((crc), (b))
#else
static inline uint16_t crc_xmodem_update(uint16_t crc, uint8_t data)
{
    /* the C equivalent given in avr-libc's <util/crc16.h> documentation */
    crc = crc ^ ((uint16_t)data << 8);
    for (uint8_t i = 0; i < 8; i++) {
        if (crc & 0x8000)
            crc = (uint16_t)((crc << 1) ^ 0x1021);
        else
            crc <<= 1;
    }
    return crc;
}
#endif

static inline uint16_t crc_xmodem(const uint8_t *p, uint16_t n)
{
    uint16_t crc = 0;
    while (n--)
        crc = crc_xmodem_update(crc, *p++);
    return crc;
}

#endif
