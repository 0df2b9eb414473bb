/* lcd.c - see lcd.h. RS = PC0, E = PC1, D4..D7 = PC2..PC5, RW tied to ground. The main loop
 * calls lcd_step() each pass; it writes one byte only when 50 us (Timer1) have passed since the
 * last one, so the LCD never holds up the link or the servo interrupt. */
#include "lcd.h"
#include "config.h"

#include <avr/io.h>
#include <util/delay.h>

#define LCD_MASK 0x3F                    /* PC0..PC5 */

static char want[LCD_ROWS * LCD_COLS], shown[LCD_ROWS * LCD_COLS];
static uint8_t cursor;                   /* index the LCD writes next; 0xFF unknown */
static uint16_t last_op;

static void nibble(uint8_t rs, uint8_t n)
{
    uint8_t v = (uint8_t)((rs ? _BV(LCD_RS_BIT) : 0) | ((n & 0x0F) << LCD_D4_BIT));
    PORTC = (uint8_t)((PORTC & ~LCD_MASK) | v);
    PORTC |= _BV(LCD_E_BIT);
    _delay_us(1);
    PORTC &= (uint8_t)~_BV(LCD_E_BIT);   /* the LCD latches on the falling edge */
}

static void lcd_byte(uint8_t rs, uint8_t b)
{
    nibble(rs, (uint8_t)(b >> 4));
    nibble(rs, b);
}

void lcd_init(void)
{
    DDRC |= LCD_MASK;
    PORTC &= (uint8_t)~LCD_MASK;
    _delay_ms(50);
    nibble(0, 0x3);                      /* datasheet figure 24: 8-bit, three times, then 4-bit */
    _delay_ms(5);
    nibble(0, 0x3);
    _delay_us(200);
    nibble(0, 0x3);
    _delay_us(200);
    nibble(0, 0x2);
    _delay_us(100);
    lcd_byte(0, 0x28);                   /* 4-bit, 2 lines, 5x8 */
    _delay_us(100);
    lcd_byte(0, 0x0C);                   /* display on, no cursor */
    _delay_us(100);
    lcd_byte(0, 0x06);                   /* increment, no shift */
    _delay_us(100);
    lcd_byte(0, 0x01);                   /* clear */
    _delay_ms(3);
    for (uint8_t i = 0; i < LCD_ROWS * LCD_COLS; i++)
        want[i] = shown[i] = ' ';
    cursor = 0xFF;
    last_op = TCNT1;
}

void lcd_show(const char text[LCD_ROWS * LCD_COLS])
{
    for (uint8_t i = 0; i < LCD_ROWS * LCD_COLS; i++)
        want[i] = text[i];
}

void lcd_step(void)
{
    if ((uint16_t)(TCNT1 - last_op) < 100) /* 50 us: the slowest write takes 37 us */
        return;
    uint8_t i;
    for (i = 0; i < LCD_ROWS * LCD_COLS; i++)
        if (want[i] != shown[i])
            break;
    if (i == LCD_ROWS * LCD_COLS)
        return;
    if (cursor != i) {
        lcd_byte(0, (uint8_t)(0x80 | (i < LCD_COLS ? i : 0x40 + i - LCD_COLS)));
        cursor = i;
    } else {
        lcd_byte(1, (uint8_t)want[i]);
        shown[i] = want[i];
        cursor = (i == LCD_COLS - 1 || i == 2 * LCD_COLS - 1) ? 0xFF : (uint8_t)(i + 1);
    }
    last_op = TCNT1;
}
