# Firmware builds: the same C99 sources for the ATmega1284P (avr-gcc) and for the host (gcc).
# Only firmware/hal/ may touch a register. Each unit adds its own rules in firmware/<unit>/unit.mk,
# appending to FIRMWARE_IMAGES (AVR .elf), HOST_LIBS (shared libraries the simulator loads) and
# HOST_TESTS (cmocka binaries; each is run with the vector file as its argument).
CWARN       := -std=c99 -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes
COMMON_SRC  := firmware/common/hw_frame.c firmware/common/hw_crc.c firmware/common/hw_utf8.c firmware/common/hw_spi_slave.c $(GEN)/hw_messages.c
COMMON_HDR  := $(wildcard firmware/common/*.h firmware/hal/*.h firmware/hal/host/*.h) $(GEN)/.stamp
INC         := -Ifirmware/common -I$(GEN) -Ifirmware/hal

AVR_CC      := avr-gcc
AVR_MCU     := atmega1284p
AVR_CFLAGS  := -mmcu=$(AVR_MCU) -Os $(CWARN) -ffunction-sections -fdata-sections $(INC)
# .mmcu: the image's MCU and F_CPU for simavr (firmware/hal/avr/mmcu.c), kept and placed where simavr
# looks; avr_mcu_section.h is the only header of that folder
AVR_MMCU_INC := -I/usr/include/simavr/avr
AVR_LDFLAGS := -mmcu=$(AVR_MCU) -Wl,--gc-sections -Wl,--undefined=_mmcu,--section-start=.mmcu=0x910000
AVR_OUT     := $(BUILD)/firmware
HOST_OUT    := $(BUILD)/host
HOST_CFLAGS := -O2 -g $(CWARN) $(INC) -Ifirmware/hal/host -DHW_FIELD_TABLES -fPIC
CMOCKA      = $$(pkg-config --cflags --libs cmocka)

FIRMWARE_IMAGES :=
HOST_LIBS       :=
HOST_TESTS      := $(HOST_OUT)/test_frame_vectors $(HOST_OUT)/test_spi_slave
# the slave engine alone, for edge/scripted.py (the edge's tests and benches) through ctypes
HOST_LIBS       += $(HOST_OUT)/libspislave.so

include $(wildcard firmware/*/unit.mk)

.PHONY: firmware host-tests host-libs
firmware: setup $(AVR_OUT)/libhwcommon.a $(FIRMWARE_IMAGES)
	@echo "ATmega1284P codec library (firmware/common):"
	@avr-size -t $(AVR_OUT)/libhwcommon.a | tail -1 | awk '{printf "  text %s B, data %s B, bss %s B\n", $$1, $$2, $$3}'
	@for f in $(FIRMWARE_IMAGES); do echo "$$f:"; avr-size -C --mcu=$(AVR_MCU) $$f | grep -E "Program|Data"; done

host-tests: $(HOST_TESTS)
host-libs: $(HOST_LIBS)

$(AVR_OUT)/common/%.o: firmware/common/%.c $(COMMON_HDR)
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_CFLAGS) -c $< -o $@
$(AVR_OUT)/common/hw_messages.o: $(GEN)/.stamp
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_CFLAGS) -c $(GEN)/hw_messages.c -o $@
$(AVR_OUT)/libhwcommon.a: $(patsubst %,$(AVR_OUT)/common/%.o,hw_frame hw_crc hw_utf8 hw_spi_slave hw_messages)
	@rm -f $@ && avr-ar rcs $@ $^

$(HOST_OUT)/test_frame_vectors: firmware/tests/test_frame_vectors.c firmware/tests/vectors.c $(COMMON_SRC) $(COMMON_HDR)
	@mkdir -p $(dir $@)
	gcc $(HOST_CFLAGS) -Ifirmware/tests $(filter %.c,$^) -o $@ $(CMOCKA)

$(HOST_OUT)/test_spi_slave: firmware/tests/test_spi_slave.c $(COMMON_SRC) $(COMMON_HDR)
	@mkdir -p $(dir $@)
	gcc $(HOST_CFLAGS) $(filter %.c,$^) -o $@ $(CMOCKA)

$(HOST_OUT)/libspislave.so: firmware/tests/spi_slave_lib.c $(COMMON_SRC) $(COMMON_HDR)
	@mkdir -p $(dir $@)
	gcc $(HOST_CFLAGS) -shared $(filter %.c,$^) -o $@
