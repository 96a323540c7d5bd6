# The two commands of the README. Both set up what is missing first (scripts/setup.sh).
.PHONY: demo test setup avr

setup:
	@scripts/setup.sh

demo: setup
	.venv/bin/wristctl sim

test: setup
	PATH="$(CURDIR)/.venv/bin:$$PATH" .venv/bin/python -m pytest -q

# The AVR image (build/avr/wristctl.elf, .hex; prints flash and RAM use) and the simavr twin.
avr: setup
	$(MAKE) -f firmware/avr/Makefile
	$(MAKE) -f sim/pil/Makefile
