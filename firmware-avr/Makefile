# Mona board firmware (ATmega2560) and its host-side builds. `make -C firmware-avr help`.

MCU ?= atmega2560
F_CPU ?= 16000000UL
BAUD ?= 115200UL
AVRDUDE_PROGRAMMER ?= wiring
AVRDUDE_BAUD ?= 115200
AVRDUDE_PORT ?= $(PORT)
# What `make flash` writes, and what `make flash-eeprom` writes (bearing export-eeprom's image).
HEX ?= $(BUILD)/$(TARGET).hex
EEPROM ?=
# The Mega 2560 bootloader's 8 KiB boot section (high fuse 0xD8): an image must end below it.
BOOT_START := 253952
# The virtual board has no DTR line: its control socket gives the reset a real board gets
# when avrdude opens the port (theodolite sim board --bootloader prints the socket).
SIM_CONTROL ?=

BUILD := build
TARGET := mona
# Hardware-free modules: built for the AVR and also for the host tests.
PURE_SRCS := src/frame.c src/handler.c src/bearing.c src/bearing_model.c src/weight_store.c \
	src/sampling.c
FW_SRCS := src/main.c src/uart.c src/adc.c src/emit.c $(PURE_SRCS)

AVR_CC := avr-gcc
AVR_OBJCOPY := avr-objcopy
AVR_SIZE := avr-size
AVR_OBJDUMP := avr-objdump
AVR_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DBAUD=$(BAUD) -Os -std=gnu11 \
	-Wall -Wextra -Werror -ffunction-sections -fdata-sections -mrelax -MMD -MP -Isrc
AVR_LDFLAGS := -mmcu=$(MCU) -mrelax -Wl,--gc-sections -Wl,-Map=$(BUILD)/$(TARGET).map
# Shared prologue/epilogue code: smaller, slower calls; not for the per-bearing kernel.
COLD_OBJS := $(addprefix $(BUILD)/avr/,main.o handler.o weight_store.o frame.o sampling.o \
	bearing_model.o)
$(COLD_OBJS): AVR_CFLAGS += -mcall-prologues

HOST_CC ?= cc
HOST_CFLAGS := -std=c11 -O2 -g -Wall -Wextra -Werror -Isrc
SIMAVR_CFLAGS := $(shell pkg-config --cflags simavr simavrparts 2>/dev/null)
SIMAVR_LIBS := -lsimavrparts -lsimavr -lelf -lutil -lpthread

AVR_OBJS := $(FW_SRCS:src/%.c=$(BUILD)/avr/%.o)
HOST_TESTS := $(patsubst test/%.c,$(BUILD)/host/%,$(wildcard test/*.c))

.PHONY: all firmware host-tests host-lib sim bench avr-vectors flash flash-eeprom size clean help

all: firmware ## build build/mona.elf, .hex, .eep, .map and print the size report

firmware: $(BUILD)/$(TARGET).hex $(BUILD)/$(TARGET).eep size

help: ## list the targets
	@grep -hE '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | expand -t 14

$(BUILD)/avr/%.o: src/%.c
	@mkdir -p $(@D)
	$(AVR_CC) $(AVR_CFLAGS) -c $< -o $@

$(BUILD)/$(TARGET).elf: $(AVR_OBJS)
	$(AVR_CC) $(AVR_LDFLAGS) $^ -o $@

$(BUILD)/$(TARGET).hex: $(BUILD)/$(TARGET).elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

$(BUILD)/$(TARGET).eep: $(BUILD)/$(TARGET).elf
	$(AVR_OBJCOPY) -O ihex -j .eeprom --set-section-flags=.eeprom=alloc,load \
		--change-section-lma .eeprom=0 --no-change-warnings $< $@

size: $(BUILD)/$(TARGET).elf ## print flash and RAM use
	$(AVR_SIZE) --mcu=$(MCU) --format=avr $<

host-tests: $(HOST_TESTS) ## build the host-side C test programs (pytest runs them)

$(BUILD)/host/%: test/%.c $(PURE_SRCS) $(wildcard src/*.h)
	@mkdir -p $(@D)
	$(HOST_CC) $(HOST_CFLAGS) $< $(PURE_SRCS) -o $@ -lm

host-lib: $(BUILD)/host/libbearing.so ## the bearing kernel as a shared library (host ctypes)

KERNEL_SRCS := src/bearing.c src/bearing_model.c
$(BUILD)/host/libbearing.so: $(KERNEL_SRCS) src/bearing.h src/mona_protocol.h
	@mkdir -p $(@D)
	$(HOST_CC) $(HOST_CFLAGS) -fPIC -shared $(KERNEL_SRCS) -o $@

sim: $(BUILD)/virtual_board ## build the simavr harness (the virtual Mona board)

$(BUILD)/virtual_board: sim/virtual_board.c
	@mkdir -p $(@D)
	$(HOST_CC) -std=gnu11 -O2 -Wall -Wextra -Werror $(SIMAVR_CFLAGS) $< -o $@ $(SIMAVR_LIBS) -lm

BENCH_ELF := $(BUILD)/bench/kernel_cycles.elf

$(BENCH_ELF): bench/kernel_cycles.c $(KERNEL_SRCS) src/bearing.h src/mona_protocol.h
	@mkdir -p $(@D)
	$(AVR_CC) $(AVR_CFLAGS) bench/kernel_cycles.c $(KERNEL_SRCS) -Wl,--gc-sections -lm -o $@

$(BUILD)/bench_runner: sim/bench_runner.c
	@mkdir -p $(@D)
	$(HOST_CC) -std=gnu11 -O2 -Wall -Wextra -Werror $(SIMAVR_CFLAGS) $< -o $@ $(SIMAVR_LIBS)

# The kernel's vector check built for the AVR (its host twin is a host test program).
VECTORS_ELF := $(BUILD)/avr-test/kernel_vectors.elf

$(VECTORS_ELF): test/kernel_vectors.c $(KERNEL_SRCS) src/bearing.h src/mona_protocol.h
	@mkdir -p $(@D)
	$(AVR_CC) $(AVR_CFLAGS) test/kernel_vectors.c $(KERNEL_SRCS) -Wl,--gc-sections -o $@

$(BUILD)/uart_runner: bench/uart_runner.c
	@mkdir -p $(@D)
	$(HOST_CC) -std=gnu11 -O2 -Wall -Wextra -Werror $(SIMAVR_CFLAGS) $< -o $@ $(SIMAVR_LIBS)

avr-vectors: $(VECTORS_ELF) $(BUILD)/uart_runner $(BUILD)/host/kernel_vectors ## kernel vectors: AVR (simavr) against host C
	@$(BUILD)/uart_runner $(VECTORS_ELF) > $(BUILD)/avr-test/kernel_vectors.avr.txt
	@$(BUILD)/host/kernel_vectors > $(BUILD)/avr-test/kernel_vectors.host.txt
	@cmp -s $(BUILD)/avr-test/kernel_vectors.avr.txt $(BUILD)/avr-test/kernel_vectors.host.txt \
		&& echo "avr-vectors: $$(grep -c . $(BUILD)/avr-test/kernel_vectors.avr.txt) lines, AVR = host" \
		|| { diff $(BUILD)/avr-test/kernel_vectors.avr.txt $(BUILD)/avr-test/kernel_vectors.host.txt | head -20; \
		echo "error: the AVR kernel differs from the host C (above: < AVR, > host)" >&2; exit 1; }

bench: firmware sim host-lib $(BENCH_ELF) $(BUILD)/bench_runner ## cycles, accuracy, size, sampling rate (simavr)
	@BUILD=$(BUILD) bench/bench.sh

AVRDUDE_HINT = error: avrdude failed (above): check PORT=$(AVRDUDE_PORT) and MCU=$(MCU), and \
	that the board was reset just before (a real Mega resets when the port opens; the virtual \
	board needs SIM_CONTROL=its control socket)

define need_port
	@if [ -z "$(AVRDUDE_PORT)" ]; then \
		echo "error: PORT is empty: run make -C firmware-avr $@ PORT=/dev/ttyACM0" >&2; exit 2; fi
endef

# The reset avrdude's DTR toggle gives a real Mega; on the virtual board, through its socket.
define sim_reset
	@if [ -n "$(SIM_CONTROL)" ]; then python3 -c 'import socket, sys; \
		s = socket.socket(socket.AF_UNIX); s.connect(sys.argv[1]); s.sendall(b"reset\n"); \
		sys.exit(0 if s.recv(64).startswith(b"ok") else "error: the virtual board refused reset")' \
		"$(SIM_CONTROL)"; fi
endef

flash: $(HEX) ## flash over the bootloader: make flash PORT=/dev/ttyACM0 [HEX=...]
	$(need_port)
	@end=0; for e in $$($(AVR_OBJDUMP) -h $(HEX) | awk '$$1 ~ /^[0-9]+$$/ {print "0x"$$4"+0x"$$3}'); \
	do if [ $$(($$e)) -gt $$end ]; then end=$$(($$e)); fi; done; \
	if [ $$end -gt $(BOOT_START) ]; then \
		echo "error: $(HEX) ends at byte $$end, inside the bootloader's boot section (from" \
		"$(BOOT_START) = 0x3E000): make the firmware smaller" >&2; exit 2; fi
	$(sim_reset)
	avrdude -p $(MCU) -c $(AVRDUDE_PROGRAMMER) -P $(AVRDUDE_PORT) -b $(AVRDUDE_BAUD) -D \
		-U flash:w:$(HEX):i || { echo "$(AVRDUDE_HINT)" >&2; exit 1; }

# -V: the stk500v2 bootloader writes EEPROM right but reads it back at twice the address, so
# avrdude's verify would fail; INFO and GET_WEIGHTS check the weights instead.
flash-eeprom: ## write weights: make flash-eeprom PORT=/dev/ttyACM0 EEPROM=weights.eep
	$(need_port)
	@if [ -z "$(EEPROM)" ] || [ ! -f "$(EEPROM)" ]; then echo "error: EEPROM=$(EEPROM) is not a" \
		"file: write one with theodolite bearing export-eeprom W.json -o weights.eep" >&2; exit 2; fi
	$(sim_reset)
	avrdude -p $(MCU) -c $(AVRDUDE_PROGRAMMER) -P $(AVRDUDE_PORT) -b $(AVRDUDE_BAUD) -D -V \
		-U eeprom:w:$(EEPROM):i || { echo "$(AVRDUDE_HINT)" >&2; exit 1; }

clean: ## remove build/
	rm -rf $(BUILD)

-include $(AVR_OBJS:.o=.d)
