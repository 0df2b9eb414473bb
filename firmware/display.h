/* display.h - what the 16x2 LCD shows (README.md "LCD layout"). Portable: the host tests check
 * the layout and the texts against codes.csv. */
#ifndef ESACO_DISPLAY_H
#define ESACO_DISPLAY_H

#include <stdint.h>
#include "codes.h"

#ifdef __AVR__
#include <avr/pgmspace.h>
#else
#define PROGMEM
#define pgm_read_byte(p) (*(const uint8_t *)(p))
#endif

#define LCD_COLS 16
#define LCD_ROWS 2

extern const char state_lcd[ST_COUNT][9] PROGMEM;
extern const char error_lcd[ERR_COUNT][13] PROGMEM;

/* row 0: state (8 chars, left), segments executed (8 chars, right-aligned)
 * row 1: "E" + 2-digit error code + " " + error text, padded with spaces */
void display_format(char out[LCD_ROWS * LCD_COLS], uint8_t state, uint16_t segments,
                    uint8_t error);

#endif
