/* sim_stack.c - run the real firmware image in simavr (libsimavr) with a fixed workload and
 * measure what only the running image can tell: the stack high-water mark, and a few pulse and
 * protocol facts as a smoke test of the image itself (the full HIL suite is tests/hil/).
 *
 *   sim_stack build/esaco.elf
 *
 * RAM is painted with 0xC5 before the chip starts; the C runtime only writes .data and .bss, so
 * the lowest unpainted byte above them after the workload is the deepest the stack went.
 * Workload: boot, ARM, 60 segments of 40 ms with STATUS keep-alives, a burst of junk, a STOP byte,
 * re-ARM. Checks: HELLO at boot, no pulse before ARM, q1 at 1500 us and the gripper at 1500 us
 * (45 deg) after ARM at home, all 60 segments executed, STOPPED after the STOP byte, IDLE after
 * re-ARM, every frame from the board has a good CRC. Prints the figures; exit 1 on a failed check.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_irq.h>
#include <avr_ioport.h>
#include <avr_uart.h>

#include "codes.h"
#include "frame.h"

#define F_CPU_HZ 16000000ULL
#define MS(x) ((uint64_t)(x) * (F_CPU_HZ / 1000))
#define PAINT 0xC5

static avr_t *avr;
static avr_irq_t *uart_in;
static int failures;

#define CHECK(c, ...)                                                                          \
    do {                                                                                       \
        if (!(c)) {                                                                            \
            failures++;                                                                        \
            fprintf(stderr, "sim_stack: check failed: " __VA_ARGS__);                          \
            fprintf(stderr, "\n");                                                             \
        }                                                                                      \
    } while (0)

/* ---- frames from the board ---- */
static frame_rx_t rx;
static int hellos, acks, rejects, naks, statuses, bad_frames;
static uint8_t last_status[LEN_STATUS];

static void uart_out_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    uint8_t r = frame_rx_byte(&rx, (uint8_t)value);
    if (r == FRAME_BAD)
        bad_frames++;
    if (r != FRAME_GOOD)
        return;
    switch (rx.buf[2]) {
    case T_HELLO: hellos++; break;
    case T_ACK: acks++; break;
    case T_REJECT: rejects++; break;
    case T_NAK: naks++; break;
    case T_STATUS:
        statuses++;
        memcpy(last_status, rx.buf + 3, LEN_STATUS);
        break;
    }
}

/* ---- pulses on q1 (PD4) and the gripper (PB2) ---- */
typedef struct {
    uint64_t rise;
    double last_us;
    unsigned count;
} pin_t;
static pin_t q1, grip;

static void pin_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    pin_t *p = param;
    if (value)
        p->rise = avr->cycle;
    else if (p->rise) {
        p->last_us = (double)(avr->cycle - p->rise) * 1e6 / (double)F_CPU_HZ;
        p->count++;
    }
}

/* ---- frames to the board ---- */
static uint8_t wire[128];
static size_t wire_n;
static void wire_put(uint8_t b) { wire[wire_n++] = b; }

static void run_until(uint64_t cycle)
{
    while (avr->cycle < cycle) {
        int st = avr_run(avr);
        if (st == cpu_Done || st == cpu_Crashed) {
            fprintf(stderr, "sim_stack: the chip stopped (state %d)\n", st);
            exit(1);
        }
    }
}

static void send_bytes(const uint8_t *b, size_t n)
{
    /* simavr's UART input FIFO holds 64 bytes: feed at most 32 at a time, at wire speed */
    for (size_t i = 0; i < n; i++) {
        avr_raise_irq(uart_in, b[i]);
        if (i % 32 == 31)
            run_until(avr->cycle + MS(2));
    }
    run_until(avr->cycle + MS(3));
}

static void send_frame(uint8_t seq, uint8_t type, const uint8_t *p, uint8_t len)
{
    wire_n = 0;
    frame_encode(seq, type, p, len, wire_put);
    send_bytes(wire, wire_n);
}

static void put_q(uint8_t *w, const int16_t q[7])
{
    for (int j = 0; j < 7; j++) {
        w[2 * j] = (uint8_t)q[j];
        w[2 * j + 1] = (uint8_t)((uint16_t)q[j] >> 8);
    }
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s FIRMWARE.elf\n", argv[0]);
        return 2;
    }
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(argv[1], &fw)) {
        fprintf(stderr, "sim_stack: cannot read %s\n", argv[1]);
        return 2;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr)
        return 2;
    avr_init(avr);
    avr->log = 0;
    avr_load_firmware(avr, &fw);
    avr->frequency = (uint32_t)F_CPU_HZ;
    for (unsigned a = 0x100; a <= avr->ramend; a++)
        avr->data[a] = PAINT;

    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~AVR_UART_FLAG_STDIO;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 4), pin_hook, &q1);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 2), pin_hook, &grip);
    frame_rx_init(&rx);

    /* boot */
    run_until(MS(200));
    CHECK(hellos == 1, "%d HELLO at boot, expected 1", hellos);
    CHECK(q1.count == 0 && grip.count == 0, "pulses before ARM");

    /* ARM at home, gripper 45 deg */
    int16_t q[7] = {0, 0, 0, 0, 0, 0, 450};
    uint8_t p[LEN_SEGMENT];
    uint8_t seq = 0;
    put_q(p, q);
    send_frame(seq++, T_ARM, p, LEN_ARM);
    run_until(avr->cycle + MS(100));
    CHECK(q1.count >= 3, "no q1 pulses after ARM");
    CHECK(q1.last_us > 1499.0 && q1.last_us < 1501.0, "q1 pulse %.2f us at 0 deg", q1.last_us);
    CHECK(grip.last_us > 1499.0 && grip.last_us < 1501.0, "gripper pulse %.2f us at 45 deg",
          grip.last_us);

    /* 60 segments of 40 ms: q1 up 2 deg each (50 deg/s), q6 down 4 deg each (100 deg/s) */
    for (int i = 1; i <= 60; i++) {
        q[0] = (int16_t)(20 * i);
        q[5] = (int16_t)(-40 * i);
        p[0] = (uint8_t)i;
        p[1] = 0;
        p[2] = 40;
        p[3] = 0;
        put_q(p + 4, q);
        send_frame(seq++, T_SEGMENT, p, LEN_SEGMENT);
        if (i % 4 == 0)
            send_frame(seq++, T_STATUS_REQ, NULL, 0);
        run_until(avr->cycle + MS(36));          /* no faster than they run: no credit needed */
    }
    for (int k = 0; k < 5; k++) {                 /* keep-alives until the queue has run out */
        send_frame(seq++, T_STATUS_REQ, NULL, 0);
        run_until(avr->cycle + MS(150));
    }
    send_frame(seq++, T_STATUS_REQ, NULL, 0);
    run_until(avr->cycle + MS(20));
    unsigned executed = (unsigned)(last_status[32] | (last_status[33] << 8));
    CHECK(executed == 60, "%u segments executed, expected 60", executed);
    CHECK(last_status[0] == ST_IDLE, "state %u after the run, expected IDLE", last_status[0]);
    double expect_q1 = 1500.0 + 120.0 * 5.5;
    CHECK(q1.last_us > expect_q1 - 1.0 && q1.last_us < expect_q1 + 1.0,
          "q1 pulse %.2f us at 120 deg, expected %.1f", q1.last_us, expect_q1);

    /* junk, then STOP */
    uint8_t junk[200];
    for (int i = 0; i < 200; i++)
        junk[i] = (uint8_t)(0x41 + (i * 7) % 50);
    send_bytes(junk, sizeof junk);
    uint8_t stop = STOP_BYTE;
    send_bytes(&stop, 1);
    run_until(avr->cycle + MS(60));
    send_frame(seq++, T_STATUS_REQ, NULL, 0);
    run_until(avr->cycle + MS(20));
    CHECK(last_status[0] == ST_STOPPED, "state %u after STOP, expected STOPPED", last_status[0]);
    CHECK(last_status[1] == ERR_STOP_BYTE, "last error %u after STOP", last_status[1]);

    /* re-ARM where it stands */
    q[6] = 450;
    put_q(p, q);
    send_frame(seq++, T_ARM, p, LEN_ARM);
    send_frame(seq++, T_STATUS_REQ, NULL, 0);
    run_until(avr->cycle + MS(40));
    CHECK(last_status[0] == ST_IDLE, "state %u after re-ARM, expected IDLE", last_status[0]);
    CHECK(bad_frames == 0, "%d damaged frames from the board", bad_frames);

    /* the stack high-water mark: the lowest byte that is no longer paint, above .bss/.noinit */
    unsigned lowest = avr->ramend + 1;
    for (unsigned a = avr->ramend; a >= 0x100; a--)
        if (avr->data[a] != PAINT)
            lowest = a;
        else if (lowest - a > 16) /* 16 painted bytes in a row: below the stack */
            break;
    unsigned stack = avr->ramend + 1 - lowest;
    printf("sim_stack: %.2f s simulated; HELLO %d, ACK %d, REJECT %d, NAK %d, STATUS %d\n",
           (double)avr->cycle / (double)F_CPU_HZ, hellos, acks, rejects, naks, statuses);
    printf("sim_stack: q1 %.2f us, gripper %.2f us; segments executed %u\n", q1.last_us,
           grip.last_us, executed);
    printf("sim_stack: stack high-water %u bytes (lowest stack byte 0x%03X, RAMEND 0x%03X)\n",
           stack, lowest, avr->ramend);
    return failures ? 1 : 0;
}
