/* hal_host.h - the hardware boundary for host builds (tests, fuzzer): a transmit buffer, a model
 * of the servo interrupt's load rules and of the STOP latch. Not compiled into the firmware. */
#ifndef ESACO_HAL_HOST_H
#define ESACO_HAL_HOST_H

#include <stddef.h>
#include <stdint.h>
#include "config.h"

#define HOST_TX_MAX 65536

typedef struct {
    uint16_t ticks[N_JOINTS];
    int16_t ddeg[N_JOINTS];
    uint8_t on;
} host_set_t;

extern uint8_t host_tx[HOST_TX_MAX];
extern size_t host_tx_n;
extern host_set_t host_published, host_active;
extern uint8_t host_pub_new, host_latched, host_stop_pending, host_button_held;
extern unsigned host_publishes;
extern uint16_t host_ms_since_tick;      /* what hal_ms_since_tick() answers; reset to 20 */

void host_reset(void);
/* what the servo interrupt does at a frame start (widths) and gap start (on/off) */
void host_servo_frame(void);
/* the receive interrupt saw STOP (latch only; the main loop calls proto_stop later) */
void host_stop_isr(void);

#endif
