# vss_ros firmware for the Arduino Mega 2560 (Debian's gcc-avr, avr-libc, arduino-core-avr,
# arduino-mk; scripts/firmware_deps.sh installs them).
#   make -C firmware            build build-mega2560/firmware.elf and print flash / RAM use
#   make -C firmware host-test  the portable logic with g++ against docs/protocol_vectors.json
#   make -C firmware sim        the simavr harness (firmware/sim/vss_sim)
#   make -C firmware limits     vss_limits.h again from vss_ros/link_limits.py (committed;
#                               test/test_link_limits.py fails while it is out of date)
BOARD_TAG    = mega
BOARD_SUB    = atmega2560
ARDUINO_DIR  = /usr/share/arduino
TARGET       = firmware
# host link baud (115200 default; 1000000 is exact at 16 MHz): make VSS_BAUD=1000000
VSS_BAUD    ?= 115200
OBJDIR       = build-mega2560$(if $(filter-out 115200,$(VSS_BAUD)),-$(VSS_BAUD))
# Debian's arduino-core-avr expects a newer avr-gcc than the packaged 5.4
CXXFLAGS_STD = -std=gnu++11
CPPFLAGS    += -DDECIMAL_DIG=17 -DVSS_BAUD=$(VSS_BAUD)UL
LOCAL_CPP_SRCS = vss_link.cpp vss_device.cpp hal_mega.cpp
ARDUINO_LIBS =

ifeq ($(filter host-test sim limits clean-host,$(MAKECMDGOALS)),)
include /usr/share/arduino/Arduino.mk
endif

.PHONY: usage host-test sim limits
all: usage
usage: $(OBJDIR)/$(TARGET).elf
	@avr-size --mcu=atmega2560 -C $(OBJDIR)/$(TARGET).elf | sed -n '/Program/p;/Data/p'
	@avr-size -A $(OBJDIR)/$(TARGET).elf | awk '/^.text|^.data/{f+=$$2} /^.data|^.bss/{r+=$$2} \
	  END{printf "flash %d of 262144 bytes (%.1f %%), RAM %d of 8192 bytes (%.1f %%)\n", \
	  f, 100*f/262144, r, 100*r/8192}'

host-test: test/vectors.h
	g++ -std=c++11 -Wall -Wextra -Werror -O2 -I. -Itest -o test/host_test \
	  test/host_test.cpp vss_link.cpp vss_device.cpp
	./test/host_test

test/vectors.h: ../docs/protocol_vectors.json test/gen_vectors.py
	python3 test/gen_vectors.py $< > $@

sim: sim/vss_sim
sim/vss_sim: sim/vss_sim.c
	gcc -O2 -Wall -o $@ $< -I/usr/include/simavr -I/usr/include/simavr/parts \
	  $$(pkg-config --cflags --libs simavr simavrparts) -lelf -lpthread -lutil -lm

limits:
	python3 ../vss_ros/link_limits.py > vss_limits.h.tmp && mv vss_limits.h.tmp vss_limits.h
