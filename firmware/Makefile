# ESACO firmware: Arduino Uno (ATmega328P, 16 MHz), built with Debian's avr-gcc and avr-libc,
# no Arduino core (make/main.cpp calls the sketch's setup() and loop()).
#
#   make                       build/esaco.elf and build/esaco.hex
#   make size                  avr-size of the image (flash, RAM)
#   make upload PORT=/dev/ttyACM0   flash a Uno through its bootloader (optiboot, 115200)
#   make test                  build and run the host unit tests of the portable logic
#   make fuzz [FUZZ_RUNS=200000]    libFuzzer on the frame parser + protocol (clang)
#   make sim-stack             run the image in simavr: stack high-water mark + smoke checks
#   make arduino               build the sketch the way the Arduino IDE does, against the Arduino
#                              core (Debian arduino-core-avr): proves it opens and links there
#   make clean

MCU      ?= atmega328p
F_CPU    ?= 16000000UL
PORT     ?= /dev/ttyACM0
UPLOAD_BAUD ?= 115200
FUZZ_RUNS ?= 200000
FUZZ_SEED ?= 1

CC       := avr-gcc
CXX      := avr-g++
OBJCOPY  := avr-objcopy
SIZE     := avr-size
HOSTCC   ?= gcc
FUZZCC   ?= clang

BUILD    ?= build
GIT_ID   := $(shell git rev-parse --short=8 HEAD 2>/dev/null)
BUILD_ID := 0x$(if $(GIT_ID),$(GIT_ID),0)UL

# portable logic (also built for the host) and the AVR-only drivers
PORTABLE := frame.c motion.c protocol.c display.c
AVR_ONLY := servo.c serial.c buttons.c lcd.c esaco.c
HEADERS  := $(wildcard *.h)

COMMON   := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DBUILD_ID=$(BUILD_ID) -Os -g -Wall -Wextra \
            -ffunction-sections -fdata-sections -I.
CFLAGS   := $(COMMON) -std=gnu11
CXXFLAGS := $(COMMON) -std=gnu++11 -fno-exceptions -fno-rtti
LDFLAGS  := -mmcu=$(MCU) -Wl,--gc-sections

OBJS := $(addprefix $(BUILD)/avr/,$(PORTABLE:.c=.o) $(AVR_ONLY:.c=.o)) \
        $(BUILD)/avr/firmware.ino.o $(BUILD)/avr/main.o

.PHONY: all size upload test fuzz arduino sim-stack clean

all: $(BUILD)/esaco.elf $(BUILD)/esaco.hex

$(BUILD)/avr/%.o: %.c $(HEADERS) | $(BUILD)/avr
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/avr/firmware.ino.o: firmware.ino $(HEADERS) | $(BUILD)/avr
	$(CXX) $(CXXFLAGS) -x c++ -c $< -o $@

$(BUILD)/avr/main.o: make/main.cpp | $(BUILD)/avr
	$(CXX) $(CXXFLAGS) -c $< -o $@

$(BUILD)/esaco.elf: $(OBJS)
	$(CC) $(LDFLAGS) $^ -o $@

$(BUILD)/esaco.hex: $(BUILD)/esaco.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

$(BUILD)/avr $(BUILD)/host $(BUILD)/fuzz:
	mkdir -p $@

size: $(BUILD)/esaco.elf
	$(SIZE) $<
	$(SIZE) -C --mcu=$(MCU) $< 2>/dev/null || true

upload: $(BUILD)/esaco.hex
	avrdude -p $(MCU) -c arduino -P $(PORT) -b $(UPLOAD_BAUD) -D -U flash:w:$<:i

# ---- host tests -------------------------------------------------------------------------
HOST_CFLAGS := -std=gnu11 -O1 -g -Wall -Wextra -I. -fsanitize=address,undefined \
               -fno-sanitize-recover=all
HOST_SRCS   := $(PORTABLE) test/hal_host.c

$(BUILD)/host/test_host: test/test_host.c $(HOST_SRCS) $(HEADERS) test/hal_host.h | $(BUILD)/host
	$(HOSTCC) $(HOST_CFLAGS) test/test_host.c $(HOST_SRCS) -o $@

test: $(BUILD)/host/test_host
	$(BUILD)/host/test_host vectors/frames.txt codes.csv limits.csv

# ---- the image in simavr (libsimavr): stack high-water mark and smoke checks ---------------
$(BUILD)/host/sim_stack: test/sim_stack.c frame.c $(HEADERS) | $(BUILD)/host
	$(HOSTCC) -std=gnu11 -O1 -g -Wall -I. -I/usr/include/simavr test/sim_stack.c frame.c \
	    -lsimavr -lelf -o $@

SIM_ELF ?= $(BUILD)/esaco.elf
sim-stack: $(BUILD)/host/sim_stack $(SIM_ELF)
	$(BUILD)/host/sim_stack $(SIM_ELF)

# ---- fuzzing ----------------------------------------------------------------------------
FUZZ_CFLAGS := -std=gnu11 -O1 -g -I. -Itest -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all

$(BUILD)/fuzz/fuzz_frame: fuzz/fuzz_frame.c $(HOST_SRCS) $(HEADERS) test/hal_host.h | $(BUILD)/fuzz
	$(FUZZCC) $(FUZZ_CFLAGS) fuzz/fuzz_frame.c $(HOST_SRCS) -o $@

$(BUILD)/fuzz/corpus/.stamp: vectors/frames.txt $(BUILD)/host/test_host | $(BUILD)/fuzz
	rm -rf $(BUILD)/fuzz/corpus && mkdir -p $(BUILD)/fuzz/corpus
	$(BUILD)/host/test_host --corpus $(BUILD)/fuzz/corpus vectors/frames.txt
	touch $@

fuzz: $(BUILD)/fuzz/fuzz_frame $(BUILD)/fuzz/corpus/.stamp
	rm -rf $(BUILD)/fuzz/work && cp -r $(BUILD)/fuzz/corpus $(BUILD)/fuzz/work
	$(BUILD)/fuzz/fuzz_frame -runs=$(FUZZ_RUNS) -seed=$(FUZZ_SEED) -max_len=512 \
	    -print_final_stats=1 -artifact_prefix=$(BUILD)/fuzz/ $(BUILD)/fuzz/work

# ---- the Arduino IDE's build, reproduced (core as an archive, .ino with Arduino.h on top) ---
ARDUINO_DIR ?= /usr/share/arduino/hardware/arduino/avr
ARDUINO_CORE := $(ARDUINO_DIR)/cores/arduino
ARDUINO_DEFS := -DARDUINO=10807 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR -DDECIMAL_DIG=17
ARDUINO_INC  := -I$(ARDUINO_CORE) -I$(ARDUINO_DIR)/variants/standard
ARD_COMMON   := -mmcu=$(MCU) -DF_CPU=$(F_CPU) $(ARDUINO_DEFS) $(ARDUINO_INC) -Os -w \
                -ffunction-sections -fdata-sections -I.
ARD_BUILD    := $(BUILD)/arduino
CORE_C   := $(wildcard $(ARDUINO_CORE)/*.c)
CORE_CPP := $(wildcard $(ARDUINO_CORE)/*.cpp)
CORE_S   := $(wildcard $(ARDUINO_CORE)/*.S)
CORE_OBJS := $(patsubst $(ARDUINO_CORE)/%,$(ARD_BUILD)/core/%.o,$(CORE_C) $(CORE_CPP) $(CORE_S))
SKETCH_OBJS := $(addprefix $(ARD_BUILD)/sketch/,$(PORTABLE:.c=.o) $(AVR_ONLY:.c=.o)) \
               $(ARD_BUILD)/sketch/firmware.ino.cpp.o

$(ARD_BUILD)/core/%.c.o: $(ARDUINO_CORE)/%.c
	@mkdir -p $(dir $@)
	$(CC) $(ARD_COMMON) -std=gnu11 -c $< -o $@
$(ARD_BUILD)/core/%.cpp.o: $(ARDUINO_CORE)/%.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(ARD_COMMON) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics -c $< -o $@
$(ARD_BUILD)/core/%.S.o: $(ARDUINO_CORE)/%.S
	@mkdir -p $(dir $@)
	$(CC) $(ARD_COMMON) -x assembler-with-cpp -c $< -o $@
$(ARD_BUILD)/core.a: $(CORE_OBJS)
	rm -f $@ && avr-gcc-ar rcs $@ $^

$(ARD_BUILD)/sketch/%.o: %.c $(HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(ARD_COMMON) -std=gnu11 -c $< -o $@
$(ARD_BUILD)/sketch/firmware.ino.cpp: firmware.ino
	@mkdir -p $(dir $@)
	printf '#include <Arduino.h>\n#line 1 "firmware.ino"\n' > $@ && cat $< >> $@
$(ARD_BUILD)/sketch/firmware.ino.cpp.o: $(ARD_BUILD)/sketch/firmware.ino.cpp $(HEADERS)
	$(CXX) $(ARD_COMMON) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics -c $< -o $@

$(ARD_BUILD)/firmware.ino.elf: $(SKETCH_OBJS) $(ARD_BUILD)/core.a
	$(CC) -Os -Wl,--gc-sections -mmcu=$(MCU) $(SKETCH_OBJS) $(ARD_BUILD)/core.a -lm -o $@

arduino: $(ARD_BUILD)/firmware.ino.elf
	$(SIZE) $<

clean:
	rm -rf $(BUILD)
