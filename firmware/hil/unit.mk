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

# images that crash, jump to nowhere, hang or reset on purpose, and images the harness must refuse
# (tests/test_avr_faults.py)
HIL_FAULTS := none:0 opcode:1 nowhere:2 hang:3 watchdog:4 slow:5
HIL_FAULT_CC = $(AVR_CC) -Os $(CWARN) -DF_CPU=8000000UL $(AVR_MMCU_INC)
$(HIL_OUT)/faults/%/sensor.elf: firmware/hil/fault_image.c
	@mkdir -p $(dir $@)
	$(HIL_FAULT_CC) -mmcu=$(AVR_MCU) -DFAULT=$(patsubst $*:%,%,$(filter $*:%,$(HIL_FAULTS))) $< $(AVR_LDFLAGS) -o $@
$(HIL_OUT)/refused/atmega328p.elf: firmware/hil/fault_image.c
	@mkdir -p $(dir $@)
	$(HIL_FAULT_CC) -mmcu=atmega328p -DFAULT=0 -DMCU_NAME='"atmega328p"' $< -mmcu=atmega328p -Wl,--undefined=_mmcu,--section-start=.mmcu=0x910000 -o $@
$(HIL_OUT)/refused/atmega1281.elf: firmware/hil/fault_image.c
	@mkdir -p $(dir $@)
	$(HIL_FAULT_CC) -mmcu=atmega1281 -DFAULT=0 -DMCU_NAME='"atmega1281"' $< -mmcu=atmega1281 -Wl,--undefined=_mmcu,--section-start=.mmcu=0x910000 -o $@
$(HIL_OUT)/refused/no-mmcu.elf: firmware/hil/fault_image.c
	@mkdir -p $(dir $@)
	$(HIL_FAULT_CC) -mmcu=$(AVR_MCU) -DFAULT=0 -DNO_MMCU $< -mmcu=$(AVR_MCU) -o $@

.PHONY: hil-faults
hil-faults: $(foreach f,$(HIL_FAULTS),$(HIL_OUT)/faults/$(firstword $(subst :, ,$(f)))/sensor.elf) \
            $(patsubst %,$(HIL_OUT)/refused/%.elf,atmega328p atmega1281 no-mmcu)
