/* codes.h - the numbers of codes.csv as C enums (a host test checks they agree). */
#ifndef ESACO_CODES_H
#define ESACO_CODES_H

/* reserved bytes (PROTOCOL.md section 2) */
#define FRAME_FLAG 0x7E
#define FRAME_ESC 0x7D
#define FRAME_ESC_MASK 0x23
#define STOP_BYTE 0x18

enum state {
    ST_DISARMED = 0,
    ST_IDLE = 1,
    ST_MOVING = 2,
    ST_HOLD = 3,
    ST_STOPPED = 4,
    ST_COUNT
};

enum error {
    ERR_NONE = 0,
    ERR_BAD_CRC = 1,
    ERR_SEQ_GAP = 2,
    ERR_BAD_LENGTH = 3,
    ERR_UNKNOWN_TYPE = 4,
    ERR_NOT_ARMED = 5,
    ERR_STOPPED_LATCHED = 6,
    ERR_OUT_OF_LIMIT = 7,
    ERR_OVER_SPEED = 8,
    ERR_QUEUE_FULL = 9,
    ERR_TIMEOUT_HOLD = 10,
    ERR_BAD_DURATION = 11,
    ERR_BAD_STATE = 12,
    ERR_RX_OVERRUN = 13,
    ERR_STOP_BYTE = 14,
    ERR_STOP_BUTTON = 15,
    ERR_WATCHDOG_RESET = 16,
    ERR_NO_POSITION = 17,
    ERR_COUNT
};

enum frame_type {
    T_SYNC = 0x01,
    T_ARM = 0x02,
    T_SEGMENT = 0x03,
    T_HOLD = 0x04,
    T_RESUME = 0x05,
    T_STATUS_REQ = 0x06,
    T_DISARM = 0x07,
    T_HELLO = 0x81,
    T_ACK = 0x82,
    T_NAK = 0x83,
    T_REJECT = 0x84,
    T_STATUS = 0x85
};

/* payload sizes (PROTOCOL.md section 4) */
#define LEN_ARM 14
#define LEN_SEGMENT 18
#define LEN_HELLO 13
#define LEN_ACK 4
#define LEN_NAK 4
#define LEN_REJECT 7
#define LEN_STATUS 42

/* ACK flags, STATUS flags */
#define ACK_DUP_SEQ 0x01
#define ACK_DUP_SEGMENT 0x02
#define STF_PULSES_ON 0x01
#define STF_STOP_LATCHED 0x02
#define STF_HAVE_POSITION 0x04

/* reset cause bits beyond MCUSR */
#define RESET_FROM_BOOTLOADER 0x80

#endif
