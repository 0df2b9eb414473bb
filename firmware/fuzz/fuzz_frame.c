/* fuzz_frame.c - libFuzzer harness: arbitrary bytes through the receive interrupt's STOP filter,
 * the frame parser and the protocol, exactly as the board's main loop runs them (host build with
 * ASan and UBSan). It asserts:
 *   - every frame the parser accepts has a good CRC (checked by a second, bitwise CRC) and a
 *     consistent length, and is the canonical encoding of itself (re-encoding it gives back the
 *     very bytes that were on the wire);
 *   - the board never queues a segment outside the joint limits, never outputs a pulse outside a
 *     joint's clamp, and puts out no pulse while DISARMED;
 *   - every frame the board sends parses back with a good CRC.
 *
 *   make fuzz FUZZ_RUNS=200000
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "codes.h"
#include "config.h"
#include "frame.h"
#include "hal_host.h"
#include "motion.h"
#include "protocol.h"

static uint64_t accepted_frames, damaged_frames;

static uint16_t crc_bitwise(const uint8_t *p, size_t n)
{
    /* polynomial long division, MSB first: independent of crc.h */
    uint32_t reg = 0;
    for (size_t i = 0; i < n; i++)
        for (int bit = 7; bit >= 0; bit--) {
            reg = (reg << 1) | ((p[i] >> bit) & 1);
            if (reg & 0x10000)
                reg ^= 0x11021;
        }
    for (int k = 0; k < 16; k++) {
        reg <<= 1;
        if (reg & 0x10000)
            reg ^= 0x11021;
    }
    return (uint16_t)reg;
}

#define FAIL(msg)                                                                              \
    do {                                                                                       \
        fprintf(stderr, "fuzz invariant violated: %s\n", msg);                                 \
        abort();                                                                               \
    } while (0)

static uint8_t enc[256];
static size_t enc_n;
static void enc_put(uint8_t b)
{
    if (enc_n < sizeof enc)
        enc[enc_n++] = b;
}

static void check_board(void)
{
    if (board.state >= ST_COUNT)
        FAIL("state out of range");
    for (uint8_t i = 0; i < board.queue.count; i++) {
        const segment_t *s = &board.queue.s[(board.queue.head + i) % QUEUE_DEPTH];
        uint8_t j;
        if (motion_check_limits(s->q, &j) != ERR_NONE)
            FAIL("queued segment outside the joint limits");
        if (s->dur_ms == 0)
            FAIL("queued segment of 0 ms");
    }
    for (uint8_t j = 0; j < N_JOINTS; j++) {
        uint16_t t = host_published.ticks[j];
        if (t < 2 * joint_cfg[j].min_us || t > 2 * joint_cfg[j].max_us)
            FAIL("pulse outside the clamp");
        if (host_published.on && (proto_pos(j) < joint_cfg[j].min_ddeg ||
                                  proto_pos(j) > joint_cfg[j].max_ddeg))
            FAIL("commanded angle outside the joint limits");
    }
    if (board.state == ST_DISARMED && host_published.on)
        FAIL("pulses on while DISARMED");
}

static void check_board_output(void)
{
    frame_rx_t rx;
    frame_rx_init(&rx);
    for (size_t i = 0; i < host_tx_n; i++) {
        if (host_tx[i] == STOP_BYTE)
            FAIL("the board sent a STOP byte");
        if (frame_rx_byte(&rx, host_tx[i]) == FRAME_BAD)
            FAIL("the board sent a damaged frame");
    }
    host_tx_n = 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static frame_rx_t rx;
    uint8_t wire[FRAME_MAX_BODY * 2 + 2];
    size_t wn = 0;
    int wire_ok = 1;

    host_reset();
    proto_init(0, 0);
    frame_rx_init(&rx);
    host_tx_n = 0;

    for (size_t i = 0; i < size; i++) {
        uint8_t b = data[i];
        if (b == STOP_BYTE) {            /* the receive interrupt takes it out */
            host_stop_isr();
            host_stop_pending = 0;
            proto_stop(ERR_STOP_BYTE);
            continue;
        }
        if (wn < sizeof wire)
            wire[wn++] = b;
        else
            wire_ok = 0;
        uint8_t r = frame_rx_byte(&rx, b);
        if (b == FRAME_FLAG) {
            if (r == FRAME_GOOD) {
                uint8_t len = rx.buf[0];
                if (len > FRAME_MAX_PAYLOAD)
                    FAIL("accepted a frame longer than the maximum");
                if (crc_bitwise(rx.buf, (size_t)len + 3) !=
                    (uint16_t)((rx.buf[len + 3] << 8) | rx.buf[len + 4]))
                    FAIL("accepted a frame with a bad CRC");
                enc_n = 0;
                frame_encode(rx.buf[1], rx.buf[2], rx.buf + 3, len, enc_put);
                /* wire holds everything since the previous flag, this flag included */
                if (wire_ok && (enc_n - 1 != wn || memcmp(enc + 1, wire, wn) != 0))
                    FAIL("accepted bytes that are not the canonical encoding of the frame");
                accepted_frames++;
                proto_rx_frame(rx.buf);
            } else if (r == FRAME_BAD) {
                damaged_frames++;
                proto_rx_bad();
            }
            wn = 0;
            wire_ok = 1;
            if (i % 3 == 0) {            /* let time pass now and then */
                host_servo_frame();
                proto_tick(SERVO_FRAME_MS * (1 + (b & 3)));
            }
            check_board();
        } else if (r != FRAME_NONE) {
            FAIL("a frame ended on a byte that is not a flag");
        }
    }
    for (int k = 0; k < 20; k++) {
        host_servo_frame();
        proto_tick(SERVO_FRAME_MS);
        check_board();
    }
    if (board.state == ST_DISARMED && host_active.on)
        FAIL("pulses on while DISARMED");
    check_board_output();
    return 0;
}

static void report(void)
{
    fprintf(stderr, "fuzz_frame: %llu frames accepted, %llu damaged frames rejected\n",
            (unsigned long long)accepted_frames, (unsigned long long)damaged_frames);
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    atexit(report);
    return 0;
}
