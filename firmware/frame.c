/* frame.c - the frame parser and encoder (PROTOCOL.md section 2). */
#include "frame.h"
#include "codes.h"
#include "crc.h"

void frame_rx_init(frame_rx_t *rx)
{
    rx->n = 0;
    rx->esc = 0;
    rx->damaged = 0;
}

static uint8_t frame_end(frame_rx_t *rx)
{
    uint8_t n = rx->n, bad = rx->damaged || rx->esc;
    rx->n = 0;
    rx->esc = 0;
    rx->damaged = 0;
    if (n == 0 && !bad)
        return FRAME_NONE;               /* two flags in a row: an empty frame, ignored */
    if (bad || n < FRAME_OVERHEAD || rx->buf[0] > FRAME_MAX_PAYLOAD ||
        (uint8_t)(rx->buf[0] + FRAME_OVERHEAD) != n)
        return FRAME_BAD;
    /* the CRC is appended big-endian, so the CRC over everything is 0 */
    return crc_xmodem(rx->buf, n) == 0 ? FRAME_GOOD : FRAME_BAD;
}

uint8_t frame_rx_byte(frame_rx_t *rx, uint8_t b)
{
    if (b == FRAME_FLAG)
        return frame_end(rx);
    if (rx->damaged)
        return FRAME_NONE;               /* discard up to the next flag */
    if (rx->esc) {
        rx->esc = 0;
        b ^= FRAME_ESC_MASK;
        if (!frame_is_escaped(b)) {      /* a needless escape: the sender never makes one */
            rx->damaged = 1;
            return FRAME_NONE;
        }
    } else if (b == FRAME_ESC) {
        rx->esc = 1;
        return FRAME_NONE;
    } else if (frame_is_escaped(b)) {    /* a reserved byte sent raw: damage on the wire */
        rx->damaged = 1;
        return FRAME_NONE;
    }
    if (rx->n >= FRAME_MAX_BODY) {
        rx->damaged = 1;
        return FRAME_NONE;
    }
    rx->buf[rx->n++] = b;
    return FRAME_NONE;
}

static void put_stuffed(uint8_t b, frame_put_fn put)
{
    if (frame_is_escaped(b)) {
        put(FRAME_ESC);
        put((uint8_t)(b ^ FRAME_ESC_MASK));
    } else {
        put(b);
    }
}

void frame_encode(uint8_t seq, uint8_t type, const uint8_t *payload, uint8_t len, frame_put_fn put)
{
    uint16_t crc = 0;
    uint8_t head[3] = {len, seq, type};
    put(FRAME_FLAG);
    for (uint8_t i = 0; i < 3; i++) {
        crc = crc_xmodem_update(crc, head[i]);
        put_stuffed(head[i], put);
    }
    for (uint8_t i = 0; i < len; i++) {
        crc = crc_xmodem_update(crc, payload[i]);
        put_stuffed(payload[i], put);
    }
    put_stuffed((uint8_t)(crc >> 8), put);
    put_stuffed((uint8_t)crc, put);
    put(FRAME_FLAG);
}
