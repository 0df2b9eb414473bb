/* protocol.c - see protocol.h and PROTOCOL.md. */
#include "protocol.h"
#include "codes.h"
#include "frame.h"
#include "hal.h"

#include <string.h>

board_t board;

/* ---- little-endian payload helpers ---------------------------------------------------- */
static uint8_t *put16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    return p + 2;
}

static uint8_t *put32(uint8_t *p, uint32_t v)
{
    p = put16(p, (uint16_t)v);
    return put16(p, (uint16_t)(v >> 16));
}

static uint16_t get16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }

static void send(uint8_t type, const uint8_t *payload, uint8_t len)
{
    frame_encode(board.tx_seq++, type, payload, len, hal_tx);
}

int16_t proto_pos(uint8_t j) { return motion_round64(board.pos64[j]); }

static uint8_t credit(void) { return queue_free(&board.queue); }

static void publish(void)
{
    uint16_t ticks[N_JOINTS];
    int16_t ddeg[N_JOINTS];
    for (uint8_t j = 0; j < N_JOINTS; j++) {
        ticks[j] = motion_ticks(j, board.pos64[j]);
        ddeg[j] = proto_pos(j);
    }
    hal_publish(ticks, ddeg, board.pulses_on);
}

static void set_pos(const int16_t q[N_JOINTS])
{
    for (uint8_t j = 0; j < N_JOINTS; j++) {
        board.pos64[j] = (int32_t)q[j] * 64;
        board.tail[j] = q[j];
        board.start[j] = q[j];
    }
}

static void clear_motion(void)
{
    queue_init(&board.queue);
    board.cur_valid = 0;
    board.ramping = 0;
    board.elapsed_ms = 0;
}

/* ---- answers -------------------------------------------------------------------------- */
static void send_hello(uint8_t reason)
{
    uint8_t p[LEN_HELLO], *w = p;
    *w++ = PROTOCOL_VERSION;
    w = put32(w, board.build_id);
    *w++ = board.reset_cause;
    *w++ = QUEUE_DEPTH;
    *w++ = RX_WINDOW;
    w = put16(w, board.limits_crc);
    *w++ = reason;
    *w++ = board.state;
    *w++ = N_JOINTS;
    send(T_HELLO, p, LEN_HELLO);
}

static void send_ack(uint8_t seq, uint8_t flags)
{
    uint8_t p[LEN_ACK] = {seq, credit(), board.state, flags};
    send(T_ACK, p, LEN_ACK);
}

/* last_error records refusals and safety events; while STOPPED it keeps the STOP cause. Link
 * errors that a resend repairs (NAK: BAD_CRC, SEQ_GAP, QUEUE_FULL) are counted, not recorded. */
static void set_error(uint8_t code)
{
    if (board.state != ST_STOPPED)
        board.last_error = code;
}

static void send_nak(uint8_t code)
{
    if (board.nak_valid && board.nak_expected == board.expected_seq &&
        board.now_ms - board.nak_ms < NAK_HOLDOFF_MS)
        return;                          /* rate limit: one NAK per gap per 40 ms */
    board.nak_valid = 1;
    board.nak_expected = board.expected_seq;
    board.nak_ms = board.now_ms;
    board.c.naks++;
    uint8_t p[LEN_NAK] = {board.expected_seq, code, credit(), board.state};
    send(T_NAK, p, LEN_NAK);
}

static void send_reject(uint8_t seq, uint8_t code, uint8_t detail, uint16_t seg_id)
{
    set_error(code);
    board.c.rejected++;
    uint8_t p[LEN_REJECT] = {seq, code, detail, credit(), board.state,
                             (uint8_t)seg_id, (uint8_t)(seg_id >> 8)};
    send(T_REJECT, p, LEN_REJECT);
}

static void send_status(void)
{
    uint8_t p[LEN_STATUS], *w = p;
    *w++ = board.state;
    *w++ = board.last_error;
    *w++ = queue_count(&board.queue);
    *w++ = credit();
    *w++ = (uint8_t)((board.pulses_on ? STF_PULSES_ON : 0) |
                     (board.stop_latched ? STF_STOP_LATCHED : 0) |
                     (board.have_position ? STF_HAVE_POSITION : 0));
    *w++ = board.expected_seq;
    for (uint8_t j = 0; j < N_JOINTS; j++)
        w = put16(w, (uint16_t)proto_pos(j));
    w = put16(w, board.segment_id);
    w = put16(w, board.c.frames_ok);
    w = put16(w, board.c.bad_crc);
    w = put16(w, board.c.naks);
    w = put16(w, board.c.duplicates);
    w = put16(w, board.c.segments_queued);
    w = put16(w, board.c.segments_executed);
    w = put16(w, board.c.rejected);
    w = put16(w, board.c.rx_overruns);
    put32(w, board.now_ms + hal_ms_since_tick()); /* to the ms, not to the servo frame */
    send(T_STATUS, p, LEN_STATUS);
}

/* ---- life cycle ----------------------------------------------------------------------- */
void proto_init(uint8_t reset_cause, uint32_t build_id)
{
    memset(&board, 0, sizeof board);
    board.state = ST_DISARMED;
    board.reset_cause = reset_cause;
    board.build_id = build_id;
    board.limits_crc = motion_limits_crc();
    if (reset_cause & 0x08)              /* MCUSR WDRF */
        board.last_error = ERR_WATCHDOG_RESET;
    clear_motion();
    for (uint8_t j = 0; j < N_JOINTS; j++)
        board.pos64[j] = 0;
    publish();                           /* pulses off */
    send_hello(0);
}

/* ARM: where the commanded pose is known (armed before, stopped, held), the arm is not sent
 * there in one frame but ramped, in a straight line at the slowest joint's speed limit, as an
 * internal segment that is not counted. Otherwise (after boot or DISARM: the servos were
 * unpowered) the pulses start at the given pose. */
static uint8_t do_arm(const int16_t q[N_JOINTS])
{
    int16_t now[N_JOINTS];
    uint16_t ramp = 0;
    if (!hal_stop_clearable())
        return ERR_STOPPED_LATCHED;
    if (board.have_position) {
        for (uint8_t j = 0; j < N_JOINTS; j++)
            now[j] = proto_pos(j);
        ramp = motion_ramp_ms(now, q);
        if (ramp == 0xFFFFu)
            return ERR_OVER_SPEED;       /* farther than one 65.5 s move: refused */
    }
    clear_motion();
    if (ramp) {
        set_pos(now);
        for (uint8_t j = 0; j < N_JOINTS; j++) {
            board.cur.q[j] = q[j];
            board.tail[j] = q[j];
        }
        board.cur.id = board.segment_id;
        board.cur.dur_ms = ramp;
        board.cur_valid = 1;
        board.ramping = 1;
    } else {
        set_pos(q);
    }
    board.have_position = 1;
    board.pulses_on = 1;
    board.stop_latched = 0;
    board.have_last_id = 0;
    board.last_error = ERR_NONE;
    board.state = ramp ? ST_MOVING : ST_IDLE;
    publish();                           /* first the new widths, then let the servo ISR load them */
    hal_clear_stop();
    return ERR_NONE;
}

void proto_stop(uint8_t cause)
{
    int16_t frozen[N_JOINTS];
    board.state = ST_STOPPED;
    board.stop_latched = 1;
    board.last_error = cause;
    clear_motion();
    hal_read_active(frozen);             /* what the pulses really are: the servo ISR froze them */
    if (board.have_position)
        set_pos(frozen);
}

void proto_arm_button(void)
{
    if (board.state == ST_STOPPED || board.state == ST_DISARMED) {
        if (!board.have_position) {
            set_error(ERR_NO_POSITION);
            return;
        }
        int16_t q[N_JOINTS];
        for (uint8_t j = 0; j < N_JOINTS; j++)
            q[j] = proto_pos(j);
        do_arm(q);                       /* refused while the STOP button is held */
    }
}

void proto_rx_overrun(uint16_t lost)
{
    board.c.rx_overruns = (uint16_t)(board.c.rx_overruns + lost);
    set_error(ERR_RX_OVERRUN);
}

void proto_rx_bad(void)
{
    board.c.bad_crc++;
    send_nak(ERR_BAD_CRC);
}

/* ---- frames --------------------------------------------------------------------------- */
static void get_q(const uint8_t *p, int16_t q[N_JOINTS])
{
    for (uint8_t j = 0; j < N_JOINTS; j++)
        q[j] = (int16_t)get16(p + 2 * j);
}

static void advance(uint16_t dt);

/* The queue was empty and the arm at rest: start the segment now rather than at the next servo
 * frame. The widths already published are for the next frame start, which is lead ms away, so
 * the segment is advanced by lead and the widths are replaced at once. */
static void start_from_rest(void)
{
    uint16_t since = hal_ms_since_tick();
    advance(since >= SERVO_FRAME_MS ? 0 : (uint16_t)(SERVO_FRAME_MS - since));
    publish();
}

/* 0: handled (answer sent, seq consumed); 1: NAK QUEUE_FULL sent, seq not consumed */
static uint8_t on_segment(uint8_t seq, uint8_t len, const uint8_t *p)
{
    uint8_t joint = 0xFF, err;
    segment_t s;
    if (board.state == ST_DISARMED) {
        send_reject(seq, ERR_NOT_ARMED, 0xFF, len >= 2 ? get16(p) : 0);
        return 0;
    }
    if (board.state == ST_STOPPED) {
        send_reject(seq, ERR_STOPPED_LATCHED, 0xFF, len >= 2 ? get16(p) : 0);
        return 0;
    }
    if (len != LEN_SEGMENT) {
        send_reject(seq, ERR_BAD_LENGTH, 0xFF, len >= 2 ? get16(p) : 0);
        return 0;
    }
    s.id = get16(p);
    s.dur_ms = get16(p + 2);
    get_q(p + 4, s.q);
    if (board.have_last_id && (uint16_t)(board.last_id - s.id) < 32768u) {
        board.c.duplicates++;
        send_ack(seq, ACK_DUP_SEGMENT);
        return 0;
    }
    if (s.dur_ms == 0) {
        send_reject(seq, ERR_BAD_DURATION, 0xFF, s.id);
        return 0;
    }
    err = motion_check_limits(s.q, &joint);
    if (!err)
        err = motion_check_speed(board.tail, s.q, s.dur_ms, &joint);
    if (err) {
        send_reject(seq, err, joint, s.id);
        return 0;
    }
    if (!queue_push(&board.queue, &s)) {
        send_nak(ERR_QUEUE_FULL);
        return 1;
    }
    for (uint8_t j = 0; j < N_JOINTS; j++)
        board.tail[j] = s.q[j];
    board.have_last_id = 1;
    board.last_id = s.id;
    board.c.segments_queued++;
    if (board.state == ST_IDLE) {
        board.state = ST_MOVING;
        start_from_rest();
    }
    send_ack(seq, 0);
    return 0;
}

/* state checks shared by HOLD and RESUME: 0 when allowed */
static uint8_t need_armed(uint8_t seq, uint8_t len)
{
    if (board.state == ST_DISARMED) {
        send_reject(seq, ERR_NOT_ARMED, 0xFF, 0);
        return 1;
    }
    if (board.state == ST_STOPPED) {
        send_reject(seq, ERR_STOPPED_LATCHED, 0xFF, 0);
        return 1;
    }
    if (len != 0) {
        send_reject(seq, ERR_BAD_LENGTH, 0xFF, 0);
        return 1;
    }
    return 0;
}

void proto_rx_frame(const uint8_t *body)
{
    uint8_t len = body[0], seq = body[1], type = body[2];
    const uint8_t *p = body + 3;

    board.c.frames_ok++;
    board.last_rx_ms = board.now_ms + hal_ms_since_tick(); /* to the ms, not to the frame */

    if (type == T_SYNC) {
        if (len != 0) {                  /* SYNC has no payload: refused, nothing changes */
            send_reject(seq, ERR_BAD_LENGTH, 0xFF, 0);
            return;
        }
        board.expected_seq = (uint8_t)(seq + 1);
        board.nak_valid = 0;
        send_hello(1);
        return;
    }
    uint8_t behind = (uint8_t)(board.expected_seq - seq);
    if (behind != 0) {
        if (behind <= 127) {
            board.c.duplicates++;
            send_ack((uint8_t)(board.expected_seq - 1), ACK_DUP_SEQ);
        } else {
            send_nak(ERR_SEQ_GAP);
        }
        return;
    }

    switch (type) {
    case T_SEGMENT:
        if (on_segment(seq, len, p))
            return;                      /* QUEUE_FULL: seq not consumed */
        break;
    case T_ARM: {
        int16_t q[N_JOINTS];
        uint8_t joint = 0xFF, err;
        if (len != LEN_ARM) {
            send_reject(seq, ERR_BAD_LENGTH, 0xFF, 0);
            break;
        }
        if (board.state == ST_MOVING) {
            send_reject(seq, ERR_BAD_STATE, 0xFF, 0);
            break;
        }
        get_q(p, q);
        err = motion_check_limits(q, &joint);
        if (!err)
            err = do_arm(q);
        if (err)
            send_reject(seq, err, joint, 0);
        else
            send_ack(seq, 0);
        break;
    }
    case T_HOLD:
        if (need_armed(seq, len))
            break;
        board.state = ST_HOLD;
        send_ack(seq, 0);
        break;
    case T_RESUME:
        if (need_armed(seq, len))
            break;
        if (board.state == ST_HOLD)
            board.state = (board.cur_valid || queue_count(&board.queue)) ? ST_MOVING : ST_IDLE;
        send_ack(seq, 0);
        break;
    case T_STATUS_REQ:
        if (len != 0) {
            send_reject(seq, ERR_BAD_LENGTH, 0xFF, 0);
            break;
        }
        board.expected_seq++;            /* STATUS reports the seq it will accept next */
        send_ack(seq, 0);
        send_status();
        return;
    case T_DISARM:
        if (len != 0) {
            send_reject(seq, ERR_BAD_LENGTH, 0xFF, 0);
            break;
        }
        if (board.state == ST_MOVING) {
            send_reject(seq, ERR_BAD_STATE, 0xFF, 0);
            break;
        }
        clear_motion();
        board.pulses_on = 0;
        board.have_position = 0;
        if (board.state != ST_STOPPED)   /* a latched STOP stays latched until ARM */
            board.state = ST_DISARMED;
        publish();
        send_ack(seq, 0);
        break;
    default:
        send_reject(seq, ERR_UNKNOWN_TYPE, 0xFF, 0);
        break;
    }
    board.expected_seq++;
}

/* ---- time ----------------------------------------------------------------------------- */
static void advance(uint16_t dt)
{
    if (!board.cur_valid) {
        if (!queue_pop(&board.queue, &board.cur)) {
            board.state = ST_IDLE;
            return;
        }
        board.cur_valid = 1;
        board.elapsed_ms = 0;
        board.segment_id = board.cur.id;
    }
    uint32_t el = (uint32_t)board.elapsed_ms + dt;
    while (el >= board.cur.dur_ms) {
        el -= board.cur.dur_ms;
        for (uint8_t j = 0; j < N_JOINTS; j++)
            board.start[j] = board.cur.q[j];
        if (board.ramping)
            board.ramping = 0;           /* the ARM ramp is not a host segment */
        else
            board.c.segments_executed++;
        board.segment_id = board.cur.id;
        if (!queue_pop(&board.queue, &board.cur)) {
            board.cur_valid = 0;
            board.elapsed_ms = 0;
            board.state = ST_IDLE;
            for (uint8_t j = 0; j < N_JOINTS; j++)
                board.pos64[j] = (int32_t)board.start[j] * 64;
            return;
        }
        board.segment_id = board.cur.id;
    }
    board.elapsed_ms = (uint16_t)el;
    for (uint8_t j = 0; j < N_JOINTS; j++)
        board.pos64[j] = motion_lerp64(board.start[j], board.cur.q[j], board.elapsed_ms,
                                       board.cur.dur_ms);
}

void proto_tick(uint16_t dt_ms)
{
    board.now_ms += dt_ms;
    if (board.state == ST_STOPPED)
        return;                          /* pulses frozen; nothing moves until ARM */
    if (board.state == ST_MOVING) {
        if ((int32_t)(board.now_ms - board.last_rx_ms) >= HOST_TIMEOUT_MS) {
            board.state = ST_HOLD;
            board.last_error = ERR_TIMEOUT_HOLD;
        } else {
            advance(dt_ms);
        }
    }
    publish();
}
