# The ATmega2560 image: build/avr/wristctl.elf and .hex, with flash and RAM use printed.
#   make -f firmware/avr/Makefile          (or: make -C firmware/avr)
# Sources and flags come from platformio.ini (firmware/avr/pio_env.py): listed once, read as
# PlatformIO reads them, and linked in its order, so `pio run` builds the same image (with its
# own avr-gcc: PlatformIO brings its toolchain, this Makefile uses Debian's gcc-avr).
ROOT   := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/../..)
OUT    := $(ROOT)/build/avr
PY     ?= python3
CXX    := avr-g++
OBJCOPY:= avr-objcopy
SIZE   := avr-size

SRCS   := $(shell cd $(ROOT) && $(PY) firmware/avr/pio_env.py sources)
FLAGS  := $(shell cd $(ROOT) && $(PY) firmware/avr/pio_env.py flags)
ifeq ($(strip $(SRCS)),)
$(error no sources: `$(PY) firmware/avr/pio_env.py sources` printed none (is platformio.ini's build_src_filter right?))
endif
ifeq ($(strip $(FLAGS)),)
$(error no build flags: `$(PY) firmware/avr/pio_env.py flags` printed none (its message above))
endif
ifneq ($(filter-out %.cpp,$(SRCS)),)
$(error platformio.ini's build_src_filter takes $(filter-out %.cpp,$(SRCS)): this Makefile compiles .cpp files only)
endif
# The flags in a file of their own, rewritten only when they change, on which every object depends:
# the build id among them changes with each commit (the same rebuild pio does when its flags change).
FLAGS_FILE := $(OUT)/flags.txt
$(shell mkdir -p $(OUT) && { echo '$(FLAGS)' | cmp -s - $(FLAGS_FILE) || echo '$(FLAGS)' > $(FLAGS_FILE); })
MCU    := -mmcu=atmega2560 -DF_CPU=16000000UL
CXXFLAGS := $(MCU) $(subst -I,-I$(ROOT)/,$(FLAGS)) -MMD -MP
LDFLAGS  := $(MCU) -Os -Wl,--gc-sections -Wl,-Map,$(OUT)/wristctl.map

OBJS   := $(patsubst %.cpp,$(OUT)/obj/%.o,$(SRCS))
ELF    := $(OUT)/wristctl.elf
HEX    := $(OUT)/wristctl.hex

.PHONY: all size clean print-% toolchain
all: $(HEX) size

# One line that says what to install, rather than make's "avr-g++: No such file or directory".
toolchain:
	@for t in $(CXX) $(OBJCOPY) $(SIZE); do command -v $$t >/dev/null 2>&1 || { \
	  echo "$$t not found on PATH: the AVR image needs Debian's gcc-avr, binutils-avr and avr-libc (make setup installs them)" >&2; \
	  exit 1; }; done

$(OUT)/obj/%.o: $(ROOT)/%.cpp $(ROOT)/platformio.ini $(FLAGS_FILE) | toolchain
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -c $< -o $@

$(ELF): $(OBJS) | toolchain
	$(CXX) $(LDFLAGS) $(OBJS) -o $@

$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom $< $@

# Flash = .text + .data; RAM = .data + .bss + .noinit (the stack comes on top: bench_avr
# measures its deepest point in the PIL twin).
size: $(ELF) | toolchain
	@$(SIZE) -A $(ELF) | awk '/^\.text/{t=$$2} /^\.data/{d=$$2} /^\.bss/{b=$$2} /^\.noinit/{n=$$2} \
	  END{printf "wristctl.elf: flash %d bytes (%.1f%% of 253952), RAM static %d bytes (%.1f%% of 8192)\n", \
	  t+d, 100*(t+d)/253952, d+b+n, 100*(d+b+n)/8192}'

print-%:
	@echo $($*)

clean:
	rm -rf $(OUT)

-include $(OBJS:.o=.d)
