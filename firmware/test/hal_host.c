/* hal_host.c - see hal_host.h. */
#include "hal_host.h"
#include "hal.h"

#include <string.h>

uint8_t host_tx[HOST_TX_MAX];
size_t host_tx_n;
host_set_t host_published, host_active;
uint8_t host_pub_new, host_latched, host_stop_pending, host_button_held;
unsigned host_publishes;
uint16_t host_ms_since_tick = SERVO_FRAME_MS;

void host_reset(void)
{
    host_tx_n = 0;
    memset(&host_published, 0, sizeof host_published);
    memset(&host_active, 0, sizeof host_active);
    host_pub_new = host_latched = host_stop_pending = host_button_held = 0;
    host_publishes = 0;
    host_ms_since_tick = SERVO_FRAME_MS; /* by default a frame arrives just before a frame start */
}

uint16_t hal_ms_since_tick(void) { return host_ms_since_tick; }

void hal_tx(uint8_t b)
{
    if (host_tx_n < HOST_TX_MAX)
        host_tx[host_tx_n++] = b;
}

void hal_publish(const uint16_t ticks[N_JOINTS], const int16_t ddeg[N_JOINTS], uint8_t pulses_on)
{
    memcpy(host_published.ticks, ticks, sizeof host_published.ticks);
    memcpy(host_published.ddeg, ddeg, sizeof host_published.ddeg);
    host_published.on = pulses_on;
    host_pub_new = 1;
    host_publishes++;
}

void host_servo_frame(void)
{
    if (host_latched && !host_published.on)
        host_active.on = 0;              /* like servo.c: off is always allowed */
    if (!host_latched) {
        host_active.on = host_published.on;
        if (host_pub_new) {
            memcpy(host_active.ticks, host_published.ticks, sizeof host_active.ticks);
            memcpy(host_active.ddeg, host_published.ddeg, sizeof host_active.ddeg);
            host_pub_new = 0;
        }
    }
}

void host_stop_isr(void)
{
    host_latched = 1;
    host_stop_pending = 1;
}

void hal_read_active(int16_t ddeg[N_JOINTS])
{
    memcpy(ddeg, host_active.ddeg, sizeof host_active.ddeg);
}

uint8_t hal_stop_clearable(void) { return !host_stop_pending && !host_button_held; }

void hal_clear_stop(void)
{
    if (hal_stop_clearable())
        host_latched = 0;
}
