/* The device tick: a 16-bit counter advanced by a 512 Hz timer interrupt (the PSoC sleep
 * timer's `sleepcounter` in Appendix C.1). It wraps every 128 s; hosts unwrap it. */
#ifndef KT_TICK_H
#define KT_TICK_H

#include <stdint.h>

#define KT_TICK_HZ 512u

typedef struct kt_tick {
    volatile uint16_t count;
} kt_tick;

static inline void kt_tick_reset(kt_tick *t) { t->count = 0; }

/* Call from the 512 Hz timer interrupt. Wraps 0xFFFF -> 0 by unsigned arithmetic. */
static inline void kt_tick_isr(kt_tick *t) { t->count = (uint16_t)(t->count + 1u); }

/* A 16-bit load is a single access on Cortex-M, so no interrupt masking is needed here
 * (on the thesis's 8-bit M8C it was two loads and could tear at a carry). */
static inline uint16_t kt_tick_now(const kt_tick *t) { return t->count; }

#endif
