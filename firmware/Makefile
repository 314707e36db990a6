# gaitbot firmware: the AVR build (ELF + .hex + size report), host unit tests, simavr tests.
#
#   make            AVR ELF and .hex in build/avr/, with flash / RAM / EEPROM use
#   make test       the above, then the host unit tests and the simavr tests under ctest
#   make flash PORT=/dev/ttyACM0    upload the .hex with avrdude (Arduino bootloader)
#   make vectors    regenerate vectors/vectors.json (Python, SDKs) and vectors/c_vectors.json (C)
#   make protocol   regenerate core/protocol_gen.h and the Python names from protocol.toml
#   make clean

MCU      ?= atmega2560
F_CPU    ?= 16000000
PORT     ?= /dev/ttyACM0
BUILD    := build
AVR_DIR  := $(BUILD)/avr
HOST_DIR := $(BUILD)/host
ELF      := $(AVR_DIR)/gaitbot-mega2560.elf
HEX      := $(AVR_DIR)/gaitbot-mega2560.hex

CORE_SRC := core/crc16.c core/gait_table.c core/packets.c core/player.c core/link.c \
            core/storage.c core/servo_read.c core/watch.c core/app.c
AVR_SRC  := avr/main.c
HEADERS  := $(wildcard core/*.h)

AVR_CC     := avr-gcc
AVR_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU)UL -Os -std=c99 -Wall -Wextra -Werror \
              -ffunction-sections -fdata-sections -Icore -idirafter /usr/include/simavr
AVR_LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections -Wl,--undefined=_mmcu,--section-start=.mmcu=0x910000

# Chip figures: ATmega2560 has 256 KiB flash (8 KiB of it the Arduino bootloader), 8 KiB SRAM,
# 4 KiB EEPROM. The gait store uses 2 slots of 512 bytes (core/storage.h).
FLASH_BYTES  := 253952
RAM_BYTES    := 8192
EEPROM_BYTES := 4096
STORE_BYTES  := 1024

.PHONY: all avr size test host-build clean flash vectors protocol
all: avr

avr: $(HEX) size

$(ELF): $(CORE_SRC) $(AVR_SRC) $(HEADERS) Makefile
	@mkdir -p $(AVR_DIR)
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ $(CORE_SRC) $(AVR_SRC)

$(HEX): $(ELF)
	avr-objcopy -O ihex -R .eeprom -R .mmcu $< $@

size: $(ELF)
	@avr-size -A $(ELF) | awk -v fb=$(FLASH_BYTES) -v rb=$(RAM_BYTES) -v eb=$(EEPROM_BYTES) -v sb=$(STORE_BYTES) ' \
	  $$1==".text"{t=$$2} $$1==".data"{d=$$2} $$1==".bss"{b=$$2} $$1==".noinit"{n=$$2} $$1==".eeprom"{e=$$2} \
	  END{ printf "size: flash %d B (%.1f%% of %d), RAM %d B static (%.1f%% of %d), EEPROM %d B gait store + %d B .eeprom (%.1f%% of %d)\n", \
	       t+d, 100*(t+d)/fb, fb, d+b+n, 100*(d+b+n)/rb, rb, sb, e, 100*(sb+e)/eb, eb }'

host-build: $(ELF)
	@cmake -S test -B $(HOST_DIR) -DFIRMWARE_ELF=$(abspath $(ELF)) -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
	@cmake --build $(HOST_DIR) -j 2 -- -s --no-print-directory

test: avr host-build
	cd $(HOST_DIR) && ctest --output-on-failure
	@grep -q "^FIGURE" $(HOST_DIR)/Testing/Temporary/LastTest.log || \
	  { echo "make test: the simavr tests did not run (install simavr libsimavr-dev libelf-dev)"; exit 1; }
	@echo "simavr figures:"; grep -h "^FIGURE\|^xl430_quadruped\|^power cut\|^ramp:\|^fault watch:" \
	  $(HOST_DIR)/Testing/Temporary/LastTest.log | sed 's/^/  /'

flash: $(HEX)
	avrdude -p m2560 -c wiring -P $(PORT) -b 115200 -D -U flash:w:$(HEX):i

vectors: host-build
	../.venv/bin/python vectors/gen_vectors.py
	$(HOST_DIR)/make_vectors vectors/c_vectors.json

protocol:
	python3 gen_protocol.py

clean:
	rm -rf $(BUILD)
