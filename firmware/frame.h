/* frame.h - framing of PROTOCOL.md section 2: flag-delimited, byte-stuffed, CRC-16 checked.
 * Portable C: the same file runs on the board, in the host tests and under the fuzzer. */
#ifndef ESACO_FRAME_H
#define ESACO_FRAME_H

#include <stdint.h>

#define FRAME_MAX_PAYLOAD 48
#define FRAME_OVERHEAD 5                 /* LEN SEQ TYPE ... CRC_HI CRC_LO */
#define FRAME_MAX_BODY (FRAME_MAX_PAYLOAD + FRAME_OVERHEAD)

/* a body byte that must be escaped: FLAG, ESC, STOP and STOP's one-bit neighbours */
static inline uint8_t frame_is_escaped(uint8_t b)
{
    uint8_t x = (uint8_t)(b ^ 0x18);
    return b == 0x7E || b == 0x7D || (uint8_t)(x & (uint8_t)(x - 1)) == 0;
}

typedef struct {
    uint8_t buf[FRAME_MAX_BODY];         /* unstuffed LEN SEQ TYPE PAYLOAD CRC */
    uint8_t n;                           /* bytes in buf */
    uint8_t esc;                         /* the previous byte was ESC */
    uint8_t damaged;                     /* this frame is already known bad */
} frame_rx_t;

enum { FRAME_NONE = 0, FRAME_GOOD = 1, FRAME_BAD = 2 };

void frame_rx_init(frame_rx_t *rx);
/* Feed one byte (the STOP byte has already been taken out by the receive interrupt).
 * Returns FRAME_GOOD when a frame with a good CRC is complete in rx->buf (LEN = buf[0],
 * SEQ = buf[1], TYPE = buf[2], payload at buf + 3), FRAME_BAD for a damaged one. */
uint8_t frame_rx_byte(frame_rx_t *rx, uint8_t b);

/* Encode one frame, handing every wire byte to put(). */
typedef void (*frame_put_fn)(uint8_t b);
void frame_encode(uint8_t seq, uint8_t type, const uint8_t *payload, uint8_t len, frame_put_fn put);

#endif
