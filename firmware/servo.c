/* servo.c - sequential servo pulses from Timer1 (AVR only).
 *
 * Timer1 runs free at 2 MHz (prescaler 8, 0.5 us ticks). Each 20 ms frame has eight slots: the
 * pulse of q1..q6 and the gripper, one after another, then a gap to the end of the frame. Every
 * compare-A interrupt starts the next slot. The port values for that slot were computed by the
 * interrupt before, so the very first thing the interrupt does is two OUT instructions: the fall
 * of one pulse and the rise of the next are written at a fixed number of cycles after the
 * compare, and the compare times themselves are exact sums of widths (OCR1A += width). Before
 * those two writes the interrupt waits until a fixed delay after the compare match, so a late
 * start (another interrupt was running) does not change any width.
 *
 * New widths are loaded only at a frame start and only while STOP is not latched; the on/off
 * state is taken at the start of the gap (it decides whether q1 rises at the next frame start).
 */
#include "servo.h"
#include "config.h"
#include "hal.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

typedef struct {
    uint16_t ticks[N_JOINTS];
    int16_t ddeg[N_JOINTS];
    uint8_t on;
} servo_set_t;

volatile uint8_t servo_stop_latched;

static servo_set_t sets[2];              /* written by the main loop: sets[pub] is published */
static volatile uint8_t pub, pub_new;
static servo_set_t active;               /* owned by the interrupt */
static volatile uint16_t frames;
static uint8_t slot, next_d, next_b;
static uint16_t frame_start;

/* longer than the worst interrupt latency: the longest section with interrupts off (INT0, the
 * transmit interrupt, the start of the receive interrupt, an atomic block: at most about 70
 * cycles) plus this interrupt's own prologue (about 37 cycles) */
#define EDGE_DELAY_TICKS 14              /* 7 us = 112 cycles */

#define PORTD_KEEP (_BV(STOP_BUTTON_PIND_BIT) | _BV(ARM_BUTTON_PIND_BIT)) /* button pull-ups */

static const uint8_t slot_d[8] = SERVO_SLOT_D; /* from limits.csv (joint_table.h) */
static const uint8_t slot_b[8] = SERVO_SLOT_B;

ISR(TIMER1_COMPA_vect)
{
    uint16_t t = OCR1A;
    /* Align the edges to EDGE_DELAY_TICKS after the compare match, whatever delayed this
     * interrupt (another interrupt, an atomic block): both edges of a pulse move by the same
     * amount, so the width is exact to one pass of this loop (about 9 cycles, 0.6 us). */
    while ((uint16_t)(TCNT1 - t) < EDGE_DELAY_TICKS)
        ;
    PORTD = next_d;                      /* end the previous pulse, start this slot's */
    PORTB = next_b;
    uint8_t s = slot;
    if (s == 0) {
        frame_start = t;
        frames++;
        if (!servo_stop_latched && pub_new) {
            active = sets[pub];
            pub_new = 0;
        }
    }
    if (s < 7) {
        OCR1A = t + active.ticks[s];
    } else {
        OCR1A = frame_start + SERVO_FRAME_TICKS;
        if (!servo_stop_latched || !sets[pub].on)
            active.on = sets[pub].on;    /* pulses may always be turned off (DISARM) */
    }
    s = (uint8_t)((s + 1) & 7);
    slot = s;
    uint8_t on = active.on;
    next_d = (uint8_t)(PORTD_KEEP | (on ? slot_d[s] : 0));
    next_b = (uint8_t)((on ? slot_b[s] | _BV(LED_PORTB_BIT) : 0));
}

void servo_init(void)
{
    DDRD |= SERVO_PORTD_MASK;
    DDRB |= SERVO_PORTB_MASK | _BV(LED_PORTB_BIT);
    PORTD = (uint8_t)((PORTD & ~SERVO_PORTD_MASK) | PORTD_KEEP);
    PORTB &= (uint8_t)~(SERVO_PORTB_MASK | _BV(LED_PORTB_BIT));
    next_d = PORTD_KEEP;
    next_b = 0;
    for (uint8_t j = 0; j < N_JOINTS; j++)
        active.ticks[j] = 3000;          /* 1.5 ms, not output while off */
    active.on = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        TCCR1A = 0;
        TCCR1B = _BV(CS11);              /* normal mode, clk/8 = 2 MHz */
        uint16_t now = TCNT1;
        OCR1A = now + 200;
        frame_start = (uint16_t)(now + 200 + 1000 - SERVO_FRAME_TICKS);
        slot = 7;                        /* the first compare ends a (short) gap */
        TIFR1 = _BV(OCF1A);
        TIMSK1 = _BV(OCIE1A);
    }
}

uint16_t servo_frame_count(void)
{
    uint16_t f;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { f = frames; }
    return f;
}

void servo_frame_phase(uint16_t *count, uint16_t *ticks)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        *count = frames;
        *ticks = (uint16_t)(TCNT1 - frame_start); /* >= 40000 if a frame start is pending */
    }
}

void hal_publish(const uint16_t ticks[N_JOINTS], const int16_t ddeg[N_JOINTS], uint8_t pulses_on)
{
    uint8_t w = (uint8_t)(pub ^ 1);      /* the interrupt only ever reads sets[pub] */
    for (uint8_t j = 0; j < N_JOINTS; j++) {
        sets[w].ticks[j] = ticks[j];
        sets[w].ddeg[j] = ddeg[j];
    }
    sets[w].on = pulses_on;
    pub = w;
    pub_new = 1;
}

void hal_read_active(int16_t ddeg[N_JOINTS])
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        for (uint8_t j = 0; j < N_JOINTS; j++)
            ddeg[j] = active.ddeg[j];
    }
}
