// ESACO arm firmware for the Arduino Uno (ATmega328P, 16 MHz).
//
// Open this folder in the Arduino IDE (or `arduino-cli compile -b arduino:avr:uno firmware`).
// All the work is in the .c files next to this one (one file per concern, see README.md); this
// sketch only calls them. It uses Timer1 and USART0 directly and never references `Serial`, so
// the core's serial interrupt is not linked; the core keeps Timer0 for itself (millis), which
// this firmware does not use.
//
// `make -C firmware` builds the same sources without the Arduino core (make/main.cpp).
#include "esaco.h"

void setup() { esaco_setup(); }

void loop() { esaco_loop(); }
