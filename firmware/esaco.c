/* esaco.c - boot and the main loop (AVR only; GRBL's protocol.c): take bytes from the receive
 * ring through the frame parser into the protocol, act on STOP in stream order, tick the motion
 * once per servo frame, poll the ARM button, and feed the LCD one byte at a time. */
#include "esaco.h"
#include "buttons.h"
#include "codes.h"
#include "config.h"
#include "display.h"
#include "frame.h"
#include "lcd.h"
#include "protocol.h"
#include "serial.h"
#include "servo.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

/* The reset cause, read before anything else runs (avr-libc FAQ: .init3). After a watchdog reset
 * the watchdog stays on with its shortest timeout, so it is turned off here too. optiboot clears
 * MCUSR but leaves its old value in r2. */
uint8_t mcusr_mirror __attribute__((section(".noinit")));
uint8_t r2_mirror __attribute__((section(".noinit")));
void esaco_get_mcusr(void) __attribute__((naked, used, section(".init3")));
void esaco_get_mcusr(void)
{
    __asm__ __volatile__("sts r2_mirror, r2\n");
    mcusr_mirror = MCUSR;
    MCUSR = 0;
    wdt_disable();
}

static frame_rx_t rx;
static uint16_t last_frames, last_lost;
static char lcd_text[LCD_ROWS * LCD_COLS];

void esaco_setup(void)
{
    uint8_t cause = mcusr_mirror;
    if (cause == 0)
        cause = (uint8_t)((r2_mirror & 0x0F) | RESET_FROM_BOOTLOADER);
    cli();
    servo_init();
    serial_init();
    buttons_init();
    lcd_init();
    frame_rx_init(&rx);
    last_frames = servo_frame_count();
    last_lost = 0;
    proto_init(cause, BUILD_ID);         /* HELLO goes out as soon as interrupts are on */
    wdt_enable(WATCHDOG_TIMEOUT);
    sei();
}

uint16_t hal_ms_since_tick(void)
{
    uint16_t f, ticks;
    servo_frame_phase(&f, &ticks);
    return (uint16_t)((uint16_t)(f - last_frames) * SERVO_FRAME_MS + ticks / 2000u);
}

static void tick(void)
{
    uint16_t f = servo_frame_count();
    if (f == last_frames)
        return;
    uint16_t df = (uint16_t)(f - last_frames);
    last_frames = f;
    proto_tick((uint16_t)(df * SERVO_FRAME_MS));
    if (arm_button_poll())
        proto_arm_button();
    display_format(lcd_text, board.state, board.c.segments_executed, board.last_error);
    lcd_show(lcd_text);
}

void esaco_loop(void)
{
    uint8_t c, cause;
    wdt_reset();
    tick();                              /* first, so a segment arriving now sees a fresh tick */

    for (uint8_t n = 0; n < 64; n++) {   /* bounded, so the tick below is never starved */
        if (serial_stop_poll(&cause))
            proto_stop(cause);
        if (!serial_getc(&c))
            break;
        uint8_t r = frame_rx_byte(&rx, c);
        if (r == FRAME_GOOD)
            proto_rx_frame(rx.buf);
        else if (r == FRAME_BAD)
            proto_rx_bad();
    }
    if (serial_stop_poll(&cause))
        proto_stop(cause);

    uint16_t lost = serial_rx_lost();
    if (lost != last_lost) {
        proto_rx_overrun((uint16_t)(lost - last_lost));
        last_lost = lost;
    }

    tick();
    lcd_step();
}
