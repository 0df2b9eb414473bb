/* buttons.c - see buttons.h. Both buttons pull their pin to ground; internal pull-ups. */
#include "buttons.h"
#include "codes.h"
#include "config.h"
#include "serial.h"

#include <avr/interrupt.h>
#include <avr/io.h>

static uint8_t arm_hist;

void buttons_init(void)
{
    DDRD &= (uint8_t)~(_BV(STOP_BUTTON_PIND_BIT) | _BV(ARM_BUTTON_PIND_BIT));
    PORTD |= _BV(STOP_BUTTON_PIND_BIT) | _BV(ARM_BUTTON_PIND_BIT);
    EICRA = (uint8_t)((EICRA & ~(_BV(ISC01) | _BV(ISC00))) | _BV(ISC01)); /* INT0 falling edge */
    EIFR = _BV(INTF0);
    EIMSK |= _BV(INT0);
    arm_hist = 0xFF;
}

ISR(INT0_vect)
{
    stop_latch(ERR_STOP_BUTTON);
}

uint8_t arm_button_poll(void)
{
    /* history of the last samples, 1 = released; a press is released, released, pressed, pressed */
    arm_hist = (uint8_t)((arm_hist << 1) | ((PIND >> ARM_BUTTON_PIND_BIT) & 1));
    return (arm_hist & 0x0F) == 0x0C;
}
