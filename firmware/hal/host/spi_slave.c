#include "hal_host.h"
#include "hal_spi.h"

static hal_spi_answer_fn answer;
static hal_spi_after_fn after;
static uint8_t loaded;

void hal_spi_slave_init(hal_spi_answer_fn on_answer, hal_spi_after_fn on_after)
{
    answer = on_answer;
    after = on_after;
    loaded = 0;
}

uint8_t hal_host_spi_transfer(uint8_t mosi)
{
    uint8_t miso = loaded;
    if (answer) {
        loaded = answer(mosi);
        if (after)
            after(mosi, loaded);
    } else {
        loaded = 0;
    }
    return miso;
}
