# Firmware builds that need no board layer.
#   make -C firmware core-avr   the firmware core for the ATmega2560 (zero warnings), then avr-size
#   make -C firmware tables     regenerate core/tables_gen.h from the default config
AVR_CXX ?= avr-g++
AVR_SIZE ?= avr-size
MCU ?= atmega2560
BUILD ?= build
PYTHON ?= ../.venv/bin/python

CORE_SRC := core/lookup.cpp core/estimator.cpp core/estimator_avr.cpp core/control.cpp core/control_avr.cpp core/actuation.cpp core/controller.cpp
CORE_HDR := $(wildcard core/*.h)
WARN := -Wall -Wextra -Werror -Wpedantic -Wshadow -Wconversion -Wsign-conversion -Wdouble-promotion
AVR_FLAGS := -mmcu=$(MCU) -Os -std=gnu++14 -fno-exceptions -fno-rtti -fno-threadsafe-statics \
             -ffunction-sections -fdata-sections $(WARN) -Icore
CORE_ELF := $(BUILD)/avr-core-check/core-check.elf

.PHONY: core-avr tables clean

core-avr: $(CORE_ELF)
	$(AVR_SIZE) -A $(CORE_ELF) | grep -E '^\.(text|data|bss)|^Total'
	$(AVR_SIZE) $(CORE_ELF)

$(CORE_ELF): avr-core-check/main.cpp $(CORE_SRC) $(CORE_HDR)
	@mkdir -p $(dir $@)
	$(AVR_CXX) $(AVR_FLAGS) -Wl,--gc-sections avr-core-check/main.cpp $(CORE_SRC) -o $@

tables:
	$(PYTHON) -m wristctl.firmware.commands tables --out core/tables_gen.h

clean:
	rm -rf $(BUILD)/avr-core-check
