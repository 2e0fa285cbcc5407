# The armscript board firmware for the ATmega328P at 16 MHz (Debian: gcc-avr,
# avr-libc). `make` builds build/armscript.elf and .hex; `make size` prints
# the flash and RAM use; `make flash` writes it with avrdude (PORT=...).
MCU = atmega328p
F_CPU = 16000000UL
CC = avr-gcc
OBJCOPY = avr-objcopy
SIZE = avr-size
# `make flash PORT=/dev/ttyACM0`: an Uno's bootloader (optiboot) listens
# at 115200 baud, an old Nano's at 57600 (BAUD=57600); PROGRAMMER=usbasp
# (and PORT=usb) writes through an ISP programmer instead.
PORT ?= /dev/ttyUSB0
BAUD ?= 115200
PROGRAMMER ?= arduino

CFLAGS = -mmcu=$(MCU) -DF_CPU=$(F_CPU) $(EXTRA_CFLAGS) -Os -std=gnu11 -Wall -Wextra -Werror \
	-ffunction-sections -fdata-sections -g
LDFLAGS = -mmcu=$(MCU) -Wl,--gc-sections

# BUILD=DIR builds into another folder (firmware/test.sh builds its variants,
# EXTRA_CFLAGS=..., side by side, each once).
BUILD ?= build
SRC = main.c proto.c motion.c serial.c
OBJ = $(SRC:%.c=$(BUILD)/%.o)

all: $(BUILD)/armscript.elf $(BUILD)/armscript.hex

$(BUILD)/%.o: %.c board.h motion.h proto.h serial.h | $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/armscript.elf: $(OBJ)
	$(CC) $(LDFLAGS) $^ -o $@

$(BUILD)/armscript.hex: $(BUILD)/armscript.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

# The disassembly, for counting an interrupt's cycles by hand.
build/armscript.lst: build/armscript.elf
	avr-objdump -d -S $< > $@

$(BUILD):
	mkdir -p $(BUILD)

size: build/armscript.elf
	$(SIZE) --format=avr --mcu=$(MCU) $< 2>/dev/null || $(SIZE) $<

flash: build/armscript.hex
	avrdude -p m328p -c $(PROGRAMMER) -P $(PORT) -b $(BAUD) -D -U flash:w:$<:i

clean:
	rm -rf build

.PHONY: all size flash clean
