# The hardware-in-the-loop harness: the real AVR images under simavr (libsimavr, the apt package
# libsimavr-dev). Its pkg-config file requires libelf's, which Debian ships only in libelf-dev,
# so the flags are spelled out: libsimavr.so brings its own libelf.
SIMAVR_CFLAGS := -I/usr/include/simavr
SIMAVR_LIBS   := -lsimavr
HIL_OUT       := $(BUILD)/hil

ELF_IMAGE := firmware/hil/elf_image.c firmware/hil/elf_image.h

$(HIL_OUT)/spi_isr_cycles: firmware/hil/spi_isr_cycles.c $(ELF_IMAGE)
	@mkdir -p $(dir $@)
	gcc -O2 -g $(CWARN) -D_DEFAULT_SOURCE $(SIMAVR_CFLAGS) $(filter %.c,$^) -o $@ $(SIMAVR_LIBS)

# per unit: the worst and median cycles from the SPI interrupt's entry to its SPDR load
.PHONY: hil-cycles
hil-cycles: setup $(HIL_OUT)/spi_isr_cycles $(AVR_OUT)/sensor.elf $(AVR_OUT)/motor.elf
	@$(HIL_OUT)/spi_isr_cycles $(AVR_OUT)/sensor.elf $(SENSOR_F_CPU:UL=) schemas/vectors/frames.txt | grep -v '^miso'
	@$(HIL_OUT)/spi_isr_cycles $(AVR_OUT)/motor.elf $(MOTOR_F_CPU:UL=) schemas/vectors/frames.txt | grep -v '^miso'

# the simulator's AVR backend (sim/avr.py): both images under simavr with the board's wires
$(HIL_OUT)/libhexwire_avr.so: firmware/hil/avr_unit.c firmware/hil/avr_unit.h $(ELF_IMAGE)
	@mkdir -p $(dir $@)
	gcc -O2 -g -fPIC -shared $(CWARN) -D_DEFAULT_SOURCE $(SIMAVR_CFLAGS) $(filter %.c,$^) -o $@ $(SIMAVR_LIBS)

.PHONY: hil-lib
hil-lib: $(HIL_OUT)/libhexwire_avr.so $(AVR_OUT)/sensor.elf $(AVR_OUT)/motor.elf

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

# The twin check of the motor unit's numbers (issue 12): schemas/vectors/motion.txt answered by the
# host build (build/hil/motion_vectors, the sources as libmotor.so builds them) and by the AVR build
# (build/firmware/motion_vectors.elf, the motor unit's own avr-gcc objects, under simavr through
# build/hil/motion_vectors_sim); tests/test_motion_vectors.py compares them line by line.
# `make motion-vectors` runs both; `make motion-vectors-write` rewrites the expected column from
# the host build.
MOTION_MATH    := fmath leg_geometry ik ax12_units leg_region gait swing
MOTION_VECTORS := schemas/vectors/motion.txt
MV_HDR         := firmware/hil/motion_vectors.h firmware/hil/vector_columns.h

$(HIL_OUT)/motion_vectors: firmware/hil/motion_vectors_host.c firmware/hil/motion_vectors.c firmware/hil/vector_columns.c \
                           $(patsubst %,firmware/motor/%.c,$(MOTION_MATH)) $(COMMON_SRC) $(MV_HDR) $(MOTOR_HDR) $(COMMON_HDR)
	@mkdir -p $(dir $@)
	gcc $(HOST_CFLAGS) -D_DEFAULT_SOURCE -Ifirmware/motor -Ifirmware/hil $(filter %.c,$^) -o $@ -lm

$(HIL_OUT)/motion_vectors_sim: firmware/hil/motion_vectors_sim.c firmware/hil/vector_columns.c $(MV_HDR)
	@mkdir -p $(dir $@)
	gcc -O2 -g $(CWARN) -D_DEFAULT_SOURCE $(SIMAVR_CFLAGS) -Ifirmware/hil $(filter %.c,$^) -o $@ $(SIMAVR_LIBS)

$(AVR_OUT)/hil/%.o: firmware/hil/%.c $(MV_HDR) $(MOTOR_HDR) $(COMMON_HDR)
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_CFLAGS) -DF_CPU=$(MOTOR_F_CPU) -Ifirmware/motor -Ifirmware/hil -c $< -o $@

$(AVR_OUT)/motion_vectors.elf: $(AVR_OUT)/hil/motion_vectors_avr.o $(AVR_OUT)/hil/motion_vectors.o \
                               $(patsubst %,$(AVR_OUT)/motor/%.o,$(MOTION_MATH)) $(AVR_OUT)/libhwcommon.a
	$(AVR_CC) $(AVR_LDFLAGS) $^ -lm -o $@

.PHONY: motion-vectors motion-vectors-write
motion-vectors: setup $(HIL_OUT)/motion_vectors $(HIL_OUT)/motion_vectors_sim $(AVR_OUT)/motion_vectors.elf
	$(HIL_OUT)/motion_vectors $(MOTION_VECTORS) > $(HIL_OUT)/motion_vectors.host.txt
	$(HIL_OUT)/motion_vectors_sim $(AVR_OUT)/motion_vectors.elf $(MOTION_VECTORS) > $(HIL_OUT)/motion_vectors.avr.txt
motion-vectors-write: setup $(HIL_OUT)/motion_vectors
	$(HIL_OUT)/motion_vectors --write $(MOTION_VECTORS)
