/* lcd.h - HD44780 16x2 in 4-bit mode, write only, never blocking after init (AVR only). */
#ifndef ESACO_LCD_H
#define ESACO_LCD_H

#include "display.h"

/* blocking init (about 60 ms): call at boot, before the watchdog is on */
void lcd_init(void);
/* the text to show (32 chars: row 0 then row 1) */
void lcd_show(const char text[LCD_ROWS * LCD_COLS]);
/* send at most one command or character, at least 50 us after the previous one */
void lcd_step(void);

#endif
