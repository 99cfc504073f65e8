# The hardware-in-the-loop harness: the real AVR images under simavr (libsimavr, the apt package
# libsimavr-dev). Its pkg-config file requires libelf's, which Debian ships only in libelf-dev,
# so the flags are spelled out: libsimavr.so brings its own libelf.
SIMAVR_CFLAGS := -I/usr/include/simavr
SIMAVR_LIBS   := -lsimavr
HIL_OUT       := $(BUILD)/hil

$(HIL_OUT)/spi_isr_cycles: firmware/hil/spi_isr_cycles.c
	@mkdir -p $(dir $@)
	gcc -O2 -g $(CWARN) -D_DEFAULT_SOURCE $(SIMAVR_CFLAGS) $< -o $@ $(SIMAVR_LIBS)

# per unit: the worst and median cycles from the SPI interrupt's entry to its SPDR load
.PHONY: hil-cycles
hil-cycles: setup $(HIL_OUT)/spi_isr_cycles $(AVR_OUT)/sensor.elf $(AVR_OUT)/motor.elf
	@$(HIL_OUT)/spi_isr_cycles $(AVR_OUT)/sensor.elf $(SENSOR_F_CPU:UL=) schemas/vectors/frames.txt | grep -v '^miso'
	@$(HIL_OUT)/spi_isr_cycles $(AVR_OUT)/motor.elf $(MOTOR_F_CPU:UL=) schemas/vectors/frames.txt | grep -v '^miso'

# the simulator's AVR backend (sim/avr.py): both images under simavr with the board's wires
$(HIL_OUT)/libhexwire_avr.so: firmware/hil/avr_unit.c firmware/hil/avr_unit.h
	@mkdir -p $(dir $@)
	gcc -O2 -g -fPIC -shared $(CWARN) -D_DEFAULT_SOURCE $(SIMAVR_CFLAGS) $< -o $@ $(SIMAVR_LIBS)

.PHONY: hil-lib
hil-lib: $(HIL_OUT)/libhexwire_avr.so $(FIRMWARE_IMAGES)
