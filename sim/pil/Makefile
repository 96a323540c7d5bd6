# wristctl-pil, the processor-in-the-loop harness: build/pil/wristctl-pil
#   make -f sim/pil/Makefile            (or: make -C sim/pil)
# Static simavr libraries (the shared parts library drags in libGL). PLANT_OBJS: objects of a
# plant with a C API (strong pil_plant_step/pil_plant_tick), linked in when given.
ROOT  := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/../..)
OUT   := $(ROOT)/build/pil
CC    ?= gcc
LIBDIR ?= /usr/lib/x86_64-linux-gnu
SIMAVR_CFLAGS := $(shell pkg-config --cflags simavr simavrparts 2>/dev/null || echo -I/usr/include/simavr -I/usr/include/simavr/parts)
CFLAGS ?= -O2 -g
CFLAGS += -std=gnu11 -Wall -Wextra -Werror -Wno-unused-parameter $(SIMAVR_CFLAGS)
LIBS  := $(LIBDIR)/libsimavrparts.a $(LIBDIR)/libsimavr.a -lelf -lutil -lpthread -lm
PLANT_OBJS ?=

.PHONY: all clean
all: $(OUT)/wristctl-pil

$(OUT)/wristctl-pil: $(ROOT)/sim/pil/harness.c $(PLANT_OBJS)
	@mkdir -p $(OUT)
	$(CC) $(CFLAGS) $< $(PLANT_OBJS) $(LIBS) -o $@ $(if $(PLANT_OBJS),-lstdc++)

clean:
	rm -rf $(OUT)
