/* config.h - every tunable of the ESACO firmware in one place (GRBL style).
 *
 * The joint table is generated from limits.csv (joint_table.h); the host tests compare them, and
 * the CRC of the table is reported in HELLO (PROTOCOL.md section 7).
 */
#ifndef ESACO_CONFIG_H
#define ESACO_CONFIG_H

#include <stdint.h>

#define PROTOCOL_VERSION 1
#define N_JOINTS 7              /* q1..q6 and the gripper */

#ifndef BUILD_ID
#define BUILD_ID 0x00000000UL   /* the Makefile passes the git commit; 0 from the Arduino IDE */
#endif

/* ---- serial ---------------------------------------------------------------------------- */
#define BAUD 250000UL           /* exact at 16 MHz with U2X: UBRR = 7 */
#define RX_RING_SIZE 128        /* power of two */
#define TX_RING_SIZE 128        /* power of two */
#define RX_WINDOW 8             /* frames the host may have unacknowledged (HELLO) */

/* ---- motion ---------------------------------------------------------------------------- */
#define QUEUE_DEPTH 16          /* segments (HELLO queue_depth) */
#define SERVO_FRAME_MS 20       /* 50 Hz */
#define HOST_TIMEOUT_MS 250     /* no good frame this long while MOVING -> HOLD */
#define NAK_HOLDOFF_MS 40       /* no second NAK for the same expected seq within this */
#define CLAMP_MARGIN_TICKS 2    /* pulses stay 1 us inside [min_us, max_us]: above the 0.5 us
                                 * edge jitter, so no pulse ever reaches a limit */

/* Joint limits (paper Table 3), speed limits and pulse calibration.
 * Angles in deci-degrees, speeds in deci-degrees per second, pulses in microseconds;
 * us_per_100deg is the servo gain in microseconds per 100 degrees (us/deg * 100). */
typedef struct {
    int16_t min_ddeg, max_ddeg;
    uint16_t max_speed_ddeg_s;
    uint16_t centre_us;         /* pulse at angle 0 */
    uint16_t us_per_100deg;
    uint16_t min_us, max_us;    /* pulse clamp */
} joint_cfg_t;

/* The table itself (JOINT_TABLE) and the servo pins (SERVO_PORTD_MASK, SERVO_PORTB_MASK,
 * SERVO_SLOT_D, SERVO_SLOT_B) are generated from limits.csv, the actuator profile, by
 * `python -m core.arm.actuators` (a host test fails when the header is stale). */
#include "joint_table.h"

extern const joint_cfg_t joint_cfg[N_JOINTS];

/* ---- pins (README.md "Pin map"; do not change, the simulator launcher wires these) -------- */
/* servos: from limits.csv (joint_table.h): q1..q4 on PD4..PD7, q5, q6, gripper on PB0..PB2 */
#define LED_PORTB_BIT 5         /* PB5, D13: on while pulses are on */
#define STOP_BUTTON_PIND_BIT 2  /* PD2, INT0 */
#define ARM_BUTTON_PIND_BIT 3   /* PD3, polled */
#define LCD_RS_BIT 0            /* PC0 */
#define LCD_E_BIT 1             /* PC1 */
#define LCD_D4_BIT 2            /* PC2..PC5 = D4..D7 */

#define WATCHDOG_TIMEOUT WDTO_250MS

#endif
