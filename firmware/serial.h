/* serial.h - USART0 at 250000 baud with interrupt-driven rings; the STOP byte is taken out and
 * acted on inside the receive interrupt (AVR only). */
#ifndef ESACO_SERIAL_H
#define ESACO_SERIAL_H

#include <stdint.h>

void serial_init(void);
/* next received byte; 0 when none. Returns STOP events in order: see serial_stop_poll(). */
uint8_t serial_getc(uint8_t *c);
/* bytes lost on receive since boot (ring full, data overrun, framing error) */
uint16_t serial_rx_lost(void);
/* latch STOP now (call with interrupts disabled: from an interrupt) */
void stop_latch(uint8_t cause);
/* 1 when a STOP is due for the main loop: a STOP was latched and every byte received before it
 * has been taken with serial_getc() (so a frame sent before the STOP cannot undo it) */
uint8_t serial_stop_poll(uint8_t *cause);

#endif
