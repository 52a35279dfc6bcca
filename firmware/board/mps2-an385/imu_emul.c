#include "imu_emul.h"

#include "kt_icm42688.h"

kt_bus_hal imu_emul_init(imu_emul *e)
{
    mock_icm_init(&e->chip);
    e->next = 0;
    e->skipped = 0;
    return mock_icm_bus(&e->chip);
}

static int configured(const mock_icm *m)
{
    return m->reg[ICM42688_PWR_MGMT0] == 0x0F && m->reg[ICM42688_FIFO_CONFIG] == 0x40 &&
           m->reg[ICM42688_FIFO_CONFIG1] == 0x07;
}

void imu_emul_step(imu_emul *e, uint32_t now_us)
{
    while (e->next < kt_imu_table_n && kt_imu_table_time_us[e->next] <= now_us) {
        const int16_t *ag = kt_imu_table_acc_gyr[e->next];
        if (configured(&e->chip)) {
            /* header 0x68: accel + gyro + ODR timestamp (packet 3) */
            mock_icm_push(&e->chip, 0x68, ag, ag + 3, kt_imu_table_temp8[e->next],
                          (uint16_t)kt_imu_table_time_us[e->next]);
        } else {
            e->skipped++;
        }
        e->next++;
    }
}

int imu_emul_done(const imu_emul *e)
{
    return e->next >= kt_imu_table_n && e->chip.fifo_len == 0;
}
