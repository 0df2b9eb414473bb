# The simulated Uno launcher, built from its own source against libsimavr and libsimavrparts.
#   make -C hil/sim            -> hil/sim/build/uno_sim
#   make -C hil/sim testfw     -> hil/sim/build/blink_echo.elf (the launcher's own test program)
CC ?= cc
CFLAGS ?= -O2 -g -Wall -Wextra -Wno-unused-parameter -std=gnu11
# Only simavr is asked of pkg-config: simavrparts.pc lists `gl` in Requires.private, so asking
# for it fails where libgl-dev is absent, although the launcher never uses OpenGL. The parts'
# headers sit in simavr/parts under the same include folder.
SIMAVR_INCLUDEDIR := $(shell pkg-config --variable=includedir simavr)
ifeq ($(SIMAVR_INCLUDEDIR),)
$(error pkg-config finds no simavr: install libsimavr-dev and libelf-dev (./dev.sh setup))
endif
SIMAVR_CFLAGS := $(shell pkg-config --cflags simavr) -I$(SIMAVR_INCLUDEDIR)/simavr/parts
SIMAVR_LIBS := -lsimavrparts -lsimavr -lelf -lpthread -lutil
BUILD := build

AVR_CC := avr-gcc
AVR_CFLAGS := -mmcu=atmega328p -DF_CPU=16000000UL -Os -Wall

all: $(BUILD)/uno_sim

$(BUILD)/uno_sim: uno_sim.c Makefile | $(BUILD)
	$(CC) $(CFLAGS) $(SIMAVR_CFLAGS) -o $@ $< $(SIMAVR_LIBS)

testfw: $(BUILD)/blink_echo.elf

$(BUILD)/blink_echo.elf: tests/blink_echo.c Makefile | $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) -o $@ $<

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)

.PHONY: all testfw clean
