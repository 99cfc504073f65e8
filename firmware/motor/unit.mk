# The motor unit (firmware/motor): build/firmware/motor.elf for the ATmega1284P at 16 MHz from the
# external oscillator (1 Mbaud for the AX-12 bus needs it), its host build build/host/libmotor.so
# for the simulator (interface: firmware/hal/host/hal_host_motor.h), and the host tests.
MOTOR_F_CPU    := 16000000UL
MOTOR_APP      := $(addprefix firmware/motor/,fmath.c leg_geometry.c ik.c ax12_units.c leg_region.c gait.c swing.c \
                    ax12_packet.c ax12_bus.c servos.c debug_log.c spi_link.c motion.c standup.c motor.c)
MOTOR_HDR      := $(wildcard firmware/motor/*.h) firmware/hal/hal_uart.h firmware/hal/host/hal_host_motor.h
MOTOR_HAL      := clock critical spi_slave uart_ax12
MOTOR_HOST_SRC := $(MOTOR_APP) $(patsubst %,firmware/hal/host/%.c,$(MOTOR_HAL)) $(COMMON_SRC)
MOTOR_AVR_OBJ  := $(patsubst firmware/motor/%.c,$(AVR_OUT)/motor/%.o,$(MOTOR_APP) firmware/motor/main.c) \
                  $(patsubst %,$(AVR_OUT)/motor/hal/%.o,$(MOTOR_HAL) mmcu)
MOTOR_TESTS    := fmath ik ax12 gait spi loop
MOTOR_FLASH_MAX := 65536
MOTOR_RAM_MAX   := 8192
PROGRAMMER     ?= avrispmkII
PORT           ?= usb

FIRMWARE_IMAGES += $(AVR_OUT)/motor.elf
HOST_LIBS       += $(HOST_OUT)/libmotor.so
HOST_TESTS      += $(patsubst %,$(HOST_OUT)/test_motor_%,$(MOTOR_TESTS))

$(AVR_OUT)/motor/%.o: firmware/motor/%.c $(MOTOR_HDR) $(COMMON_HDR)
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_CFLAGS) -DF_CPU=$(MOTOR_F_CPU) -c $< -o $@
$(AVR_OUT)/motor/hal/%.o: firmware/hal/avr/%.c $(MOTOR_HDR) $(COMMON_HDR)
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_CFLAGS) -DF_CPU=$(MOTOR_F_CPU) $(AVR_MMCU_INC) -c $< -o $@

# the budget is checked on the image: flash = text + data, RAM = data + bss
$(AVR_OUT)/motor.elf: $(MOTOR_AVR_OBJ) $(AVR_OUT)/libhwcommon.a
	$(AVR_CC) $(AVR_LDFLAGS) $^ -lm -o $@.tmp
	@avr-size $@.tmp | awk 'NR == 2 { f = $$1 + $$2; r = $$2 + $$3; \
	  if (f > $(MOTOR_FLASH_MAX) || r > $(MOTOR_RAM_MAX)) { \
	    printf "motor.elf over budget: flash %d B (max $(MOTOR_FLASH_MAX)), RAM %d B (max $(MOTOR_RAM_MAX))\n", f, r; exit 1 } }'
	@mv $@.tmp $@
$(AVR_OUT)/motor.hex: $(AVR_OUT)/motor.elf
	avr-objcopy -O ihex -R .eeprom -R .mmcu $< $@

$(HOST_OUT)/libmotor.so: $(MOTOR_HOST_SRC) $(MOTOR_HDR) $(COMMON_HDR)
	@mkdir -p $(dir $@)
	gcc $(HOST_CFLAGS) -Ifirmware/motor -shared $(filter %.c,$^) -o $@ -lm

$(HOST_OUT)/test_motor_%: firmware/tests/test_motor_%.c firmware/tests/motor_rig.c firmware/tests/vectors.c \
                          $(MOTOR_HOST_SRC) $(MOTOR_HDR) firmware/tests/motor_rig.h $(COMMON_HDR)
	@mkdir -p $(dir $@)
	gcc $(HOST_CFLAGS) -Ifirmware/motor -Ifirmware/tests $(filter %.c,$^) -o $@ $(CMOCKA) -lm

# a board: `make flash-motor PROGRAMMER=<avrdude -c name> PORT=<avrdude -P port>`; once per new
# chip, `make fuses-motor` (low fuse 0xE0: external clock on XTAL1, no divide-by-8; the chip then
# needs the 16 MHz oscillator running to be programmed again)
.PHONY: flash-motor fuses-motor
flash-motor: setup $(AVR_OUT)/motor.hex
	@command -v avrdude >/dev/null || { echo "flash-motor: avrdude is not installed (apt-get install avrdude)"; exit 1; }
	avrdude -p m1284p -c $(PROGRAMMER) -P $(PORT) -U flash:w:$(AVR_OUT)/motor.hex:i
fuses-motor:
	@command -v avrdude >/dev/null || { echo "fuses-motor: avrdude is not installed (apt-get install avrdude)"; exit 1; }
	avrdude -p m1284p -c $(PROGRAMMER) -P $(PORT) -U lfuse:w:0xE0:m
