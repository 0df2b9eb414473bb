/* test_host.c - host-built unit tests of the firmware's portable logic: CRC, frame parser and
 * encoder (against the shared vectors), codes and limits tables (against codes.csv and
 * limits.csv), motion (queue, limits, speed, interpolation, pulse mapping) and the protocol state
 * machine (arming, segments, sequencing, NAK, duplicates, credit, timeout, HOLD, STOP).
 *
 *   test_host VECTORS CODES_CSV LIMITS_CSV     run every test; exit 1 on any failure
 *   test_host --corpus DIR VECTORS             write each vector's wire bytes as a fuzz seed
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "codes.h"
#include "config.h"
#include "crc.h"
#include "display.h"
#include "frame.h"
#include "hal_host.h"
#include "motion.h"
#include "protocol.h"

/* ---- a small test runner ------------------------------------------------------------------ */
static const char *cur_test;
static int n_tests, n_checks, n_fail, test_failed;

#define CHECK(c)                                                                               \
    do {                                                                                       \
        n_checks++;                                                                            \
        if (!(c)) {                                                                            \
            n_fail++;                                                                          \
            test_failed = 1;                                                                   \
            fprintf(stderr, "%s:%d: %s: CHECK(%s) failed\n", __FILE__, __LINE__, cur_test, #c); \
        }                                                                                      \
    } while (0)
#define CHECK_EQ(a, b)                                                                         \
    do {                                                                                       \
        long long va_ = (long long)(a), vb_ = (long long)(b);                                  \
        n_checks++;                                                                            \
        if (va_ != vb_) {                                                                      \
            n_fail++;                                                                          \
            test_failed = 1;                                                                   \
            fprintf(stderr, "%s:%d: %s: %s == %lld, expected %s == %lld\n", __FILE__, __LINE__, \
                    cur_test, #a, va_, #b, vb_);                                               \
        }                                                                                      \
    } while (0)

static int n_passed;
#define RUN(fn)                                                                                \
    do {                                                                                       \
        cur_test = #fn;                                                                        \
        test_failed = 0;                                                                       \
        n_tests++;                                                                             \
        fn();                                                                                  \
        if (!test_failed)                                                                      \
            n_passed++;                                                                        \
        printf("%s %s\n", test_failed ? "FAIL" : "ok  ", #fn);                                 \
    } while (0)

/* ---- helpers ------------------------------------------------------------------------------ */
static int hexval(char c)
{
    if (c >= '0' && c <= '9')
        return c - '0';
    if (c >= 'A' && c <= 'F')
        return c - 'A' + 10;
    if (c >= 'a' && c <= 'f')
        return c - 'a' + 10;
    return -1;
}

static size_t parse_hex(const char *s, uint8_t *out, size_t max)
{
    size_t n = 0;
    if (!strcmp(s, "-"))
        return 0;
    while (s[0] && s[1] && n < max) {
        out[n++] = (uint8_t)(hexval(s[0]) * 16 + hexval(s[1]));
        s += 2;
    }
    return n;
}

static uint8_t enc_buf[256];
static size_t enc_n;
static void enc_put(uint8_t b) { enc_buf[enc_n++] = b; }

static size_t encode(uint8_t seq, uint8_t type, const uint8_t *p, uint8_t len)
{
    enc_n = 0;
    frame_encode(seq, type, p, len, enc_put);
    return enc_n;
}

/* the decoded frames the board sent */
typedef struct {
    uint8_t seq, type, len;
    uint8_t p[FRAME_MAX_PAYLOAD];
} reply_t;

static size_t reply_pos;
static frame_rx_t reply_rx;

static int next_reply(reply_t *r)
{
    while (reply_pos < host_tx_n) {
        uint8_t res = frame_rx_byte(&reply_rx, host_tx[reply_pos++]);
        if (res == FRAME_GOOD) {
            r->len = reply_rx.buf[0];
            r->seq = reply_rx.buf[1];
            r->type = reply_rx.buf[2];
            memcpy(r->p, reply_rx.buf + 3, r->len);
            return 1;
        }
        if (res == FRAME_BAD) {
            fprintf(stderr, "%s: the board sent a damaged frame\n", cur_test);
            n_fail++;
            test_failed = 1;
        }
    }
    return 0;
}

static void drain_replies(void)
{
    reply_t r;
    while (next_reply(&r))
        ;
}

static uint16_t le16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t le32(const uint8_t *p) { return le16(p) | ((uint32_t)le16(p + 2) << 16); }

static frame_rx_t board_rx;

/* bytes to the board exactly as its main loop takes them: STOP filtered out by the "ISR" */
static void feed(const uint8_t *wire, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        if (wire[i] == STOP_BYTE) {
            host_stop_isr();
            host_stop_pending = 0;       /* the main loop handles it at once */
            proto_stop(ERR_STOP_BYTE);
            continue;
        }
        uint8_t r = frame_rx_byte(&board_rx, wire[i]);
        if (r == FRAME_GOOD)
            proto_rx_frame(board_rx.buf);
        else if (r == FRAME_BAD)
            proto_rx_bad();
    }
}

static void send_frame(uint8_t seq, uint8_t type, const uint8_t *p, uint8_t len)
{
    encode(seq, type, p, len);
    feed(enc_buf, enc_n);
}

static void boot(void)
{
    host_reset();
    frame_rx_init(&board_rx);
    frame_rx_init(&reply_rx);
    reply_pos = 0;
    proto_init(0x02, 0x1234ABCDUL);
    host_servo_frame();
}

/* one servo frame: the interrupt loads what was published, then the main loop ticks */
static void frames(unsigned n)
{
    while (n--) {
        host_servo_frame();
        proto_tick(SERVO_FRAME_MS);
    }
}

static uint8_t *put_q(uint8_t *w, const int16_t q[N_JOINTS])
{
    for (int j = 0; j < N_JOINTS; j++) {
        *w++ = (uint8_t)q[j];
        *w++ = (uint8_t)((uint16_t)q[j] >> 8);
    }
    return w;
}

static void send_arm(uint8_t seq, const int16_t q[N_JOINTS])
{
    uint8_t p[LEN_ARM];
    put_q(p, q);
    send_frame(seq, T_ARM, p, LEN_ARM);
}

static void send_segment(uint8_t seq, uint16_t id, uint16_t dur, const int16_t q[N_JOINTS])
{
    uint8_t p[LEN_SEGMENT] = {(uint8_t)id, (uint8_t)(id >> 8), (uint8_t)dur, (uint8_t)(dur >> 8)};
    put_q(p + 4, q);
    send_frame(seq, T_SEGMENT, p, LEN_SEGMENT);
}

/* the next reply must be of this type; returns it */
static reply_t expect(uint8_t type)
{
    reply_t r;
    memset(&r, 0, sizeof r);
    int got = next_reply(&r);
    CHECK(got);
    if (got && r.type != type) {
        fprintf(stderr, "%s: reply type 0x%02X, expected 0x%02X (payload[1]=%d)\n", cur_test,
                r.type, type, r.p[1]);
        n_fail++;
        test_failed = 1;
    }
    return r;
}

static void expect_none(void)
{
    reply_t r;
    int got = next_reply(&r);
    CHECK(!got);
    if (got)
        fprintf(stderr, "%s: unexpected reply type 0x%02X\n", cur_test, r.type);
}

static const int16_t HOME[N_JOINTS] = {0, 0, 0, 0, 0, 0, 450};

/* boot, arm at HOME with seq 0, drop the replies */
static void armed(void)
{
    boot();
    send_arm(0, HOME);
    drain_replies();
}

static reply_t status(uint8_t seq)
{
    send_frame(seq, T_STATUS_REQ, NULL, 0);
    expect(T_ACK);
    return expect(T_STATUS);
}

/* ---- data files --------------------------------------------------------------------------- */
static const char *vectors_path, *codes_path, *limits_path;

static char *tok_val(char *line, const char *key)
{
    /* value of " key=" in a line of tokens (modifies nothing; returns a static copy) */
    static char val[4096];
    size_t kl = strlen(key);
    for (char *p = line; (p = strstr(p, key)) != NULL; p++) {
        if ((p == line || p[-1] == ' ') && p[kl] == '=') {
            const char *v = p + kl + 1;
            size_t n = strcspn(v, " \n");
            if (n >= sizeof val)
                n = sizeof val - 1;
            memcpy(val, v, n);
            val[n] = 0;
            return val;
        }
    }
    return NULL;
}

static int name_to_type(const char *s)
{
    static const struct { const char *n; int t; } m[] = {
        {"SYNC", T_SYNC}, {"ARM", T_ARM}, {"SEGMENT", T_SEGMENT}, {"HOLD", T_HOLD},
        {"RESUME", T_RESUME}, {"STATUS_REQ", T_STATUS_REQ}, {"DISARM", T_DISARM},
        {"HELLO", T_HELLO}, {"ACK", T_ACK}, {"NAK", T_NAK}, {"REJECT", T_REJECT},
        {"STATUS", T_STATUS},
    };
    for (size_t i = 0; i < sizeof m / sizeof m[0]; i++)
        if (!strcmp(s, m[i].n))
            return m[i].t;
    return -1;
}

typedef struct {
    char name[64];
    uint8_t wire[1024];
    size_t wn;
    int ok, bad, stops;
    int nf;
    struct { int seq, type; uint8_t p[64]; size_t pn; char line[8192]; } f[4];
} vec_t;

static int read_vectors(vec_t *vs, int max)
{
    FILE *fp = fopen(vectors_path, "r");
    if (!fp) {
        perror(vectors_path);
        exit(2);
    }
    char line[8192];
    int n = -1;
    while (fgets(line, sizeof line, fp)) {
        if (line[0] == 'V' && line[1] == ' ' && n + 1 < max) {
            vec_t *v = &vs[++n];
            memset(v, 0, sizeof *v);
            snprintf(v->name, sizeof v->name, "%s", tok_val(line, "name"));
            v->wn = parse_hex(tok_val(line, "wire"), v->wire, sizeof v->wire);
            v->ok = atoi(tok_val(line, "ok"));
            v->bad = atoi(tok_val(line, "bad"));
            v->stops = atoi(tok_val(line, "stops"));
        } else if (line[0] == 'F' && line[1] == ' ' && n >= 0 && vs[n].nf < 4) {
            vec_t *v = &vs[n];
            int k = v->nf++;
            v->f[k].seq = atoi(tok_val(line, "seq"));
            v->f[k].type = name_to_type(tok_val(line, "type"));
            v->f[k].pn = parse_hex(tok_val(line, "payload"), v->f[k].p, sizeof v->f[k].p);
            snprintf(v->f[k].line, sizeof v->f[k].line, "%s", line);
        }
    }
    fclose(fp);
    return n + 1;
}

static vec_t vecs[64];
static int n_vecs;

static vec_t *find_vec(const char *name)
{
    for (int i = 0; i < n_vecs; i++)
        if (!strcmp(vecs[i].name, name))
            return &vecs[i];
    fprintf(stderr, "vector %s not found\n", name);
    return NULL;
}

/* ---- tests: CRC and framing ---------------------------------------------------------------- */
static void test_crc_check_value_is_0x31C3(void)
{
    CHECK_EQ(crc_xmodem((const uint8_t *)"123456789", 9), 0x31C3);
    FILE *fp = fopen(vectors_path, "r");
    char line[8192];
    int seen = 0;
    while (fp && fgets(line, sizeof line, fp)) {
        if (line[0] == 'C' && line[1] == ' ') {
            uint8_t d[256];
            size_t n = parse_hex(tok_val(line, "data"), d, sizeof d);
            CHECK_EQ(crc_xmodem(d, (uint16_t)n), strtol(tok_val(line, "crc"), NULL, 16));
            seen++;
        }
    }
    if (fp)
        fclose(fp);
    CHECK(seen >= 1);
}

static void test_escaped_set_keeps_single_bit_errors_from_making_stop(void)
{
    /* every byte that can appear on the wire, other than STOP itself, is >= 2 bits from STOP */
    for (int b = 0; b < 256; b++) {
        int on_wire = (b == FRAME_FLAG || b == FRAME_ESC || !frame_is_escaped((uint8_t)b));
        if (frame_is_escaped((uint8_t)b))
            CHECK(!frame_is_escaped((uint8_t)(b ^ FRAME_ESC_MASK)));
        uint8_t escaped_form = (uint8_t)(b ^ FRAME_ESC_MASK);
        if (on_wire)
            CHECK(__builtin_popcount((unsigned)(b ^ STOP_BYTE)) >= 2);
        if (frame_is_escaped((uint8_t)b))
            CHECK(__builtin_popcount((unsigned)(escaped_form ^ STOP_BYTE)) >= 2);
    }
    int n = 0;
    for (int b = 0; b < 256; b++)
        n += frame_is_escaped((uint8_t)b);
    CHECK_EQ(n, 11);
}

static void test_vectors_parse_to_their_frames_and_counts(void)
{
    CHECK(n_vecs >= 30);
    for (int i = 0; i < n_vecs; i++) {
        vec_t *v = &vecs[i];
        frame_rx_t rx;
        frame_rx_init(&rx);
        int ok = 0, bad = 0, stops = 0;
        for (size_t k = 0; k < v->wn; k++) {
            if (v->wire[k] == STOP_BYTE) {
                stops++;
                continue;
            }
            uint8_t r = frame_rx_byte(&rx, v->wire[k]);
            if (r == FRAME_BAD)
                bad++;
            if (r == FRAME_GOOD) {
                if (ok < v->nf) {
                    CHECK_EQ(rx.buf[1], v->f[ok].seq);
                    CHECK_EQ(rx.buf[2], v->f[ok].type);
                    CHECK_EQ(rx.buf[0], v->f[ok].pn);
                    CHECK(memcmp(rx.buf + 3, v->f[ok].p, v->f[ok].pn) == 0);
                }
                ok++;
            }
        }
        if (ok != v->ok || bad != v->bad || stops != v->stops)
            fprintf(stderr, "vector %s: ok %d bad %d stops %d\n", v->name, ok, bad, stops);
        CHECK_EQ(ok, v->ok);
        CHECK_EQ(bad, v->bad);
        CHECK_EQ(stops, v->stops);
    }
}

static void test_encoder_reproduces_single_frame_vectors_byte_for_byte(void)
{
    int n = 0;
    for (int i = 0; i < n_vecs; i++) {
        vec_t *v = &vecs[i];
        if (v->ok != 1 || v->bad || v->stops || v->wn < 2 || v->wire[1] == FRAME_FLAG ||
            v->wire[0] != FRAME_FLAG)
            continue;
        size_t len = encode((uint8_t)v->f[0].seq, (uint8_t)v->f[0].type, v->f[0].p,
                            (uint8_t)v->f[0].pn);
        CHECK_EQ(len, v->wn);
        CHECK(memcmp(enc_buf, v->wire, v->wn) == 0);
        n++;
    }
    CHECK(n >= 15);
}

static void test_vector_fields_decode_like_the_firmware(void)
{
    int n = 0;
    for (int i = 0; i < n_vecs; i++) {
        vec_t *v = &vecs[i];
        for (int k = 0; k < v->nf; k++) {
            if (v->f[k].type != T_SEGMENT)
                continue;
            char *line = v->f[k].line;
            CHECK_EQ(le16(v->f[k].p), atol(tok_val(line, "f.id")));
            CHECK_EQ(le16(v->f[k].p + 2), atol(tok_val(line, "f.duration_ms")));
            char *q = tok_val(line, "f.q");
            for (int j = 0; j < N_JOINTS; j++) {
                CHECK_EQ((int16_t)le16(v->f[k].p + 4 + 2 * j), strtol(q, &q, 10));
                if (*q == ',')
                    q++;
            }
            n++;
        }
    }
    CHECK(n >= 5);
}

static void test_parser_survives_back_to_back_damage_and_recovers(void)
{
    frame_rx_t rx;
    frame_rx_init(&rx);
    /* 300 bytes of junk with no flag, then a good frame */
    for (int i = 0; i < 300; i++)
        CHECK_EQ(frame_rx_byte(&rx, (uint8_t)(0x41 + i % 20)), FRAME_NONE);
    CHECK_EQ(frame_rx_byte(&rx, FRAME_FLAG), FRAME_BAD);
    size_t n = encode(3, T_HOLD, NULL, 0);
    int good = 0;
    for (size_t i = 1; i < n; i++)
        good += frame_rx_byte(&rx, enc_buf[i]) == FRAME_GOOD;
    CHECK_EQ(good, 1);
}

static void test_largest_payload_round_trips(void)
{
    uint8_t p[FRAME_MAX_PAYLOAD];
    for (int i = 0; i < FRAME_MAX_PAYLOAD; i++)
        p[i] = (uint8_t)(i * 37 + 0x18);
    size_t n = encode(200, T_STATUS, p, FRAME_MAX_PAYLOAD);
    frame_rx_t rx;
    frame_rx_init(&rx);
    int good = 0;
    for (size_t i = 0; i < n; i++)
        if (frame_rx_byte(&rx, enc_buf[i]) == FRAME_GOOD)
            good = memcmp(rx.buf + 3, p, FRAME_MAX_PAYLOAD) == 0 && rx.buf[0] == 48;
    CHECK(good);
    for (size_t i = 0; i < n; i++)
        CHECK(enc_buf[i] != STOP_BYTE);
}

/* ---- tests: tables -------------------------------------------------------------------------- */
static void test_codes_csv_matches_the_c_enums_and_lcd_texts(void)
{
    FILE *fp = fopen(codes_path, "r");
    CHECK(fp != NULL);
    if (!fp)
        return;
    char line[1024];
    int states = 0, errors = 0, types = 0, bytes = 0;
    fgets(line, sizeof line, fp);
    while (fgets(line, sizeof line, fp)) {
        char kind[16], name[32], lcd[32];
        long code;
        char *f[5], *p = line;
        for (int i = 0; i < 5; i++) {
            f[i] = p;
            p = strchr(p, ',');
            if (!p)
                break;
            *p++ = 0;
        }
        snprintf(kind, sizeof kind, "%s", f[0]);
        code = strtol(f[1], NULL, 0);
        snprintf(name, sizeof name, "%s", f[2]);
        snprintf(lcd, sizeof lcd, "%s", f[3]);
        if (!strcmp(kind, "state")) {
            CHECK(code < ST_COUNT);
            if (code < ST_COUNT)
                CHECK(strcmp(state_lcd[code], lcd) == 0);
            states++;
        } else if (!strcmp(kind, "error")) {
            CHECK(code < ERR_COUNT);
            if (code < ERR_COUNT)
                CHECK(strcmp(error_lcd[code], lcd) == 0);
            errors++;
        } else if (!strcmp(kind, "frame")) {
            CHECK_EQ(name_to_type(name), code);
            types++;
        } else if (!strcmp(kind, "byte")) {
            if (!strcmp(name, "FLAG"))
                CHECK_EQ(code, FRAME_FLAG);
            else if (!strcmp(name, "ESC"))
                CHECK_EQ(code, FRAME_ESC);
            else if (!strcmp(name, "ESC_MASK"))
                CHECK_EQ(code, FRAME_ESC_MASK);
            else if (!strcmp(name, "STOP"))
                CHECK_EQ(code, STOP_BYTE);
            bytes++;
        }
    }
    fclose(fp);
    CHECK_EQ(states, ST_COUNT);
    CHECK_EQ(errors, ERR_COUNT);
    CHECK_EQ(types, 12);
    CHECK_EQ(bytes, 4);
}

static void test_limits_csv_matches_config_and_the_hello_crc(void)
{
    FILE *fp = fopen(limits_path, "r");
    CHECK(fp != NULL);
    if (!fp)
        return;
    char line[512];
    int j = 0;
    fgets(line, sizeof line, fp);
    while (fgets(line, sizeof line, fp) && j < N_JOINTS) {
        char name[16];
        int idx;
        double mn, mx, vmax, centre, usd, minus, maxus;
        int got = sscanf(line, "%15[^,],%d,%lf,%lf,%lf,%lf,%lf,%lf,%lf", name, &idx, &mn, &mx,
                         &vmax, &centre, &usd, &minus, &maxus);
        CHECK_EQ(got, 9);
        CHECK_EQ(idx, j);
        const joint_cfg_t *c = &joint_cfg[j];
        CHECK_EQ(c->min_ddeg, (long)(mn * 10 + (mn < 0 ? -0.5 : 0.5)));
        CHECK_EQ(c->max_ddeg, (long)(mx * 10 + (mx < 0 ? -0.5 : 0.5)));
        CHECK_EQ(c->max_speed_ddeg_s, (long)(vmax * 10 + 0.5));
        CHECK_EQ(c->centre_us, (long)centre);
        CHECK_EQ(c->us_per_100deg, (long)(usd * 100 + 0.5));
        CHECK_EQ(c->min_us, (long)minus);
        CHECK_EQ(c->max_us, (long)maxus);
        /* the whole joint range maps inside the clamp (the clamp is a safety net only) */
        CHECK(motion_ticks((uint8_t)j, (int32_t)c->min_ddeg * 64) >= 2 * c->min_us);
        CHECK(motion_ticks((uint8_t)j, (int32_t)c->max_ddeg * 64) <= 2 * c->max_us);
        j++;
    }
    fclose(fp);
    CHECK_EQ(j, N_JOINTS);
    /* the paper's Table 3 ranges */
    CHECK_EQ(joint_cfg[0].min_ddeg, -1700);
    CHECK_EQ(joint_cfg[1].max_ddeg, 1200);
    CHECK_EQ(joint_cfg[2].min_ddeg, -1100);
    CHECK_EQ(joint_cfg[5].max_ddeg, 3600);
    fp = fopen(vectors_path, "r");
    int seen = 0;
    while (fp && fgets(line, sizeof line, fp))
        if (line[0] == 'L' && line[1] == ' ') {
            CHECK_EQ(motion_limits_crc(), strtol(tok_val(line, "crc"), NULL, 16));
            seen++;
        }
    if (fp)
        fclose(fp);
    CHECK_EQ(seen, 1);
}

/* ---- tests: motion ------------------------------------------------------------------------ */
static void test_pulse_mapping_follows_the_calibration(void)
{
    CHECK_EQ(motion_ticks(0, 0), 3000);                      /* q1 at 0: 1500 us */
    CHECK_EQ(motion_ticks(0, 900 * 64), 2 * 1500 + 2 * 495); /* 90 deg * 5.5 us/deg */
    CHECK_EQ(motion_ticks(6, 0), 2002);                      /* gripper at 0: 1000 us, kept
                                                               1 us inside its min_us */
    CHECK_EQ(motion_ticks(6, 450 * 64), 3000);               /* 45 deg * 11.11 = 500 us */
    CHECK_EQ(motion_ticks(5, -3600 * 64), 1022);             /* q6 at -360: 510 us + 1 */
    CHECK_EQ(motion_ticks(0, 30000 * 64), 2 * 2435 - 2);     /* clamped 1 us inside */
    for (int j = 0; j < N_JOINTS; j++) {
        uint16_t prev = 0;
        for (int32_t a = joint_cfg[j].min_ddeg; a <= joint_cfg[j].max_ddeg; a += 7) {
            uint16_t t = motion_ticks((uint8_t)j, a * 64);
            CHECK(t >= prev);
            prev = t;
        }
    }
}

static void test_interpolation_is_linear_and_exact_at_the_ends(void)
{
    CHECK_EQ(motion_lerp64(100, 900, 0, 1000), 100 * 64);
    CHECK_EQ(motion_lerp64(100, 900, 1000, 1000), 900 * 64);
    CHECK_EQ(motion_lerp64(100, 900, 500, 1000), 500 * 64);
    CHECK_EQ(motion_lerp64(-3600, 3600, 65535, 65535), 3600 * 64);
    CHECK_EQ(motion_lerp64(3600, -3600, 1, 3), (3600 * 64) - (7200 * 64) / 3);
    for (uint16_t t = 0; t <= 777; t += 37) {
        double want = -1700 + (1700.0 + 1700.0) * t / 777.0;
        double got = motion_lerp64(-1700, 1700, t, 777) / 64.0;
        CHECK(got - want < 0.02 && want - got < 0.02);
    }
    CHECK_EQ(motion_round64(-95), -1);
    CHECK_EQ(motion_round64(95), 1);
    CHECK_EQ(motion_round64(-96), -2);
}

static void test_speed_limit_boundary(void)
{
    int16_t a[N_JOINTS] = {0}, b[N_JOINTS] = {0};
    uint8_t j = 0xFF;
    b[0] = 1200; /* 120 deg in 1000 ms: exactly q1's limit */
    CHECK_EQ(motion_check_speed(a, b, 1000, &j), ERR_NONE);
    CHECK_EQ(motion_check_speed(a, b, 999, &j), ERR_OVER_SPEED);
    CHECK_EQ(j, 0);
    b[0] = 0;
    b[5] = -2400; /* q6 240 deg/s */
    CHECK_EQ(motion_check_speed(a, b, 1000, &j), ERR_NONE);
    CHECK_EQ(motion_check_speed(a, b, 900, &j), ERR_OVER_SPEED);
    CHECK_EQ(j, 5);
}

static void test_queue_is_fifo_and_bounded(void)
{
    seg_queue_t q;
    segment_t s, o;
    memset(&s, 0, sizeof s);
    queue_init(&q);
    for (int i = 0; i < QUEUE_DEPTH; i++) {
        s.id = (uint16_t)i;
        CHECK(queue_push(&q, &s));
    }
    CHECK(!queue_push(&q, &s));
    CHECK_EQ(queue_free(&q), 0);
    for (int round = 0; round < 40; round++) {
        CHECK(queue_pop(&q, &o));
        CHECK_EQ(o.id, round);
        s.id = (uint16_t)(round + QUEUE_DEPTH);
        CHECK(queue_push(&q, &s));
    }
    CHECK_EQ(queue_count(&q), QUEUE_DEPTH);
}

/* ---- tests: protocol ---------------------------------------------------------------------- */
static void test_boot_sends_the_hello_vector_and_no_pulses(void)
{
    boot();
    vec_t *v = find_vec("hello_boot");
    CHECK(v != NULL);
    if (v) {
        CHECK_EQ(host_tx_n, v->wn);
        CHECK(memcmp(host_tx, v->wire, v->wn) == 0);
    }
    CHECK_EQ(board.state, ST_DISARMED);
    CHECK_EQ(host_active.on, 0);
    frames(10);
    CHECK_EQ(host_active.on, 0);
}

static void test_watchdog_reset_is_reported(void)
{
    host_reset();
    proto_init(0x08, 0);
    CHECK_EQ(board.last_error, ERR_WATCHDOG_RESET);
    frame_rx_init(&reply_rx);
    reply_pos = 0;
    reply_t r = expect(T_HELLO);
    CHECK_EQ(r.p[5], 0x08);
}

static void test_segment_before_arm_is_refused_not_armed(void)
{
    boot();
    drain_replies();
    int16_t q[N_JOINTS] = {100, 0, 0, 0, 0, 0, 0};
    send_segment(0, 1, 500, q);
    reply_t r = expect(T_REJECT);
    CHECK_EQ(r.p[0], 0);
    CHECK_EQ(r.p[1], ERR_NOT_ARMED);
    CHECK_EQ(le16(r.p + 5), 1);
    frames(50);
    CHECK_EQ(host_active.on, 0);
    CHECK_EQ(board.c.segments_queued, 0);
}

static void test_arm_turns_pulses_on_at_the_given_positions(void)
{
    boot();
    drain_replies();
    int16_t q[N_JOINTS] = {900, -500, 300, 0, 0, 0, 450};
    send_arm(0, q);
    reply_t r = expect(T_ACK);
    CHECK_EQ(r.p[0], 0);
    CHECK_EQ(r.p[1], QUEUE_DEPTH);
    CHECK_EQ(r.p[2], ST_IDLE);
    frames(2);
    CHECK_EQ(host_active.on, 1);
    CHECK_EQ(host_active.ticks[0], 2 * 1500 + 990);    /* 90 deg * 5.5 us * 2 ticks */
    CHECK_EQ(host_active.ticks[1], 2 * 1500 - 800);    /* -50 deg * 8 us */
    CHECK_EQ(host_active.ticks[6], 3000);
    CHECK_EQ(proto_pos(0), 900);
}

static void test_arm_out_of_limit_is_refused_with_the_joint(void)
{
    boot();
    drain_replies();
    int16_t q[N_JOINTS] = {0, 0, 701, 0, 0, 0, 0};
    send_arm(0, q);
    reply_t r = expect(T_REJECT);
    CHECK_EQ(r.p[1], ERR_OUT_OF_LIMIT);
    CHECK_EQ(r.p[2], 2);
    frames(3);
    CHECK_EQ(host_active.on, 0);
    CHECK_EQ(board.state, ST_DISARMED);
}

static void test_segment_moves_linearly_and_ends_exactly_on_target(void)
{
    armed();
    int16_t q[N_JOINTS] = {1000, 500, -300, 200, 100, -1000, 900};
    send_segment(1, 7, 1000, q);
    reply_t r = expect(T_ACK);
    CHECK_EQ(r.p[0], 1);
    CHECK_EQ(r.p[1], QUEUE_DEPTH);           /* from rest it starts at once: out of the queue */
    CHECK_EQ(r.p[2], ST_MOVING);
    for (int k = 1; k <= 49; k++) {
        frames(1);
        send_frame((uint8_t)(1 + k), T_STATUS_REQ, NULL, 0); /* keep-alive */
        drain_replies();
        double frac = (20.0 * k) / 1000.0;
        for (int j = 0; j < N_JOINTS; j++) {
            double want = HOME[j] + (q[j] - HOME[j]) * frac;
            double got = board.pos64[j] / 64.0;
            CHECK(got - want < 0.02 && want - got < 0.02);
        }
    }
    frames(1);
    CHECK_EQ(board.state, ST_IDLE);
    CHECK_EQ(board.c.segments_executed, 1);
    for (int j = 0; j < N_JOINTS; j++)
        CHECK_EQ(proto_pos(j), q[j]);
    frames(1);
    CHECK_EQ(host_active.ticks[6], motion_ticks(6, 900 * 64));
}

static void test_segment_from_rest_starts_when_it_arrives_not_at_the_next_frame(void)
{
    armed();
    frames(3);
    int16_t q[N_JOINTS] = {1000, 0, 0, 0, 0, 0, 450};
    host_ms_since_tick = 7;                  /* 7 ms into a servo frame: the next starts in 13 */
    send_segment(1, 1, 1000, q);
    expect(T_ACK);
    /* the widths for the next frame start are replaced at once, 13 ms into the segment */
    CHECK_EQ(board.elapsed_ms, 13);
    CHECK_EQ(host_published.ticks[0], motion_ticks(0, motion_lerp64(0, 1000, 13, 1000)));
    frames(1);
    CHECK_EQ(host_active.ticks[0], motion_ticks(0, motion_lerp64(0, 1000, 13, 1000)));
    CHECK_EQ(board.elapsed_ms, 33);
    /* a frame start the main loop has not ticked yet: start with that frame */
    armed();
    host_ms_since_tick = 25;
    send_segment(1, 1, 1000, q);
    CHECK_EQ(board.elapsed_ms, 0);
}

static void test_segment_time_carries_over_so_durations_add_up(void)
{
    armed();
    int16_t q[N_JOINTS] = {0, 0, 0, 0, 0, 0, 450};
    uint8_t seq = 1;
    for (int i = 0; i < 10; i++) {       /* 10 x 30 ms = 300 ms = 15 servo frames */
        q[0] = (int16_t)(30 * (i + 1));
        send_segment(seq++, (uint16_t)(100 + i), 30, q);
    }
    for (int i = 0; i < 14; i++) {
        frames(1);
        send_frame(seq++, T_STATUS_REQ, NULL, 0); /* keep-alive */
    }
    drain_replies();
    CHECK_EQ(board.c.segments_executed, 9);  /* 280 ms: nine done, the tenth 10 ms in */
    CHECK_EQ(board.state, ST_MOVING);
    frames(1);
    CHECK_EQ(board.c.segments_executed, 10);
    CHECK_EQ(board.state, ST_IDLE);
    CHECK_EQ(proto_pos(0), 300);
    CHECK_EQ(board.segment_id, 109);
}

static void test_out_of_limit_segment_is_refused_and_nothing_moves(void)
{
    armed();
    vec_t *v = find_vec("segment_out_of_limit");   /* seq 7: get there first */
    for (uint8_t s = 1; s < 7; s++)
        send_frame(s, T_STATUS_REQ, NULL, 0);
    drain_replies();
    uint16_t before[N_JOINTS];
    frames(2);
    memcpy(before, host_active.ticks, sizeof before);
    if (v)
        feed(v->wire, v->wn);
    reply_t r = expect(T_REJECT);
    CHECK_EQ(r.p[0], 7);
    CHECK_EQ(r.p[1], ERR_OUT_OF_LIMIT);
    CHECK_EQ(r.p[2], 1);
    CHECK_EQ(le16(r.p + 5), 9);
    frames(20);
    CHECK(memcmp(before, host_active.ticks, sizeof before) == 0);
    CHECK_EQ(board.state, ST_IDLE);
    CHECK_EQ(board.last_error, ERR_OUT_OF_LIMIT);
    CHECK_EQ(board.expected_seq, 8);
}

static void test_over_speed_segment_is_refused(void)
{
    armed();
    int16_t q[N_JOINTS] = {0, 900, 0, 0, 0, 0, 450}; /* q2 90 deg in 500 ms = 180 deg/s > 90 */
    send_segment(1, 1, 500, q);
    reply_t r = expect(T_REJECT);
    CHECK_EQ(r.p[1], ERR_OVER_SPEED);
    CHECK_EQ(r.p[2], 1);
    send_segment(2, 1, 1000, q);             /* 90 deg/s: allowed, and the same id is fine */
    r = expect(T_ACK);
    CHECK_EQ(r.p[3], 0);
    CHECK_EQ(board.c.segments_queued, 1);
}

static void test_zero_duration_and_bad_length_are_refused(void)
{
    armed();
    int16_t q[N_JOINTS] = {0, 0, 0, 0, 0, 0, 450};
    send_segment(1, 1, 0, q);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_BAD_DURATION);
    uint8_t p[10] = {0};
    send_frame(2, T_SEGMENT, p, 10);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_BAD_LENGTH);
    send_frame(3, 0x55, p, 1);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_UNKNOWN_TYPE);
    send_frame(4, T_HOLD, p, 1);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_BAD_LENGTH);
    CHECK_EQ(board.c.rejected, 4);
    CHECK_EQ(board.expected_seq, 5);
}

static void test_duplicate_seq_is_acked_not_executed_twice(void)
{
    armed();
    int16_t q[N_JOINTS] = {100, 0, 0, 0, 0, 0, 450};
    send_segment(1, 1, 100, q);
    expect(T_ACK);
    send_segment(1, 1, 100, q);              /* a resend after a lost ACK */
    reply_t r = expect(T_ACK);
    CHECK_EQ(r.p[0], 1);
    CHECK_EQ(r.p[3], ACK_DUP_SEQ);
    send_arm(0, HOME);                       /* an old ARM resent: must not re-arm */
    r = expect(T_ACK);
    CHECK_EQ(r.p[3], ACK_DUP_SEQ);
    CHECK_EQ(board.state, ST_MOVING);
    CHECK_EQ(board.c.segments_queued, 1);
    CHECK_EQ(board.c.duplicates, 2);
}

static void test_duplicate_segment_id_under_a_new_seq_is_not_queued(void)
{
    armed();
    int16_t q[N_JOINTS] = {100, 0, 0, 0, 0, 0, 450};
    send_segment(1, 41, 100, q);
    expect(T_ACK);
    send_segment(2, 41, 100, q);
    reply_t r = expect(T_ACK);
    CHECK_EQ(r.p[3], ACK_DUP_SEGMENT);
    send_segment(3, 40, 100, q);             /* older id */
    CHECK_EQ(expect(T_ACK).p[3], ACK_DUP_SEGMENT);
    send_segment(4, 42, 100, q);
    CHECK_EQ(expect(T_ACK).p[3], 0);
    CHECK_EQ(board.c.segments_queued, 2);
    CHECK_EQ(board.c.duplicates, 2);
}

static void test_sequence_gap_naks_the_expected_seq_once_per_40ms(void)
{
    armed();
    int16_t q[N_JOINTS] = {100, 0, 0, 0, 0, 0, 450};
    send_segment(2, 2, 100, q);              /* seq 1 was lost */
    reply_t r = expect(T_NAK);
    CHECK_EQ(r.p[0], 1);
    CHECK_EQ(r.p[1], ERR_SEQ_GAP);
    send_segment(3, 3, 100, q);              /* the rest of the window: no NAK storm */
    send_segment(4, 4, 100, q);
    expect_none();
    frames(2);                               /* 40 ms later a NAK may go again */
    send_segment(5, 5, 100, q);
    CHECK_EQ(expect(T_NAK).p[0], 1);
    send_segment(1, 1, 100, q);              /* go-back-N: resend from 1 */
    CHECK_EQ(expect(T_ACK).p[0], 1);
    send_segment(2, 2, 100, q);
    CHECK_EQ(expect(T_ACK).p[0], 2);
    CHECK_EQ(board.c.segments_queued, 2);
    CHECK_EQ(board.c.naks, 2);
}

static void test_damaged_frame_is_naked_bad_crc_and_counted(void)
{
    armed();
    vec_t *v = find_vec("bad_crc_payload_bit");
    if (v)
        feed(v->wire, v->wn);
    reply_t r = expect(T_NAK);
    CHECK_EQ(r.p[0], 1);
    CHECK_EQ(r.p[1], ERR_BAD_CRC);
    CHECK_EQ(board.c.bad_crc, 1);
    CHECK_EQ(board.c.segments_queued, 0);
    CHECK_EQ(board.last_error, ERR_NONE);      /* a resend repairs it: counted, not recorded */
}

static void test_queue_full_naks_without_consuming_the_seq(void)
{
    armed();
    int16_t q[N_JOINTS] = {0, 0, 0, 0, 0, 0, 450};
    uint8_t seq = 1;
    for (int i = 0; i < QUEUE_DEPTH + 2; i++) {
        q[0] = (int16_t)(10 * (i + 1));
        send_segment(seq++, (uint16_t)(i + 1), 100, q);
    }
    /* the first starts at once (from rest), the next 16 fill the queue, the 18th does not fit */
    reply_t r;
    for (int i = 0; i < QUEUE_DEPTH + 1; i++)
        r = expect(T_ACK);
    CHECK_EQ(r.p[1], 0);
    r = expect(T_NAK);
    CHECK_EQ(r.p[0], QUEUE_DEPTH + 2);
    CHECK_EQ(r.p[1], ERR_QUEUE_FULL);
    CHECK_EQ(board.expected_seq, QUEUE_DEPTH + 2);
    frames(5);                               /* 100 ms: the first ends, the next starts */
    q[0] = (int16_t)(10 * (QUEUE_DEPTH + 2));
    send_segment(QUEUE_DEPTH + 2, QUEUE_DEPTH + 2, 100, q);
    r = expect(T_ACK);
    CHECK_EQ(r.p[0], QUEUE_DEPTH + 2);
    CHECK_EQ(r.p[1], 0);
    CHECK_EQ(board.c.segments_queued, QUEUE_DEPTH + 2);
}

static void test_host_silence_while_moving_means_hold_after_250_to_270ms(void)
{
    /* the last frame 15 ms into a servo frame: 250 ms later is 265 ms, the first tick at 280 */
    armed();
    int16_t q[N_JOINTS] = {1000, 0, 0, 0, 0, 0, 450};
    host_ms_since_tick = 15;
    send_segment(1, 1, 10000, q);
    frames(13);                              /* 260 ms: 245 ms of silence */
    CHECK_EQ(board.state, ST_MOVING);
    frames(1);                               /* 280 ms: 265 ms */
    CHECK_EQ(board.state, ST_HOLD);
    /* 5 ms into a frame: held at 260 ms (255 ms of silence), not at 240 */
    armed();
    host_ms_since_tick = 5;
    send_segment(1, 1, 10000, q);
    drain_replies();
    frames(12);                              /* 240 ms: 235 ms */
    CHECK_EQ(board.state, ST_MOVING);
    frames(1);                               /* 260 ms */
    CHECK_EQ(board.state, ST_HOLD);
    CHECK_EQ(board.last_error, ERR_TIMEOUT_HOLD);
    int32_t held = board.pos64[0];
    frames(20);
    CHECK_EQ(board.pos64[0], held);
    send_frame(2, T_RESUME, NULL, 0);
    CHECK_EQ(expect(T_ACK).p[2], ST_MOVING);
    frames(1);
    CHECK(board.pos64[0] > held);
}

static void test_keepalives_prevent_the_hold(void)
{
    armed();
    int16_t q[N_JOINTS] = {1000, 0, 0, 0, 0, 0, 450};
    send_segment(1, 1, 10000, q);
    uint8_t seq = 2;
    for (int i = 0; i < 40; i++) {          /* 8 s of a 10 s segment */
        frames(10);                          /* 200 ms */
        send_frame(seq++, T_STATUS_REQ, NULL, 0);
    }
    drain_replies();
    CHECK_EQ(board.state, ST_MOVING);
}

static void test_hold_pauses_and_resume_continues_the_same_segment(void)
{
    armed();
    int16_t q[N_JOINTS] = {1000, 0, 0, 0, 0, 0, 450};
    send_segment(1, 1, 1000, q);
    frames(10);                              /* 200 ms: q1 at 20 deg */
    send_frame(2, T_HOLD, NULL, 0);
    drain_replies();
    int16_t at = proto_pos(0);
    CHECK_EQ(at, 200);
    for (int i = 0; i < 5; i++) {
        frames(10);
        send_frame((uint8_t)(3 + i), T_STATUS_REQ, NULL, 0);
    }
    CHECK_EQ(proto_pos(0), at);
    CHECK_EQ(board.state, ST_HOLD);
    send_frame(8, T_RESUME, NULL, 0);
    drain_replies();
    frames(10);
    CHECK_EQ(proto_pos(0), 400);
}

static void test_stop_freezes_the_widths_and_latches_until_arm(void)
{
    armed();
    int16_t q[N_JOINTS] = {1000, 0, 0, 0, 0, 0, 450};
    send_segment(1, 1, 1000, q);
    frames(10);
    drain_replies();
    host_stop_isr();                         /* the byte arrives: the ISR latches */
    frames(3);                               /* the main loop has not seen it yet */
    uint16_t frozen = host_active.ticks[0];
    int16_t frozen_deg = host_active.ddeg[0];
    host_stop_pending = 0;
    proto_stop(ERR_STOP_BYTE);
    CHECK_EQ(board.state, ST_STOPPED);
    CHECK_EQ(board.last_error, ERR_STOP_BYTE);
    CHECK_EQ(proto_pos(0), frozen_deg);
    frames(50);
    CHECK_EQ(host_active.ticks[0], frozen);
    CHECK_EQ(host_active.on, 1);             /* the arm holds where it is */
    send_segment(2, 2, 1000, q);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_STOPPED_LATCHED);
    send_frame(3, T_RESUME, NULL, 0);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_STOPPED_LATCHED);
    vec_t *bad = find_vec("bad_crc_payload_bit");
    if (bad)
        feed(bad->wire, bad->wn);
    CHECK_EQ(expect(T_NAK).p[1], ERR_BAD_CRC);
    proto_rx_overrun(3);
    CHECK_EQ(board.last_error, ERR_STOP_BYTE); /* the LCD keeps saying why it stopped */
    int16_t here[N_JOINTS] = {frozen_deg, 0, 0, 0, 0, 0, 450};
    send_arm(4, here);
    CHECK_EQ(expect(T_ACK).p[2], ST_IDLE);
    CHECK_EQ(host_latched, 0);
    send_segment(5, 2, 1000, q);
    CHECK_EQ(expect(T_ACK).p[2], ST_MOVING);
}

static void test_arm_sent_before_a_pending_stop_cannot_undo_it(void)
{
    armed();
    host_stop_isr();                         /* STOP latched, main loop not there yet */
    send_arm(1, HOME);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_STOPPED_LATCHED);
    CHECK_EQ(host_latched, 1);
    host_stop_pending = 0;
    proto_stop(ERR_STOP_BYTE);
    CHECK_EQ(board.state, ST_STOPPED);
    host_button_held = 1;                    /* STOP button still held: ARM refused */
    send_arm(2, HOME);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_STOPPED_LATCHED);
    host_button_held = 0;
    send_arm(3, HOME);
    /* accepted; no servo frame had loaded the gripper's 45 deg before the STOP froze the
     * pulses, so the ARM ramps it there from the frozen 0 deg */
    CHECK_EQ(expect(T_ACK).p[2], ST_MOVING);
    frames(20);
    CHECK_EQ(board.state, ST_IDLE);
    CHECK_EQ(proto_pos(6), 450);
}

static void test_stop_byte_inside_a_frame_stops_and_the_frame_still_counts(void)
{
    armed();
    vec_t *v = find_vec("stop_inside_frame");   /* a SEGMENT with seq 12 */
    for (uint8_t s = 1; s < 12; s++)
        send_frame(s, T_STATUS_REQ, NULL, 0);
    drain_replies();
    if (v)
        feed(v->wire, v->wn);
    CHECK_EQ(board.state, ST_STOPPED);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_STOPPED_LATCHED);
    CHECK_EQ(board.expected_seq, 13);
}

static void test_arm_button_rearms_at_the_frozen_position_only_if_known(void)
{
    boot();
    proto_arm_button();
    CHECK_EQ(board.last_error, ERR_NO_POSITION);
    CHECK_EQ(board.state, ST_DISARMED);
    send_arm(0, HOME);
    int16_t q[N_JOINTS] = {1000, 0, 0, 0, 0, 0, 450};
    send_segment(1, 1, 1000, q);
    frames(10);
    host_stop_isr();
    host_stop_pending = 0;
    proto_stop(ERR_STOP_BUTTON);
    int16_t at = proto_pos(0);
    uint16_t ticks = host_active.ticks[0];
    proto_arm_button();
    CHECK_EQ(board.state, ST_IDLE);
    CHECK_EQ(proto_pos(0), at);
    frames(2);
    CHECK_EQ(host_active.ticks[0], ticks);
}

static void test_sync_answers_hello_and_resets_the_expected_seq(void)
{
    armed();
    send_frame(77, T_SYNC, NULL, 0);
    reply_t r = expect(T_HELLO);
    CHECK_EQ(r.p[10], 1);                    /* reason: answer to SYNC */
    CHECK_EQ(r.p[11], ST_IDLE);
    CHECK_EQ(le16(r.p + 8), motion_limits_crc());
    CHECK_EQ(board.expected_seq, 78);
    send_frame(78, T_STATUS_REQ, NULL, 0);
    CHECK_EQ(expect(T_ACK).p[0], 78);
}

static void test_sequence_numbers_wrap_at_255(void)
{
    armed();
    send_frame(200, T_SYNC, NULL, 0);
    drain_replies();
    for (int s = 201; s < 256 + 10; s++)
        send_frame((uint8_t)s, T_STATUS_REQ, NULL, 0);
    reply_t r;
    int acks = 0;
    while (next_reply(&r))
        acks += r.type == T_ACK && (r.p[3] & ACK_DUP_SEQ) == 0;
    CHECK_EQ(acks, 65);
    CHECK_EQ(board.expected_seq, 10);
}

static void test_status_reports_state_angles_and_counters(void)
{
    armed();
    int16_t q[N_JOINTS] = {100, 0, 0, 0, 0, 0, 450};
    send_segment(1, 9, 100, q);
    send_segment(1, 9, 100, q);
    drain_replies();
    frames(6);
    reply_t r = status(2);
    CHECK_EQ(r.len, LEN_STATUS);
    CHECK_EQ(r.p[0], ST_IDLE);
    CHECK_EQ(r.p[3], QUEUE_DEPTH);
    CHECK_EQ(r.p[4], STF_PULSES_ON | STF_HAVE_POSITION);
    CHECK_EQ(r.p[5], 3);
    CHECK_EQ((int16_t)le16(r.p + 6), 100);
    CHECK_EQ((int16_t)le16(r.p + 18), 450);
    CHECK_EQ(le16(r.p + 20), 9);
    CHECK_EQ(le16(r.p + 22), 4);             /* ARM, SEGMENT, its duplicate, STATUS_REQ */
    CHECK_EQ(le16(r.p + 28), 1);
    CHECK_EQ(le16(r.p + 30), 1);
    CHECK_EQ(le16(r.p + 32), 1);
    CHECK_EQ(le32(r.p + 38), 120 + SERVO_FRAME_MS); /* 6 frames, and the ms since the last */
}

static void test_sync_with_a_payload_is_refused_bad_length_and_changes_nothing(void)
{
    armed();
    uint8_t junk[5] = {1, 2, 3, 4, 5};
    uint8_t e = board.expected_seq;
    send_frame(77, T_SYNC, junk, sizeof junk);
    reply_t r = expect(T_REJECT);
    CHECK_EQ(r.p[0], 77);
    CHECK_EQ(r.p[1], ERR_BAD_LENGTH);
    expect_none();                           /* no HELLO */
    CHECK_EQ(board.expected_seq, e);
    CHECK_EQ(board.state, ST_IDLE);
}

static void test_pulses_stay_strictly_inside_min_us_and_max_us(void)
{
    for (uint8_t j = 0; j < N_JOINTS; j++)
        for (int32_t a = -8000; a <= 8000; a += 7) {   /* beyond every joint range */
            uint16_t t = motion_ticks(j, a * 64);
            CHECK(t > 2 * joint_cfg[j].min_us);
            CHECK(t < 2 * joint_cfg[j].max_us);
        }
}

/* max |change| of a published angle over one servo frame, deci-degrees */
static uint8_t ramp_seq;

static void check_ramp_speed(const int16_t from[N_JOINTS], unsigned frames_max, int *done)
{
    int16_t prev[N_JOINTS];
    memcpy(prev, from, sizeof prev);
    *done = 0;
    for (unsigned f = 0; f < frames_max && !*done; f++) {
        send_frame(ramp_seq++, T_STATUS_REQ, NULL, 0);   /* keep-alive */
        drain_replies();
        frames(1);
        for (int j = 0; j < N_JOINTS; j++) {
            int d = host_published.ddeg[j] - prev[j];
            /* the speed limit over 20 ms, plus one deci-degree of rounding */
            CHECK(abs(d) <= joint_cfg[j].max_speed_ddeg_s * SERVO_FRAME_MS / 1000 + 1);
            prev[j] = host_published.ddeg[j];
        }
        *done = board.state == ST_IDLE;
    }
}

static void test_arm_from_a_known_pose_ramps_within_every_speed_limit(void)
{
    armed();
    frames(1);
    int16_t a[N_JOINTS] = {1600, 1100, -1000, 1700, -1100, 3500, 900};
    int16_t b[N_JOINTS] = {-1600, -600, 600, -1700, 1100, -3500, 0};
    uint16_t ms = motion_ramp_ms(HOME, a);   /* q6: 3500 ddeg at 2400 ddeg/s */
    CHECK_EQ(ms, 1459);
    send_arm(1, a);                          /* IDLE at HOME: ramps, the pose is known */
    CHECK_EQ(expect(T_ACK).p[2], ST_MOVING);
    ramp_seq = 2;
    int done;
    check_ramp_speed(HOME, 200, &done);
    CHECK(done);
    for (int j = 0; j < N_JOINTS; j++)
        CHECK_EQ(proto_pos((uint8_t)j), a[j]);
    send_arm(ramp_seq++, b);                 /* and back, across every joint's range */
    CHECK_EQ(expect(T_ACK).p[2], ST_MOVING);
    send_arm(ramp_seq++, a);                 /* ARM while ramping: refused */
    CHECK_EQ(expect(T_REJECT).p[1], ERR_BAD_STATE);
    check_ramp_speed(a, 400, &done);
    CHECK(done);
    CHECK_EQ(proto_pos(0), -1600);
    CHECK_EQ(board.c.segments_executed, 0);  /* a ramp is not a host segment */
    /* segments queue behind the ramp and start from its end */
    send_arm(ramp_seq++, a);
    expect(T_ACK);
    int16_t c[N_JOINTS] = {1500, 1100, -1000, 1700, -1100, 3500, 900};
    send_segment(ramp_seq++, 1, 100, c);
    CHECK_EQ(expect(T_ACK).p[2], ST_MOVING);
    check_ramp_speed(b, 400, &done);
    CHECK(done);
    CHECK_EQ(proto_pos(0), 1500);
    CHECK_EQ(board.c.segments_executed, 1);
}

static void test_arm_after_boot_or_disarm_starts_the_pulses_at_the_pose(void)
{
    boot();
    drain_replies();
    int16_t a[N_JOINTS] = {900, 0, 0, 0, 0, 0, 450};
    send_arm(0, a);                          /* the pose is not known: no ramp from anywhere */
    CHECK_EQ(expect(T_ACK).p[2], ST_IDLE);
    CHECK_EQ(proto_pos(0), 900);
    send_frame(1, T_DISARM, NULL, 0);
    expect(T_ACK);
    send_arm(2, HOME);
    CHECK_EQ(expect(T_ACK).p[2], ST_IDLE);
    CHECK_EQ(proto_pos(0), 0);
}

static void test_disarm_stops_pulses_and_is_refused_while_moving(void)
{
    armed();
    int16_t q[N_JOINTS] = {500, 0, 0, 0, 0, 0, 450};
    send_segment(1, 1, 1000, q);
    send_frame(2, T_DISARM, NULL, 0);
    expect(T_ACK);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_BAD_STATE);
    send_frame(3, T_HOLD, NULL, 0);
    send_frame(4, T_DISARM, NULL, 0);
    drain_replies();
    frames(2);
    CHECK_EQ(board.state, ST_DISARMED);
    CHECK_EQ(host_active.on, 0);
    send_segment(5, 2, 1000, q);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_NOT_ARMED);
}

static void test_disarm_while_stopped_turns_the_pulses_off_and_stays_latched(void)
{
    armed();
    frames(2);
    host_stop_isr();
    host_stop_pending = 0;
    proto_stop(ERR_STOP_BYTE);
    frames(2);
    CHECK_EQ(host_active.on, 1);             /* STOP holds the arm where it is */
    send_frame(1, T_DISARM, NULL, 0);
    expect(T_ACK);
    frames(2);
    CHECK_EQ(host_active.on, 0);             /* DISARM lets it go, even while latched */
    CHECK_EQ(board.state, ST_STOPPED);
    send_segment(2, 1, 1000, HOME);
    CHECK_EQ(expect(T_REJECT).p[1], ERR_STOPPED_LATCHED);
    send_arm(3, HOME);
    CHECK_EQ(expect(T_ACK).p[2], ST_IDLE);
    frames(2);
    CHECK_EQ(host_active.on, 1);
}

static void test_lcd_text_layout(void)
{
    char t[32];
    display_format(t, ST_MOVING, 123, ERR_OUT_OF_LIMIT);
    CHECK(memcmp(t, "MOVING       123", 16) == 0);
    CHECK(memcmp(t + 16, "E07 OUT_OF_LIMIT", 16) == 0);
    display_format(t, ST_DISARMED, 65535, ERR_NONE);
    CHECK(memcmp(t, "DISARMED   65535", 16) == 0);
    CHECK(memcmp(t + 16, "E00 OK          ", 16) == 0);
    display_format(t, ST_STOPPED, 0, ERR_STOP_BUTTON);
    CHECK(memcmp(t, "STOPPED        0", 16) == 0);
    CHECK(memcmp(t + 16, "E15 STOP_BUTTON ", 16) == 0);
}

/* ---- main ---------------------------------------------------------------------------------- */
static int write_corpus(const char *dir)
{
    char path[512];
    for (int i = 0; i < n_vecs; i++) {
        snprintf(path, sizeof path, "%s/%s", dir, vecs[i].name);
        FILE *fp = fopen(path, "wb");
        if (!fp) {
            perror(path);
            return 2;
        }
        fwrite(vecs[i].wire, 1, vecs[i].wn, fp);
        fclose(fp);
    }
    printf("wrote %d seeds to %s\n", n_vecs, dir);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc == 4 && !strcmp(argv[1], "--corpus")) {
        vectors_path = argv[3];
        n_vecs = read_vectors(vecs, 64);
        return write_corpus(argv[2]);
    }
    if (argc != 4) {
        fprintf(stderr, "usage: %s VECTORS CODES_CSV LIMITS_CSV\n", argv[0]);
        return 2;
    }
    vectors_path = argv[1];
    codes_path = argv[2];
    limits_path = argv[3];
    n_vecs = read_vectors(vecs, 64);

    RUN(test_crc_check_value_is_0x31C3);
    RUN(test_escaped_set_keeps_single_bit_errors_from_making_stop);
    RUN(test_vectors_parse_to_their_frames_and_counts);
    RUN(test_encoder_reproduces_single_frame_vectors_byte_for_byte);
    RUN(test_vector_fields_decode_like_the_firmware);
    RUN(test_parser_survives_back_to_back_damage_and_recovers);
    RUN(test_largest_payload_round_trips);
    RUN(test_codes_csv_matches_the_c_enums_and_lcd_texts);
    RUN(test_limits_csv_matches_config_and_the_hello_crc);
    RUN(test_pulse_mapping_follows_the_calibration);
    RUN(test_interpolation_is_linear_and_exact_at_the_ends);
    RUN(test_speed_limit_boundary);
    RUN(test_queue_is_fifo_and_bounded);
    RUN(test_boot_sends_the_hello_vector_and_no_pulses);
    RUN(test_watchdog_reset_is_reported);
    RUN(test_segment_before_arm_is_refused_not_armed);
    RUN(test_arm_turns_pulses_on_at_the_given_positions);
    RUN(test_arm_out_of_limit_is_refused_with_the_joint);
    RUN(test_segment_moves_linearly_and_ends_exactly_on_target);
    RUN(test_segment_from_rest_starts_when_it_arrives_not_at_the_next_frame);
    RUN(test_segment_time_carries_over_so_durations_add_up);
    RUN(test_out_of_limit_segment_is_refused_and_nothing_moves);
    RUN(test_over_speed_segment_is_refused);
    RUN(test_zero_duration_and_bad_length_are_refused);
    RUN(test_duplicate_seq_is_acked_not_executed_twice);
    RUN(test_duplicate_segment_id_under_a_new_seq_is_not_queued);
    RUN(test_sequence_gap_naks_the_expected_seq_once_per_40ms);
    RUN(test_damaged_frame_is_naked_bad_crc_and_counted);
    RUN(test_queue_full_naks_without_consuming_the_seq);
    RUN(test_host_silence_while_moving_means_hold_after_250_to_270ms);
    RUN(test_keepalives_prevent_the_hold);
    RUN(test_hold_pauses_and_resume_continues_the_same_segment);
    RUN(test_stop_freezes_the_widths_and_latches_until_arm);
    RUN(test_arm_sent_before_a_pending_stop_cannot_undo_it);
    RUN(test_stop_byte_inside_a_frame_stops_and_the_frame_still_counts);
    RUN(test_arm_button_rearms_at_the_frozen_position_only_if_known);
    RUN(test_sync_answers_hello_and_resets_the_expected_seq);
    RUN(test_sequence_numbers_wrap_at_255);
    RUN(test_status_reports_state_angles_and_counters);
    RUN(test_disarm_stops_pulses_and_is_refused_while_moving);
    RUN(test_disarm_while_stopped_turns_the_pulses_off_and_stays_latched);
    RUN(test_lcd_text_layout);
    RUN(test_sync_with_a_payload_is_refused_bad_length_and_changes_nothing);
    RUN(test_pulses_stay_strictly_inside_min_us_and_max_us);
    RUN(test_arm_from_a_known_pose_ramps_within_every_speed_limit);
    RUN(test_arm_after_boot_or_disarm_starts_the_pulses_at_the_pose);

    printf("%d tests, %d passed, %d failed; %d checks, %d failed\n", n_tests, n_passed,
           n_tests - n_passed, n_checks, n_fail);
    return n_fail ? 1 : 0;
}
