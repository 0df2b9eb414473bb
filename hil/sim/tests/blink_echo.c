/* The launcher's own test program (not the product firmware): at boot it sends "HI <MCUSR>\n" and
 * writes "LCD OK" to an HD44780 on C0 (RS), C1 (E), C2..C5 (D4..D7); then it makes a 1500 us pulse
 * on B1 every 20 ms from Timer1, echoes every UART byte at 250000 baud, and stops the pulses while
 * D2 (active low) reads pressed. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/delay.h>

static void uart_put(uint8_t c) { while (!(UCSR0A & _BV(UDRE0))) {} UDR0 = c; }

static void lcd_nibble(uint8_t rs, uint8_t n)
{
	PORTC = (rs ? _BV(PC0) : 0) | ((n & 0x0f) << 2);
	PORTC |= _BV(PC1);
	_delay_us(1);
	PORTC &= ~_BV(PC1);
	_delay_us(50);
}

static void lcd_byte(uint8_t rs, uint8_t b) { lcd_nibble(rs, b >> 4); lcd_nibble(rs, b); }

ISR(TIMER1_COMPA_vect)
{
	static uint8_t phase;
	if (!(PIND & _BV(PD2))) { PORTB &= ~_BV(PB1); return; }
	if (phase == 0) { PORTB |= _BV(PB1); OCR1A = 3000 - 1; phase = 1; }      /* 1500 us high */
	else { PORTB &= ~_BV(PB1); OCR1A = 37000 - 1; phase = 0; }               /* 18500 us low */
}

ISR(USART_RX_vect) { uint8_t c = UDR0; uart_put(c); }

int main(void)
{
	uint8_t cause = MCUSR;
	MCUSR = 0;
	DDRB = _BV(PB1);
	DDRC = 0x3f;
	PORTD = _BV(PD2);
	UBRR0 = 3;                        /* 250000 baud at 16 MHz, U2X0 = 0 */
	UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
	UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
	uart_put('H'); uart_put('I'); uart_put(' '); uart_put('0' + cause); uart_put('\n');
	_delay_ms(20);
	lcd_nibble(0, 3); _delay_ms(5); lcd_nibble(0, 3); lcd_nibble(0, 3); lcd_nibble(0, 2);
	lcd_byte(0, 0x28); lcd_byte(0, 0x0c); lcd_byte(0, 0x06); lcd_byte(0, 0x01); _delay_ms(2);
	for (const char *s = "LCD OK"; *s; s++) lcd_byte(1, *s);
	lcd_byte(0, 0x80 | 0x40);
	lcd_byte(1, '0' + cause);
	TCCR1A = 0;
	TCCR1B = _BV(WGM12) | _BV(CS11);  /* CTC, clk/8: 0.5 us per tick */
	OCR1A = 37000 - 1;
	TIMSK1 = _BV(OCIE1A);
	sei();
	for (;;) {}
}
