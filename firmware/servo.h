/* servo.h - seven servo pulses at 50 Hz from Timer1 compare A (AVR only). */
#ifndef ESACO_SERVO_H
#define ESACO_SERVO_H

#include <stdint.h>

#define SERVO_FRAME_TICKS 40000u        /* 20 ms at 2 MHz (prescaler 8) */

/* set by stop_latch() in the receive / INT0 interrupts; while set the servo interrupt loads no
 * new widths and does not change the on/off state: the pulses are frozen */
extern volatile uint8_t servo_stop_latched;

void servo_init(void);
/* servo frames started since boot (wraps) */
uint16_t servo_frame_count(void);
/* the same count and the Timer1 ticks since that frame started, read together */
void servo_frame_phase(uint16_t *count, uint16_t *ticks);

#endif
