/* display.c - see display.h. */
#include "display.h"

const char state_lcd[ST_COUNT][9] PROGMEM = {
    "DISARMED", "IDLE", "MOVING", "HOLD", "STOPPED",
};

const char error_lcd[ERR_COUNT][13] PROGMEM = {
    "OK",           "BAD_CRC",    "SEQ_GAP",      "BAD_LENGTH",   "UNKNOWN_TYPE",
    "NOT_ARMED",    "STOP_LATCHED", "OUT_OF_LIMIT", "OVER_SPEED", "QUEUE_FULL",
    "TIMEOUT_HOLD", "BAD_DURATION", "BAD_STATE",  "RX_OVERRUN",   "STOP_BYTE",
    "STOP_BUTTON",  "WDT_RESET",  "NO_POSITION",
};

static void copy_p(char *dst, const char *src_p, uint8_t max)
{
    for (uint8_t i = 0; i < max; i++) {
        char ch = (char)pgm_read_byte(src_p + i);
        if (!ch)
            break;
        dst[i] = ch;
    }
}

void display_format(char out[LCD_ROWS * LCD_COLS], uint8_t state, uint16_t segments,
                    uint8_t error)
{
    for (uint8_t i = 0; i < LCD_ROWS * LCD_COLS; i++)
        out[i] = ' ';
    if (state < ST_COUNT)
        copy_p(out, state_lcd[state], 8);
    else
        out[0] = '?';
    /* segments executed, right-aligned in columns 8..15 */
    uint8_t col = LCD_COLS - 1;
    do {
        out[col--] = (char)('0' + segments % 10);
        segments /= 10;
    } while (segments && col >= 8);
    char *r1 = out + LCD_COLS;
    r1[0] = 'E';
    r1[1] = (char)('0' + (error / 10) % 10);
    r1[2] = (char)('0' + error % 10);
    if (error < ERR_COUNT)
        copy_p(r1 + 4, error_lcd[error], 12);
    else
        r1[4] = '?';
}
