/* motion.c - see motion.h. */
#include "motion.h"
#include "codes.h"
#include "crc.h"

const joint_cfg_t joint_cfg[N_JOINTS] = JOINT_TABLE;

void queue_init(seg_queue_t *q)
{
    q->head = 0;
    q->count = 0;
}

uint8_t queue_push(seg_queue_t *q, const segment_t *s)
{
    if (q->count >= QUEUE_DEPTH)
        return 0;
    uint8_t i = (uint8_t)((q->head + q->count) % QUEUE_DEPTH);
    q->s[i] = *s;
    q->count++;
    return 1;
}

uint8_t queue_pop(seg_queue_t *q, segment_t *out)
{
    if (q->count == 0)
        return 0;
    *out = q->s[q->head];
    q->head = (uint8_t)((q->head + 1) % QUEUE_DEPTH);
    q->count--;
    return 1;
}

uint8_t motion_check_limits(const int16_t q[N_JOINTS], uint8_t *joint)
{
    for (uint8_t j = 0; j < N_JOINTS; j++) {
        if (q[j] < joint_cfg[j].min_ddeg || q[j] > joint_cfg[j].max_ddeg) {
            *joint = j;
            return ERR_OUT_OF_LIMIT;
        }
    }
    return ERR_NONE;
}

uint16_t motion_ramp_ms(const int16_t from[N_JOINTS], const int16_t to[N_JOINTS])
{
    uint32_t longest = 0;
    for (uint8_t j = 0; j < N_JOINTS; j++) {
        int32_t d = (int32_t)to[j] - from[j];
        uint32_t ad = (uint32_t)(d < 0 ? -d : d);
        uint32_t v = joint_cfg[j].max_speed_ddeg_s;
        /* ceil(|d| * 1000 / v): the shortest whole-ms duration within the speed limit */
        uint32_t ms = (ad * 1000UL + v - 1) / v;
        if (ms > longest)
            longest = ms;
    }
    return longest > 65535UL ? 0xFFFFu : (uint16_t)longest;
}

uint8_t motion_check_speed(const int16_t from[N_JOINTS], const int16_t to[N_JOINTS],
                           uint16_t dur_ms, uint8_t *joint)
{
    for (uint8_t j = 0; j < N_JOINTS; j++) {
        int32_t d = (int32_t)to[j] - from[j];
        uint32_t ad = (uint32_t)(d < 0 ? -d : d);
        /* |d| / (dur / 1000) <= vmax  <=>  |d| * 1000 <= vmax * dur  (no overflow: 7.2e6, 1.6e8) */
        if (ad * 1000UL > (uint32_t)joint_cfg[j].max_speed_ddeg_s * dur_ms) {
            *joint = j;
            return ERR_OVER_SPEED;
        }
    }
    return ERR_NONE;
}

int32_t motion_lerp64(int16_t a, int16_t b, uint16_t t, uint16_t dur)
{
    int32_t q = ((int32_t)b - a) * (int32_t)t;        /* |q| <= 7200 * 65535 */
    int32_t whole = q / (int32_t)dur, rest = q % (int32_t)dur;
    return (int32_t)a * 64 + whole * 64 + (rest * 64) / (int32_t)dur;
}

int16_t motion_round64(int32_t p64)
{
    return (int16_t)(p64 >= 0 ? (p64 + 32) / 64 : -((-p64 + 32) / 64));
}

uint16_t motion_ticks(uint8_t j, int32_t p64)
{
    const joint_cfg_t *c = &joint_cfg[j];
    /* ticks = 2 * (centre_us + ddeg * us_per_100deg / 1000) = 2 * centre + p64 * us100 / 32000 */
    int32_t num = p64 * (int32_t)c->us_per_100deg;
    int32_t off = (num >= 0 ? num + 16000 : num - 16000) / 32000;
    int32_t t = 2 * (int32_t)c->centre_us + off;
    /* strictly inside the limits, by more than the interrupt jitter of an edge */
    if (t < 2 * (int32_t)c->min_us + CLAMP_MARGIN_TICKS)
        t = 2 * (int32_t)c->min_us + CLAMP_MARGIN_TICKS;
    if (t > 2 * (int32_t)c->max_us - CLAMP_MARGIN_TICKS)
        t = 2 * (int32_t)c->max_us - CLAMP_MARGIN_TICKS;
    return (uint16_t)t;
}

static uint16_t crc16le(uint16_t crc, uint16_t v)
{
    crc = crc_xmodem_update(crc, (uint8_t)v);
    return crc_xmodem_update(crc, (uint8_t)(v >> 8));
}

uint16_t motion_limits_crc(void)
{
    uint16_t crc = 0;
    for (uint8_t j = 0; j < N_JOINTS; j++) {
        const joint_cfg_t *c = &joint_cfg[j];
        crc = crc16le(crc, (uint16_t)c->min_ddeg);
        crc = crc16le(crc, (uint16_t)c->max_ddeg);
        crc = crc16le(crc, c->max_speed_ddeg_s);
        crc = crc16le(crc, c->centre_us);
        crc = crc16le(crc, c->us_per_100deg);
        crc = crc16le(crc, c->min_us);
        crc = crc16le(crc, c->max_us);
    }
    return crc;
}
