/* An emulated ICM-42688-P on the board's register bus: the host tests' mock register file
 * (tests/mock_bus.c) whose FIFO is filled from a table generated from the simulator's
 * modern-IMU profile (tools/make_sensor_table.py --format imu). A sample enters the FIFO when
 * its time has come and only while the chip is configured as the driver should configure it
 * (accel+gyro low-noise, stream-to-FIFO, packet 3), so a driver that gets the configuration
 * wrong loses samples and the test sees it. */
#ifndef KT_IMU_EMUL_H
#define KT_IMU_EMUL_H

#include <stdint.h>

#include "kt_hal.h"
#include "mock_bus.h"

extern const uint32_t kt_imu_table_n;
extern const uint32_t kt_imu_table_time_us[];
extern const int16_t kt_imu_table_acc_gyr[][6];
extern const int8_t kt_imu_table_temp8[];

typedef struct imu_emul {
    mock_icm chip;
    uint32_t next;       /* next table sample to produce */
    uint32_t skipped;    /* samples due while the chip was not configured */
} imu_emul;

kt_bus_hal imu_emul_init(imu_emul *e);
/* Produce every sample due at `now_us` (time since the first table sample's slot). */
void imu_emul_step(imu_emul *e, uint32_t now_us);
int imu_emul_done(const imu_emul *e);

#endif
