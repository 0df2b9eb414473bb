/* hal.h - what the portable protocol logic needs from the hardware. servo.c and serial.c
 * implement it on the board; test/hal_host.c on the host (the tests and the fuzzer). */
#ifndef ESACO_HAL_H
#define ESACO_HAL_H

#include <stdint.h>
#include "config.h"

/* one byte to the host (blocks while the transmit ring is full) */
void hal_tx(uint8_t b);
/* widths (Timer1 ticks) and angles for the next servo frames; loaded at a frame start unless
 * STOP is latched */
void hal_publish(const uint16_t ticks[N_JOINTS], const int16_t ddeg[N_JOINTS], uint8_t pulses_on);
/* the angles the servo interrupt is really putting out now (what a STOP froze) */
void hal_read_active(int16_t ddeg[N_JOINTS]);
/* milliseconds since the start of the servo frame that proto_tick() was last called for (a
 * segment that starts from rest starts now, not at the next frame boundary) */
uint16_t hal_ms_since_tick(void);
/* may ARM clear the STOP latch? 0 while a STOP is still pending (received but not yet handled
 * by the main loop) or the STOP button is held down */
uint8_t hal_stop_clearable(void);
/* clear the STOP latch (call after publishing the ARM positions); atomically re-checks
 * hal_stop_clearable() and keeps the latch if a STOP came in meanwhile */
void hal_clear_stop(void);

#endif
