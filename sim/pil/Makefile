# wristctl-pil, the processor-in-the-loop harness: build/pil/wristctl-pil
#   make -f sim/pil/Makefile            (or: make -C sim/pil)
# Static simavr libraries (the shared parts library drags in libGL), and the C++ plant of sim/
# (sim/plant.cpp, C API in sim/plant.h) compiled with the host g++.
ROOT  := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/../..)
OUT   := $(ROOT)/build/pil
CC    ?= gcc
CXX   ?= g++
# (Debian puts the static libraries in the compiler's multiarch folder: x86_64-linux-gnu, aarch64-linux-gnu, ...)
LIBDIR ?= /usr/lib/$(shell $(CC) -print-multiarch 2>/dev/null || echo x86_64-linux-gnu)
SIMAVR_CFLAGS := $(shell pkg-config --cflags simavr simavrparts 2>/dev/null || echo -I/usr/include/simavr -I/usr/include/simavr/parts)
CFLAGS ?= -O2 -g
CFLAGS += -std=gnu11 -Wall -Wextra -Werror -Wno-unused-parameter $(SIMAVR_CFLAGS)
CXXFLAGS ?= -O2 -g
CXXFLAGS += -std=c++14 -Wall -Wextra -Werror
LIBS  := $(LIBDIR)/libsimavrparts.a $(LIBDIR)/libsimavr.a -lelf -lutil -lpthread -lstdc++ -lm
PLANT_SRC := $(ROOT)/sim/plant.cpp
PLANT_OBJ := $(OUT)/plant.o

.PHONY: all clean
all: $(OUT)/wristctl-pil

$(PLANT_OBJ): $(PLANT_SRC) $(ROOT)/sim/plant.h $(ROOT)/sim/plant_impl.h
	@mkdir -p $(OUT)
	$(CXX) $(CXXFLAGS) -c $< -o $@

$(OUT)/wristctl-pil: $(ROOT)/sim/pil/harness.c $(ROOT)/sim/plant.h $(PLANT_OBJ)
	@mkdir -p $(OUT)
	$(CC) $(CFLAGS) $< $(PLANT_OBJ) $(LIBS) -o $@

clean:
	rm -rf $(OUT)
