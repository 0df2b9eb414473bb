/*
 * uno_sim: the simulated Arduino Uno of the ESACO HIL rig.
 *
 * Runs a firmware ELF as an ATmega328P at 16 MHz in simavr, paced to real time, and
 *  - bridges UART0 to a pty of its own (no /tmp/simavr-uart0 link: simavr's uart_pty part makes
 *    that fixed link, which collides when two launchers run at once, so this file bridges the UART
 *    itself) and reports the pty's path;
 *  - emulates the Uno's DTR auto-reset: the chip is reset when a program opens the pty;
 *  - records servo pin edges, bytes fed to the chip and bytes sent by it, with cycle timestamps,
 *    to an event file the host side reads;
 *  - presses and releases the STOP and ARM buttons (simavr's button part) and reads the 16x2
 *    HD44780 LCD (simavr's hd44780 part) on command.
 *
 * Control channel: one command per line on stdin, replies on stdout (simavr's own chatter is sent
 * to stderr). Commands: reset | press NAME | release NAME | lcd | cycle |
 * inject CYCLE HEXBYTES (bytes into the UART from that exact cycle on) | quit.
 * Replies: "OK <cycle> ..." or "ERR <message>". At start: "PTY <path>", then "READY <cycle>".
 *
 * Single-threaded: the simulation, the pty and the control channel share one loop, so no part of
 * the AVR state is touched from two threads.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"
#include "sim_time.h"
#include "sim_cycle_timers.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "button.h"
#include "hd44780.h"

#define F_CPU_HZ 16000000u
#define MAX_SERVOS 8
#define MAX_BUTTONS 4
#define SLICE_CYCLES 4000u               /* 250 us of simulated time between host polls */
#define MAX_LAG_US 2000                  /* behind by more than this: slip, do not burst. A real
                                          * board never runs fast to catch up; so the emulated
                                          * clock never gains more than 2 ms on the wall clock
                                          * after the launcher was kept off the CPU (a busy host) */
#define RXQ_SIZE 65536
#define WALL_MARK_CYCLES 160000u          /* a W line every 10 ms of emulated time */

/* ATmega328P data-space addresses */
#define PIN_ADDR(port) (0x23 + 3 * ((port) - 'B'))
#define MCUSR_ADDR 0x54
#define PORF 0x01
#define EXTRF 0x02

typedef struct { char port; int bit; } pin_t;

static avr_t *avr;
static FILE *ctl;         /* control replies (the original stdout) */
static FILE *events;      /* event log */
static int pty_master = -1;
static char pty_name[128];
static int slave_open = 0;
static int reset_on_open = 1;

/* bytes from the host waiting to enter the chip, fed one per byte time */
static uint8_t rxq[RXQ_SIZE];
static size_t rxq_head, rxq_tail;
static int feeding = 0;
static avr_cycle_count_t byte_cycles;   /* one 8N1 byte at the configured baud */
static int uart_full = 0;
static avr_irq_t *uart_in;

static uint8_t txbuf[RXQ_SIZE];
static size_t txlen;

static pin_t servo_pins[MAX_SERVOS];
static int n_servos;
static uint32_t servo_level[MAX_SERVOS];

typedef struct { char name[16]; pin_t pin; int active_low; button_t part; int pressed; } btn_t;
static btn_t buttons[MAX_BUTTONS];
static int n_buttons;

static void die(const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	fprintf(stderr, "uno_sim: ");
	vfprintf(stderr, fmt, ap);
	fprintf(stderr, "\n");
	va_end(ap);
	if (ctl) {
		fprintf(ctl, "ERR fatal\n");
		fflush(ctl);
	}
	exit(2);
}

static int parse_pin(const char *s, pin_t *p)
{
	if (strlen(s) != 2 || s[0] < 'B' || s[0] > 'D' || s[1] < '0' || s[1] > '7')
		return -1;
	p->port = s[0];
	p->bit = s[1] - '0';
	return 0;
}

static avr_irq_t *pin_irq(pin_t p)
{
	return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(p.port), p.bit);
}

/* ---- event log ---- */

static void servo_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
	int ch = (int)(intptr_t)param;
	value = value ? 1 : 0;
	if (value == servo_level[ch])
		return;
	servo_level[ch] = value;
	fprintf(events, "P %llu %d %u\n", (unsigned long long)avr->cycle, ch, value);
}

static void uart_out_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
	fprintf(events, "T %llu %u\n", (unsigned long long)avr->cycle, value & 0xff);
	if (slave_open && txlen < sizeof txbuf)
		txbuf[txlen++] = (uint8_t)value;
}

static void uart_xoff_hook(struct avr_irq_t *irq, uint32_t value, void *param) { uart_full = 1; }
static void uart_xon_hook(struct avr_irq_t *irq, uint32_t value, void *param) { uart_full = 0; }

/* ---- UART feed: one byte per byte time, as on the wire ---- */

static avr_cycle_count_t feed_byte(struct avr_t *a, avr_cycle_count_t when, void *param)
{
	if (rxq_head == rxq_tail) {
		feeding = 0;
		return 0;
	}
	if (!uart_full) {
		uint8_t b = rxq[rxq_tail];
		rxq_tail = (rxq_tail + 1) % RXQ_SIZE;
		fprintf(events, "R %llu %u\n", (unsigned long long)a->cycle, b);
		avr_raise_irq(uart_in, b);
	}
	return when + byte_cycles;
}

static void start_feeding(void)
{
	if (!feeding && rxq_head != rxq_tail) {
		feeding = 1;
		avr_cycle_timer_register(avr, byte_cycles, feed_byte, NULL);
	}
}

/* ---- bytes injected at a chosen cycle (for latency measurements) ---- */

static uint8_t inj_buf[64];
static int inj_len, inj_pos;

static avr_cycle_count_t inject_byte(struct avr_t *a, avr_cycle_count_t when, void *param)
{
	if (inj_pos >= inj_len)
		return 0;
	uint8_t b = inj_buf[inj_pos++];
	fprintf(events, "R %llu %u\n", (unsigned long long)a->cycle, b);
	avr_raise_irq(uart_in, b);
	return inj_pos < inj_len ? when + byte_cycles : 0;
}

static void inject_command(const char *when, const char *hex)
{
	char *end = NULL;
	unsigned long long at = when ? strtoull(when, &end, 10) : 0;
	size_t n = hex ? strlen(hex) : 0;
	if (!when || *end || !n || n % 2 || n / 2 > sizeof inj_buf) {
		fprintf(ctl, "ERR usage: inject CYCLE HEXBYTES (1..64 bytes)\n");
		return;
	}
	if (at <= avr->cycle) {
		fprintf(ctl, "ERR cycle %llu is already past (now %llu)\n", at,
			(unsigned long long)avr->cycle);
		return;
	}
	if (inj_pos < inj_len) {
		fprintf(ctl, "ERR an injection is already pending\n");
		return;
	}
	for (size_t i = 0; i < n / 2; i++) {
		unsigned v;
		if (sscanf(hex + 2 * i, "%2x", &v) != 1) {
			fprintf(ctl, "ERR bad hex %s\n", hex);
			return;
		}
		inj_buf[i] = (uint8_t)v;
	}
	inj_len = (int)(n / 2);
	inj_pos = 0;
	avr_cycle_timer_register(avr, at - avr->cycle, inject_byte, NULL);
	fprintf(ctl, "OK %llu\n", (unsigned long long)avr->cycle);
}

/* ---- buttons, reset ---- */

static int button_level(const btn_t *b) { return b->pressed ^ b->active_low; }

static void set_button_level(btn_t *b)
{
	int level = button_level(b);   /* electrical level on the pin */
	/* Declare the button pins of this port as externally driven: otherwise simavr 1.6 puts the
	 * pull-up level back on an input pin whenever the firmware writes its PORT register (the
	 * servo interrupt writes PORTD all the time), and a polled button never reads pressed. */
	avr_ioport_external_t ext = {.name = b->pin.port, .mask = 0, .value = 0};
	for (int i = 0; i < n_buttons; i++) {
		if (buttons[i].pin.port != b->pin.port)
			continue;
		ext.mask |= 1u << buttons[i].pin.bit;
		if (button_level(&buttons[i]))
			ext.value |= 1u << buttons[i].pin.bit;
	}
	avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(b->pin.port), &ext);
	avr_raise_irq(b->part.irq + IRQ_BUTTON_OUT, level);
	uint8_t *pin = &avr->data[PIN_ADDR(b->pin.port)];
	if (level)
		*pin |= (1 << b->pin.bit);
	else
		*pin &= ~(1 << b->pin.bit);
}

static hd44780_t lcd;
static int have_lcd;

static void chip_reset(uint8_t cause)
{
	avr_reset(avr);   /* also clears every cycle timer, ours included */
	avr->data[MCUSR_ADDR] = cause;
	feeding = 0;
	uart_full = 0;
	inj_len = inj_pos = 0;
	for (int i = 0; i < n_buttons; i++)
		set_button_level(&buttons[i]);
	fprintf(events, "X %llu %u\n", (unsigned long long)avr->cycle, cause);
	start_feeding();
}

/* simavr 1.6's hd44780 part clears the display on command 0x01 but leaves the address counter
 * where it was (a real HD44780 sets it to 0). Mend that when E falls after a whole command byte. */
static void lcd_e_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
	if (value)
		return;
	int rs = lcd.pinstate & (1 << IRQ_HD44780_RS);
	int mid_byte = lcd.flags & (1 << HD44780_FLAG_LOWNIBBLE);
	if (!rs && !mid_byte && lcd.datapins == 0x01)
		lcd.cursor = 0;
}

static void no_sleep(avr_t *a, avr_cycle_count_t how_long) { (void)a; (void)how_long; }

/* ---- wall clock pacing ---- */

static uint64_t now_us(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (uint64_t)ts.tv_sec * 1000000u + ts.tv_nsec / 1000;
}

/* ---- control channel ---- */

static btn_t *find_button(const char *name)
{
	for (int i = 0; i < n_buttons; i++)
		if (!strcmp(buttons[i].name, name))
			return &buttons[i];
	return NULL;
}

static void lcd_reply(void)
{
	if (!have_lcd) {
		fprintf(ctl, "ERR no lcd configured\n");
		return;
	}
	static const uint8_t offset[] = {0x00, 0x40};
	fprintf(ctl, "OK %llu", (unsigned long long)avr->cycle);
	for (int row = 0; row < 2; row++) {
		fputc(' ', ctl);
		for (int i = 0; i < 16; i++) {
			uint8_t c = lcd.vram[offset[row] + i];
			fprintf(ctl, "%02x", c);
		}
	}
	fputc('\n', ctl);
}

static int handle_command(char *line)
{
	char *cmd = strtok(line, " \t\r\n");
	char *arg = strtok(NULL, " \t\r\n");
	if (!cmd)
		return 0;
	if (!strcmp(cmd, "quit")) {
		fprintf(ctl, "OK %llu\n", (unsigned long long)avr->cycle);
		return 1;
	} else if (!strcmp(cmd, "reset")) {
		chip_reset(EXTRF);
		fprintf(ctl, "OK %llu\n", (unsigned long long)avr->cycle);
	} else if (!strcmp(cmd, "press") || !strcmp(cmd, "release")) {
		btn_t *b = arg ? find_button(arg) : NULL;
		if (!b) {
			fprintf(ctl, "ERR no button named %s\n", arg ? arg : "(none)");
		} else {
			b->pressed = cmd[0] == 'p';
			set_button_level(b);
			fprintf(events, "B %llu %s %d\n", (unsigned long long)avr->cycle, b->name, b->pressed);
			fprintf(ctl, "OK %llu\n", (unsigned long long)avr->cycle);
		}
	} else if (!strcmp(cmd, "lcd")) {
		lcd_reply();
	} else if (!strcmp(cmd, "inject")) {
		inject_command(arg, strtok(NULL, " \t\r\n"));
	} else if (!strcmp(cmd, "cycle")) {
		fprintf(ctl, "OK %llu\n", (unsigned long long)avr->cycle);
	} else {
		fprintf(ctl, "ERR unknown command %s\n", cmd);
	}
	fflush(ctl);
	fflush(events);
	return 0;
}

static char ctl_line[256];
static size_t ctl_len;

/* read what stdin has; returns 1 on quit or EOF */
static int poll_control(void)
{
	char buf[256];
	ssize_t n = read(0, buf, sizeof buf);
	if (n == 0)
		return 1;
	if (n < 0)
		return errno == EAGAIN || errno == EINTR ? 0 : 1;
	for (ssize_t i = 0; i < n; i++) {
		if (buf[i] == '\n') {
			ctl_line[ctl_len] = 0;
			ctl_len = 0;
			if (handle_command(ctl_line))
				return 1;
		} else if (ctl_len < sizeof ctl_line - 1) {
			ctl_line[ctl_len++] = buf[i];
		}
	}
	return 0;
}

/* A program opened the pty: the Uno's DTR auto-reset. */
static void port_opened(void)
{
	slave_open = 1;
	rxq_head = rxq_tail = 0;
	txlen = 0;
	fprintf(events, "O %llu 1\n", (unsigned long long)avr->cycle);
	if (reset_on_open)
		chip_reset(EXTRF);
}

/*
 * Opens are seen two ways, because a close and a quick reopen can fall between two polls:
 *  - POLLHUP on the master goes away (nobody had the pty open, now somebody has);
 *  - the master runs in packet mode (TIOCPKT), and pyserial flushes the port's input on every
 *    open: a flush that no HUP->open transition explains is a reopen we did not see.
 */
static int expect_open_flush;
/*
 * Until that flush comes, what the chip sends is held back: pyserial flushes the port's input
 * just after open(), so bytes written before it (the boot banner of a chip reset by the open) are
 * thrown away on a host slow between its open() and its flush. A real board's bootloader waits
 * long enough; here the wait ends at the flush, or after OPEN_FLUSH_WAIT_US for an opener that
 * never flushes.
 */
#define OPEN_FLUSH_WAIT_US 200000u
static uint64_t opened_at_us;

static void poll_pty(short revents)
{
	int open_now = !(revents & POLLHUP);
	if (open_now && !slave_open) {
		expect_open_flush = 1;
		opened_at_us = now_us();
		port_opened();
	} else if (!open_now && slave_open) {
		slave_open = 0;
		txlen = 0;
		fprintf(events, "O %llu 0\n", (unsigned long long)avr->cycle);
	}
	if (slave_open && (revents & POLLIN)) {
		size_t room = (rxq_tail + RXQ_SIZE - rxq_head - 1) % RXQ_SIZE;
		uint8_t buf[4097];
		if (room > sizeof buf - 1)
			room = sizeof buf - 1;
		if (room) {
			ssize_t n = read(pty_master, buf, room + 1);
			if (n > 0 && buf[0] != TIOCPKT_DATA) {
				if (buf[0] & (TIOCPKT_FLUSHREAD | TIOCPKT_FLUSHWRITE)) {
					if (expect_open_flush)
						expect_open_flush = 0;
					else
						port_opened();
				}
			} else {
				for (ssize_t i = 1; i < n; i++) {
					rxq[rxq_head] = buf[i];
					rxq_head = (rxq_head + 1) % RXQ_SIZE;
				}
				if (n > 1)
					expect_open_flush = 0;
				start_feeding();
			}
		}
	}
	if (expect_open_flush && now_us() - opened_at_us > OPEN_FLUSH_WAIT_US)
		expect_open_flush = 0;
	if (slave_open && txlen && !expect_open_flush) {
		ssize_t n = write(pty_master, txbuf, txlen);
		if (n > 0) {
			memmove(txbuf, txbuf + n, txlen - n);
			txlen -= n;
		}
	}
}

static void usage(void)
{
	fprintf(stderr,
		"usage: uno_sim [options] FIRMWARE.elf\n"
		"  --servo PINS      comma-separated servo pins in channel order, e.g. B1,B2,B3\n"
		"  --button NAME=PIN[:low|:high]  a button (active low by default), e.g. stop=D2\n"
		"  --lcd RS,E,D4,D5,D6,D7   HD44780 pins (RW tied low)\n"
		"  --events FILE     event log (default /dev/null)\n"
		"  --baud N          UART baud for the byte feed (default 250000)\n"
		"  --no-reset-on-open   do not reset the chip when the pty is opened\n"
		"  --no-pace         run as fast as possible\n");
	exit(2);
}

int main(int argc, char **argv)
{
	const char *events_path = "/dev/null";
	const char *lcd_spec = NULL;
	unsigned baud = 250000;
	int pace = 1;
	static struct option opts[] = {
		{"servo", required_argument, 0, 's'}, {"button", required_argument, 0, 'b'},
		{"lcd", required_argument, 0, 'l'}, {"events", required_argument, 0, 'e'},
		{"baud", required_argument, 0, 'r'}, {"no-reset-on-open", no_argument, 0, 'n'},
		{"no-pace", no_argument, 0, 'p'}, {"help", no_argument, 0, 'h'}, {0, 0, 0, 0}};
	char *servo_spec = NULL;
	char *button_specs[MAX_BUTTONS];
	int n_button_specs = 0;
	int c;
	while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
		switch (c) {
		case 's': servo_spec = optarg; break;
		case 'b':
			if (n_button_specs == MAX_BUTTONS)
				die("too many buttons");
			button_specs[n_button_specs++] = optarg;
			break;
		case 'l': lcd_spec = optarg; break;
		case 'e': events_path = optarg; break;
		case 'r': baud = (unsigned)atoi(optarg); break;
		case 'n': reset_on_open = 0; break;
		case 'p': pace = 0; break;
		default: usage();
		}
	}
	if (optind != argc - 1)
		usage();
	const char *elf = argv[optind];

	/* keep stdout for the control channel; everything simavr prints goes to stderr */
	int ctl_fd = dup(1);
	dup2(2, 1);
	ctl = fdopen(ctl_fd, "w");
	events = fopen(events_path, "w");
	if (!events)
		die("cannot open event file %s: %s", events_path, strerror(errno));
	setvbuf(events, NULL, _IOFBF, 1 << 16);
	signal(SIGPIPE, SIG_IGN);

	if (access(elf, R_OK) != 0)
		die("cannot read firmware %s: %s", elf, strerror(errno));
	elf_firmware_t fw;
	memset(&fw, 0, sizeof fw);
	if (elf_read_firmware(elf, &fw) != 0)
		die("%s is not a readable AVR ELF", elf);
	strcpy(fw.mmcu, "atmega328p");
	fw.frequency = F_CPU_HZ;
	avr = avr_make_mcu_by_name(fw.mmcu);
	if (!avr)
		die("simavr has no atmega328p core");
	avr_init(avr);
	avr_load_firmware(avr, &fw);
	avr->frequency = F_CPU_HZ;
	avr->sleep = no_sleep;     /* pacing is done here, not by usleep inside simavr */
	avr->log = 0;
	avr->data[MCUSR_ADDR] = PORF;

	/* UART0: no stdio dump, no poll sleep; we feed and collect bytes ourselves */
	uint32_t flags = 0;
	avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
	flags &= ~(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POOL_SLEEP);
	avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
	uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
	avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
				uart_out_hook, NULL);
	avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
				uart_xoff_hook, NULL);
	avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
				uart_xon_hook, NULL);
	byte_cycles = (avr_cycle_count_t)F_CPU_HZ * 10 / baud;   /* start + 8 data + stop */

	if (servo_spec) {
		char *save = NULL;
		for (char *tok = strtok_r(servo_spec, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
			if (n_servos == MAX_SERVOS)
				die("too many servo pins");
			if (parse_pin(tok, &servo_pins[n_servos]))
				die("bad servo pin %s (want e.g. B1)", tok);
			avr_irq_register_notify(pin_irq(servo_pins[n_servos]), servo_hook,
						(void *)(intptr_t)n_servos);
			n_servos++;
		}
	}
	for (int i = 0; i < n_button_specs; i++) {
		btn_t *b = &buttons[n_buttons++];
		char *eq = strchr(button_specs[i], '=');
		if (!eq || eq - button_specs[i] >= (int)sizeof b->name)
			die("bad button %s (want NAME=PIN[:low|:high])", button_specs[i]);
		memcpy(b->name, button_specs[i], eq - button_specs[i]);
		char pinstr[3] = {eq[1], eq[1] ? eq[2] : 0, 0};
		if (parse_pin(pinstr, &b->pin))
			die("bad button pin in %s", button_specs[i]);
		b->active_low = !strstr(eq, ":high");
		button_init(avr, &b->part, b->name);
		avr_connect_irq(b->part.irq + IRQ_BUTTON_OUT, pin_irq(b->pin));
		set_button_level(b);
	}
	if (lcd_spec) {
		pin_t p[6];
		char spec[64];
		snprintf(spec, sizeof spec, "%s", lcd_spec);
		char *save = NULL;
		int n = 0;
		for (char *tok = strtok_r(spec, ",", &save); tok && n < 6; tok = strtok_r(NULL, ",", &save))
			if (parse_pin(tok, &p[n++]))
				die("bad lcd pin %s", tok);
		if (n != 6)
			die("--lcd wants six pins: RS,E,D4,D5,D6,D7");
		hd44780_init(avr, &lcd, 16, 2);
		avr_raise_irq(lcd.irq + IRQ_HD44780_RW, 0);
		avr_connect_irq(pin_irq(p[0]), lcd.irq + IRQ_HD44780_RS);
		avr_connect_irq(pin_irq(p[1]), lcd.irq + IRQ_HD44780_E);
		for (int i = 0; i < 4; i++)
			avr_connect_irq(pin_irq(p[2 + i]), lcd.irq + IRQ_HD44780_D4 + i);
		have_lcd = 1;
		avr_irq_register_notify(pin_irq(p[1]), lcd_e_hook, NULL);
	}

	struct termios tio;
	int slave;
	if (openpty(&pty_master, &slave, pty_name, NULL, NULL) < 0)
		die("cannot create a pty: %s", strerror(errno));
	tcgetattr(slave, &tio);
	cfmakeraw(&tio);
	tcsetattr(slave, TCSANOW, &tio);
	close(slave);   /* from now on POLLHUP on the master means nobody has the port open */
	fcntl(pty_master, F_SETFL, fcntl(pty_master, F_GETFL) | O_NONBLOCK);
	int one = 1;
	if (ioctl(pty_master, TIOCPKT, &one) < 0)
		die("cannot put the pty in packet mode: %s", strerror(errno));
	fcntl(0, F_SETFL, fcntl(0, F_GETFL) | O_NONBLOCK);

	fprintf(ctl, "PTY %s\n", pty_name);
	fprintf(ctl, "READY %llu\n", (unsigned long long)avr->cycle);
	fflush(ctl);

	uint64_t wall0 = now_us();
	avr_cycle_count_t cyc0 = avr->cycle;
	avr_cycle_count_t next_wall_mark = 0;
	for (;;) {
		avr_cycle_count_t until = avr->cycle + SLICE_CYCLES;
		while (avr->cycle < until) {
			int st = avr_run(avr);
			if (st == cpu_Done || st == cpu_Crashed) {
				fflush(events);
				fprintf(ctl, "CRASHED %llu state %d\n", (unsigned long long)avr->cycle, st);
				fflush(ctl);
				fprintf(stderr, "uno_sim: the firmware stopped (state %d) at cycle %llu\n", st,
					(unsigned long long)avr->cycle);
				return 3;
			}
		}
		if (avr->cycle >= next_wall_mark) {
			/* the wall clock beside the cycle count: where the emulated chip stood when, so
			 * a gap in its byte log can be told apart from a slip of the emulator */
			fprintf(events, "W %llu %llu\n", (unsigned long long)avr->cycle,
				(unsigned long long)now_us());
			next_wall_mark = avr->cycle + WALL_MARK_CYCLES;
		}
		int timeout_ms = 0;
		if (pace) {
			uint64_t sim_us = (avr->cycle - cyc0) / (F_CPU_HZ / 1000000u);
			uint64_t wall_us = now_us() - wall0;
			if (sim_us > wall_us) {
				uint64_t ahead = sim_us - wall_us;
				timeout_ms = (int)(ahead / 1000);
				if (timeout_ms == 0 && ahead > 200) {
					/* short wait: sleep, then poll without blocking */
					struct timespec ts = {0, (long)ahead * 1000};
					nanosleep(&ts, NULL);
				}
			} else if (wall_us - sim_us > MAX_LAG_US) {
				wall0 += (wall_us - sim_us) - MAX_LAG_US;   /* slip */
			}
		}
		struct pollfd fds[2] = {{0, POLLIN, 0}, {pty_master, POLLIN, 0}};
		int r = poll(fds, 2, timeout_ms);
		if (r < 0 && errno != EINTR)
			die("poll: %s", strerror(errno));
		poll_pty(fds[1].revents);
		if ((fds[0].revents & (POLLIN | POLLHUP)) && poll_control())
			break;
		fflush(events);
	}
	fflush(events);
	fclose(events);
	fflush(ctl);
	return 0;
}
