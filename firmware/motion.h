/* motion.h - segment queue, limit and speed checks, interpolation, angle to pulse (portable). */
#ifndef ESACO_MOTION_H
#define ESACO_MOTION_H

#include <stdint.h>
#include "config.h"

typedef struct {
    uint16_t id;
    uint16_t dur_ms;
    int16_t q[N_JOINTS];                 /* absolute targets, deci-degrees */
} segment_t;

typedef struct {
    segment_t s[QUEUE_DEPTH];
    uint8_t head;                        /* index of the oldest */
    uint8_t count;
} seg_queue_t;

void queue_init(seg_queue_t *q);
uint8_t queue_push(seg_queue_t *q, const segment_t *s);   /* 0 when full */
uint8_t queue_pop(seg_queue_t *q, segment_t *out);         /* 0 when empty */
static inline uint8_t queue_count(const seg_queue_t *q) { return q->count; }
static inline uint8_t queue_free(const seg_queue_t *q) { return (uint8_t)(QUEUE_DEPTH - q->count); }

/* ERR_NONE or ERR_OUT_OF_LIMIT, with the first offending joint in *joint */
uint8_t motion_check_limits(const int16_t q[N_JOINTS], uint8_t *joint);
/* ERR_NONE or ERR_OVER_SPEED: |to - from| / dur_ms must not exceed the joint's speed limit */
uint8_t motion_check_speed(const int16_t from[N_JOINTS], const int16_t to[N_JOINTS],
                           uint16_t dur_ms, uint8_t *joint);

/* the shortest duration (ms) of a straight move from -> to within every joint's speed limit
 * (0: no move; 0xFFFF: longer than a segment can be) */
uint16_t motion_ramp_ms(const int16_t from[N_JOINTS], const int16_t to[N_JOINTS]);

/* position at time t of dur (0 <= t <= dur) on the line a -> b, in 1/64 deci-degree */
int32_t motion_lerp64(int16_t a, int16_t b, uint16_t t, uint16_t dur);
/* 1/64 deci-degree -> deci-degree, rounded half away from zero */
int16_t motion_round64(int32_t p64);
/* pulse width in Timer1 ticks (0.5 us) for joint j at p64, clamped to
 * [min_us, max_us] and CLAMP_MARGIN_TICKS inside */
uint16_t motion_ticks(uint8_t j, int32_t p64);

/* CRC-16/XMODEM of the 98-byte limits record (PROTOCOL.md section 7) */
uint16_t motion_limits_crc(void);

#endif
