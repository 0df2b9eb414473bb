/* buttons.h - STOP button on INT0 (acts like the STOP byte), ARM button polled (AVR only). */
#ifndef ESACO_BUTTONS_H
#define ESACO_BUTTONS_H

#include <stdint.h>

void buttons_init(void);
/* call once per servo frame (20 ms): 1 on a debounced press of ARM */
uint8_t arm_button_poll(void);

#endif
