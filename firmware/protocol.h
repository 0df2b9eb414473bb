/* protocol.h - the board's state machine and message handling (PROTOCOL.md sections 3-6).
 * Portable: it talks to the hardware only through hal.h, so the host tests run it as is. */
#ifndef ESACO_PROTOCOL_H
#define ESACO_PROTOCOL_H

#include <stdint.h>
#include "config.h"
#include "motion.h"

typedef struct {
    uint16_t frames_ok, bad_crc, naks, duplicates;
    uint16_t segments_queued, segments_executed, rejected, rx_overruns;
} counters_t;

typedef struct {
    uint8_t state, last_error;
    uint8_t expected_seq, tx_seq;
    uint8_t have_position, pulses_on, stop_latched;
    uint8_t have_last_id;
    uint16_t last_id;                    /* id of the last segment accepted since ARM */
    uint16_t segment_id;                 /* executing, or last executed */
    uint8_t nak_valid, nak_expected;
    uint32_t nak_ms;
    uint32_t now_ms, last_rx_ms;
    int16_t tail[N_JOINTS];              /* target of the last accepted segment / ARM */
    int16_t start[N_JOINTS];             /* start of the executing segment */
    int32_t pos64[N_JOINTS];             /* commanded now, 1/64 deci-degree */
    segment_t cur;                       /* executing segment, if cur_valid */
    uint8_t cur_valid;
    uint8_t ramping;                     /* cur is the ARM ramp (not a host segment) */
    uint16_t elapsed_ms;                 /* into cur */
    seg_queue_t queue;
    counters_t c;
    uint8_t reset_cause;
    uint32_t build_id;
    uint16_t limits_crc;
} board_t;

extern board_t board;

/* reset everything and send HELLO (reason 0) */
void proto_init(uint8_t reset_cause, uint32_t build_id);
/* a frame with a good CRC: body = LEN SEQ TYPE PAYLOAD (frame_rx_t.buf) */
void proto_rx_frame(const uint8_t *body);
/* a damaged frame */
void proto_rx_bad(void);
/* a STOP (byte or button) was latched by an interrupt; cause = ERR_STOP_BYTE / ERR_STOP_BUTTON */
void proto_stop(uint8_t cause);
/* the ARM button was pressed */
void proto_arm_button(void);
/* receive bytes were lost */
void proto_rx_overrun(uint16_t lost);
/* one or more servo frames have started: advance time by dt_ms, move, publish the pulses */
void proto_tick(uint16_t dt_ms);
/* commanded angle of joint j now, deci-degrees */
int16_t proto_pos(uint8_t j);

#endif
