# The sensor unit (firmware/sensor): build/firmware/sensor.elf for the ATmega1284P, its host build
# build/host/libsensor.so for the simulator, and the host tests.
# F_CPU 8 MHz: the 2016 board runs the internal RC oscillator (low fuse 0xE2, see README).
SENSOR_F_CPU    := 8000000UL
SENSOR_APP      := $(addprefix firmware/sensor/,ir_calibration.c ir_filter.c ir_scheduler.c ir_reader.c lidar.c sensor_frames.c sensor.c)
SENSOR_HDR      := $(wildcard firmware/sensor/*.h)
SENSOR_HAL      := clock critical spi_slave adc lidar_capture
SENSOR_HOST_SRC := $(SENSOR_APP) $(patsubst %,firmware/hal/host/%.c,$(SENSOR_HAL)) $(COMMON_SRC)
SENSOR_AVR_OBJ  := $(patsubst firmware/sensor/%.c,$(AVR_OUT)/sensor/%.o,$(SENSOR_APP) firmware/sensor/main.c) \
                   $(patsubst %,$(AVR_OUT)/sensor/hal/%.o,$(SENSOR_HAL) mmcu)
SENSOR_TESTS    := calibration filter scheduler lidar spi
PROGRAMMER      ?= avrispmkII
PORT            ?= usb

FIRMWARE_IMAGES += $(AVR_OUT)/sensor.elf
HOST_LIBS       += $(HOST_OUT)/libsensor.so
HOST_TESTS      += $(patsubst %,$(HOST_OUT)/test_sensor_%,$(SENSOR_TESTS)) $(HOST_OUT)/test_sensor_hostlib

$(AVR_OUT)/sensor/%.o: firmware/sensor/%.c $(SENSOR_HDR) $(COMMON_HDR)
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_CFLAGS) -DF_CPU=$(SENSOR_F_CPU) -c $< -o $@
$(AVR_OUT)/sensor/hal/%.o: firmware/hal/avr/%.c $(COMMON_HDR)
	@mkdir -p $(dir $@)
	$(AVR_CC) $(AVR_CFLAGS) -DF_CPU=$(SENSOR_F_CPU) $(AVR_MMCU_INC) -c $< -o $@
SENSOR_FLASH_MAX := 32768
SENSOR_RAM_MAX   := 4096

$(AVR_OUT)/sensor.elf: $(SENSOR_AVR_OBJ) $(AVR_OUT)/libhwcommon.a
	$(AVR_CC) $(AVR_LDFLAGS) $^ -lm -o $@.tmp
	@avr-size $@.tmp | awk 'NR == 2 { f = $$1 + $$2; r = $$2 + $$3; \
	  if (f > $(SENSOR_FLASH_MAX) || r > $(SENSOR_RAM_MAX)) { \
	    printf "sensor.elf over budget: flash %d B (max $(SENSOR_FLASH_MAX)), RAM %d B (max $(SENSOR_RAM_MAX))\n", f, r; exit 1 } }'
	@mv $@.tmp $@
$(AVR_OUT)/sensor.hex: $(AVR_OUT)/sensor.elf
	avr-objcopy -O ihex -R .eeprom -R .mmcu $< $@

$(HOST_OUT)/libsensor.so: $(SENSOR_HOST_SRC) $(SENSOR_HDR) $(COMMON_HDR)
	@mkdir -p $(dir $@)
	gcc $(HOST_CFLAGS) -shared $(filter %.c,$^) -o $@ -lm

$(HOST_OUT)/test_sensor_%: firmware/tests/test_sensor_%.c firmware/tests/test_sensor_rig.c firmware/tests/vectors.c \
                           $(SENSOR_HOST_SRC) $(SENSOR_HDR) firmware/tests/test_sensor_rig.h $(COMMON_HDR)
	@mkdir -p $(dir $@)
	gcc $(HOST_CFLAGS) -Ifirmware/sensor -Ifirmware/tests $(filter %.c,$^) -o $@ $(CMOCKA) -lm

# loads the shared library the way the simulator does, so it tests what the simulator gets
$(HOST_OUT)/test_sensor_hostlib: firmware/tests/test_sensor_hostlib.c $(HOST_OUT)/libsensor.so $(COMMON_HDR)
	@mkdir -p $(dir $@)
	gcc $(HOST_CFLAGS) -DLIBSENSOR_PATH='"$(abspath $(HOST_OUT)/libsensor.so)"' $< -o $@ $(CMOCKA) -ldl

# a board: `make flash-sensor PROGRAMMER=<avrdude -c name> PORT=<avrdude -P port>`; once per new
# chip, `make fuses-sensor` (low fuse 0xE2: internal 8 MHz RC without the factory divide-by-8)
.PHONY: flash-sensor fuses-sensor
flash-sensor: setup $(AVR_OUT)/sensor.hex
	@command -v avrdude >/dev/null || { echo "flash-sensor: avrdude is not installed (apt-get install avrdude)"; exit 1; }
	avrdude -p m1284p -c $(PROGRAMMER) -P $(PORT) -U flash:w:$(AVR_OUT)/sensor.hex:i
fuses-sensor:
	@command -v avrdude >/dev/null || { echo "fuses-sensor: avrdude is not installed (apt-get install avrdude)"; exit 1; }
	avrdude -p m1284p -c $(PROGRAMMER) -P $(PORT) -U lfuse:w:0xE2:m
