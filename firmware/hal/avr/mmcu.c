/* What the image is for, in simavr's .mmcu section (simavr's avr_mcu_section.h convention): the MCU
 * and the clock the image was built for. It is never loaded into flash (linked at 0x910000, left
 * out of the .hex); simavr and the simulator's AVR harness read it from the ELF, so an image run
 * under simavr runs at its own F_CPU and one built for another part is refused. */
#include "avr_mcu_section.h"

AVR_MCU(F_CPU, "atmega1284p");
