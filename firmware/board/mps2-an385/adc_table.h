/* The synthetic analog front end under emulation: a table of packets (tick, nine levels)
 * generated from a simulator scenario (tools/make_sensor_table.py). Conversion j (0..3) of
 * packet k finishes at tick prev + (j+1)(t_k - prev)/4, so the 4th finishes at t_k, the tick
 * the simulator latched for that packet, and the firmware sends it then. */
#ifndef KT_ADC_TABLE_H
#define KT_ADC_TABLE_H

#include <stdint.h>

#include "kt_hal.h"

extern const uint32_t kt_table_n;
extern const uint32_t kt_table_ticks[];        /* unwrapped tick of each packet */
extern const uint16_t kt_table_levels[][9];    /* field levels, Table 5.1 order */

typedef struct adc_table {
    uint32_t conversion;  /* conversions read so far */
    unsigned sel[2];
} adc_table;

kt_adc_hal adc_table_hal(adc_table *a);
int adc_table_done(const adc_table *a);

#endif
