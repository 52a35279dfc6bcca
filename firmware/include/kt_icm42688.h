/* Driver for the TDK InvenSense ICM-42688-P 6-axis IMU: configuration and FIFO read over the
 * register bus HAL (SPI or I2C). Register addresses and bit fields follow the datasheet
 * (DS-000347, user bank 0); only what this driver uses is listed.
 *
 * FIFO packet 3 (accel + gyro, 16 bytes, big-endian): header, accel x,y,z (i16), gyro x,y,z
 * (i16), temperature (i8: T = t/2.07 + 25 degC), 16-bit ODR timestamp (us at the default
 * 1 us resolution, relative, wraps). */
#ifndef KT_ICM42688_H
#define KT_ICM42688_H

#include <stddef.h>
#include <stdint.h>

#include "kt_hal.h"
#include "kt_imu_frame.h"

/* user bank 0 registers */
#define ICM42688_DEVICE_CONFIG 0x11u  /* bit 0 SOFT_RESET_CONFIG */
#define ICM42688_INT_CONFIG 0x14u
#define ICM42688_FIFO_CONFIG 0x16u    /* bits 7:6 FIFO_MODE: 01 stream-to-FIFO */
#define ICM42688_TEMP_DATA1 0x1Du
#define ICM42688_ACCEL_DATA_X1 0x1Fu
#define ICM42688_INT_STATUS 0x2Du
#define ICM42688_FIFO_COUNTH 0x2Eu
#define ICM42688_FIFO_COUNTL 0x2Fu
#define ICM42688_FIFO_DATA 0x30u
#define ICM42688_SIGNAL_PATH_RESET 0x4Bu /* bit 1 FIFO_FLUSH */
#define ICM42688_INTF_CONFIG0 0x4Cu   /* bit 6 FIFO_COUNT_REC, 5 FIFO_COUNT_ENDIAN, 4 SENSOR_DATA_ENDIAN */
#define ICM42688_PWR_MGMT0 0x4Eu      /* bits 3:2 GYRO_MODE, 1:0 ACCEL_MODE (11 = low noise) */
#define ICM42688_GYRO_CONFIG0 0x4Fu   /* bits 7:5 GYRO_FS_SEL, 3:0 GYRO_ODR */
#define ICM42688_ACCEL_CONFIG0 0x50u  /* bits 7:5 ACCEL_FS_SEL, 3:0 ACCEL_ODR */
#define ICM42688_FIFO_CONFIG1 0x5Fu   /* bit 3 TMST_FSYNC_EN, 2 TEMP_EN, 1 GYRO_EN, 0 ACCEL_EN */
#define ICM42688_WHO_AM_I 0x75u
#define ICM42688_REG_BANK_SEL 0x76u

#define ICM42688_WHO_AM_I_VALUE 0x47u
#define ICM42688_FIFO_PACKET3_LEN 16u
/* FIFO header bits */
#define ICM42688_HDR_MSG 0x80u   /* FIFO empty */
#define ICM42688_HDR_ACCEL 0x40u
#define ICM42688_HDR_GYRO 0x20u
#define ICM42688_HDR_20 0x10u    /* 20-byte high-resolution packet (not enabled here) */
#define ICM42688_HDR_TMST_MASK 0x0Cu
/* The FIFO marks a sensor that has no valid sample (e.g. still starting) with this value. */
#define ICM42688_INVALID_SAMPLE (-32768)

typedef enum kt_icm_odr {
    KT_ICM_ODR_1000HZ = 0x06,
    KT_ICM_ODR_200HZ = 0x07,
    KT_ICM_ODR_100HZ = 0x08,
    KT_ICM_ODR_500HZ = 0x0F
} kt_icm_odr;

typedef enum kt_icm_status {
    KT_ICM_OK = 0,
    KT_ICM_BUS_ERROR = -1,
    KT_ICM_WRONG_DEVICE = -2,   /* WHO_AM_I did not read 0x47 */
    KT_ICM_BAD_CONFIG = -3,     /* range or rate not supported */
    KT_ICM_FIFO_CORRUPT = -4    /* a header that is not packet 3: FIFO flushed */
} kt_icm_status;

typedef struct kt_icm_config {
    kt_icm_odr odr;
    uint8_t accel_fs_g;    /* 2, 4, 8 or 16 */
    uint16_t gyro_fs_dps;  /* 250, 500, 1000 or 2000 */
} kt_icm_config;

typedef struct kt_icm42688 {
    const kt_bus_hal *bus;
    kt_icm_config cfg;
    uint8_t sensor_id;
    /* Device time: the FIFO's 16-bit timestamps accumulated into 32 bits. */
    uint32_t time_us;
    uint16_t last_tmst;
    int have_tmst;
    uint32_t packets;
    uint32_t invalid_packets;   /* packets with a -32768 marker, dropped */
    uint32_t fifo_flushes;
} kt_icm42688;

/* Reset, check WHO_AM_I, set ranges and rate, enable accel+gyro in low-noise mode and the
 * FIFO in stream mode with packet 3 (accel, gyro, temperature, timestamp). */
kt_icm_status kt_icm_init(kt_icm42688 *d, const kt_bus_hal *bus, const kt_icm_config *cfg,
                          uint8_t sensor_id);

/* Read every complete packet in the FIFO (at most `max` samples) into `out`; returns the
 * number of samples, or a negative kt_icm_status. Accel/gyro/temperature stay raw counts in
 * the sensor frame; temperature is widened to the register's 16-bit scale
 * (132.48 LSB/degC) so the wire carries one unit for both paths. */
int kt_icm_read_fifo(kt_icm42688 *d, kt_imu_sample *out, size_t max);

/* LSB per g and LSB per deg/s for the configured ranges. */
double kt_icm_accel_lsb_per_g(const kt_icm_config *cfg);
double kt_icm_gyro_lsb_per_dps(const kt_icm_config *cfg);

#endif
