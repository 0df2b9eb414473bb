/* serial.c - see serial.h. */
#include "serial.h"
#include "codes.h"
#include "config.h"
#include "hal.h"
#include "servo.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#define RX_MASK (RX_RING_SIZE - 1)
#define TX_MASK (TX_RING_SIZE - 1)

static volatile uint8_t rx_buf[RX_RING_SIZE], rx_head, rx_tail;
static volatile uint8_t tx_buf[TX_RING_SIZE], tx_head, tx_tail;
static volatile uint16_t rx_lost;
static volatile uint8_t stop_events, stop_seen, stop_pos, stop_cause;

void serial_init(void)
{
    UBRR0 = (uint16_t)(F_CPU / (8UL * BAUD) - 1); /* 7: exactly 250000 with U2X */
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);    /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

void stop_latch(uint8_t cause)
{
    servo_stop_latched = 1;              /* the servo interrupt loads nothing new from now on */
    stop_events++;
    stop_cause = cause;
    stop_pos = rx_head;                  /* bytes before this were sent before the STOP */
}

ISR(USART_RX_vect)
{
    uint8_t st = UCSR0A;
    uint8_t c = UDR0;                    /* reading UDR0 clears the interrupt */
    if (c == STOP_BYTE) {
        stop_latch(ERR_STOP_BYTE);       /* with interrupts still off: nothing runs before this */
        return;
    }
    /* Let the servo interrupt in (keeps pulse jitter low), but not this one again: a byte that
     * arrives at once (simavr's burst mode) would otherwise nest without bound. */
    UCSR0B &= (uint8_t)~_BV(RXCIE0);
    sei();
    if (st & (_BV(FE0) | _BV(DOR0)))
        rx_lost++;
    uint8_t h = rx_head, n = (uint8_t)((h + 1) & RX_MASK);
    if (n == rx_tail) {
        rx_lost++;                       /* ring full: the byte is lost, the frame fails its CRC */
    } else {
        rx_buf[h] = c;
        rx_head = n;
    }
    cli();
    UCSR0B |= _BV(RXCIE0);
}

ISR(USART_UDRE_vect)
{
    uint8_t t = tx_tail;
    if (t == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[t];
    tx_tail = (uint8_t)((t + 1) & TX_MASK);
}

uint8_t serial_getc(uint8_t *c)
{
    uint8_t t = rx_tail;
    if (t == rx_head)
        return 0;
    *c = rx_buf[t];
    rx_tail = (uint8_t)((t + 1) & RX_MASK);
    return 1;
}

uint16_t serial_rx_lost(void)
{
    uint16_t n;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { n = rx_lost; }
    return n;
}

uint8_t serial_stop_poll(uint8_t *cause)
{
    uint8_t due = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        if (stop_events != stop_seen && rx_tail == stop_pos) {
            stop_seen = stop_events;
            *cause = stop_cause;
            due = 1;
        }
    }
    return due;
}

void hal_tx(uint8_t b)
{
    uint8_t h = tx_head, n = (uint8_t)((h + 1) & TX_MASK);
    while (n == tx_tail)
        wdt_reset();                     /* ring full: it drains at 25 bytes per ms */
    tx_buf[h] = b;
    tx_head = n;
    UCSR0B |= _BV(UDRIE0);
}

static uint8_t stop_button_held(void) { return !(PIND & _BV(STOP_BUTTON_PIND_BIT)); }

uint8_t hal_stop_clearable(void)
{
    uint8_t ok;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { ok = stop_events == stop_seen && !stop_button_held(); }
    return ok;
}

void hal_clear_stop(void)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        if (stop_events == stop_seen && !stop_button_held())
            servo_stop_latched = 0;
    }
}
