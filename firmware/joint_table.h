/* joint_table.h - GENERATED from limits.csv by `python -m core.arm.actuators`;
 * do not edit: change the CSV and regenerate (a test compares the two).
 * Per channel: min_ddeg, max_ddeg, max_speed_ddeg_s, centre_us, us_per_100deg,
 * min_us, max_us. Servo pins: the masks and each slot's port bit. */
#ifndef ESACO_JOINT_TABLE_H
#define ESACO_JOINT_TABLE_H

#define JOINT_TABLE { \
    /* q1      */ {-1700,  1700,  1200,  1500,   550,   565,  2435 }, \
    /* q2      */ { -700,  1200,   900,  1500,   800,   940,  2460 }, \
    /* q3      */ {-1100,   700,  1200,  1500,   900,   510,  2130 }, \
    /* q4      */ {-1800,  1800,  1800,  1500,   550,   510,  2490 }, \
    /* q5      */ {-1200,  1200,  1800,  1500,   800,   540,  2460 }, \
    /* q6      */ {-3600,  3600,  2400,  1500,   275,   510,  2490 }, \
    /* gripper */ {    0,   900,  1800,  1000,  1111,  1000,  2000 }, \
}

#define SERVO_PORTD_MASK 0xF0
#define SERVO_PORTB_MASK 0x07
#define SERVO_SLOT_D {_BV(4), _BV(5), _BV(6), _BV(7), 0, 0, 0, 0}
#define SERVO_SLOT_B {0, 0, 0, 0, _BV(0), _BV(1), _BV(2), 0}

#endif
