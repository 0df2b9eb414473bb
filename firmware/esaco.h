/* esaco.h - the firmware's setup and loop, called from firmware.ino (Arduino IDE) or from
 * make/main.cpp (the Makefile build, no Arduino core). */
#ifndef ESACO_ESACO_H
#define ESACO_ESACO_H

#ifdef __cplusplus
extern "C" {
#endif

void esaco_setup(void);
void esaco_loop(void);

#ifdef __cplusplus
}
#endif

#endif
