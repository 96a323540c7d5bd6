# The ATmega2560 image: build/avr/wristctl.elf and .hex, with flash and RAM use printed.
#   make -f firmware/avr/Makefile          (or: make -C firmware/avr)
# Sources and flags come from platformio.ini (firmware/avr/pio_env.py): listed once, so
# `pio run` builds the very same image.
ROOT   := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/../..)
OUT    := $(ROOT)/build/avr
PY     ?= python3
CXX    := avr-g++
OBJCOPY:= avr-objcopy
SIZE   := avr-size

SRCS   := $(shell cd $(ROOT) && $(PY) firmware/avr/pio_env.py sources)
FLAGS  := $(shell cd $(ROOT) && $(PY) firmware/avr/pio_env.py flags)
MCU    := -mmcu=atmega2560 -DF_CPU=16000000UL
CXXFLAGS := $(MCU) $(subst -I,-I$(ROOT)/,$(FLAGS)) -MMD -MP
LDFLAGS  := $(MCU) -Os -Wl,--gc-sections -Wl,-Map,$(OUT)/wristctl.map

OBJS   := $(patsubst %.cpp,$(OUT)/obj/%.o,$(SRCS))
ELF    := $(OUT)/wristctl.elf
HEX    := $(OUT)/wristctl.hex

.PHONY: all size clean print-%
all: $(HEX) size

$(OUT)/obj/%.o: $(ROOT)/%.cpp $(ROOT)/platformio.ini
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -c $< -o $@

# uart.o first: its 256-byte aligned RX ring then starts .bss (no padding before it; after the
# other objects it would leave up to 255 bytes unused)
$(ELF): $(OBJS)
	$(CXX) $(LDFLAGS) $(filter %/uart.o,$(OBJS)) $(filter-out %/uart.o,$(OBJS)) -o $@

$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom $< $@

# Flash = .text + .data; RAM = .data + .bss + .noinit (the stack comes on top: bench_avr
# measures its deepest point in the PIL twin).
size: $(ELF)
	@$(SIZE) -A $(ELF) | awk '/^\.text/{t=$$2} /^\.data/{d=$$2} /^\.bss/{b=$$2} /^\.noinit/{n=$$2} \
	  END{printf "wristctl.elf: flash %d bytes (%.1f%% of 253952), RAM static %d bytes (%.1f%% of 8192)\n", \
	  t+d, 100*(t+d)/253952, d+b+n, 100*(d+b+n)/8192}'

print-%:
	@echo $($*)

clean:
	rm -rf $(OUT)

-include $(OBJS:.o=.d)
