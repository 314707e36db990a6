#define _POSIX_C_SOURCE 200809L
#include "harness.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <simavr/avr_eeprom.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_cycle_timers.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_irq.h>

#define SEND_CAP 65536
#define STACK_PAINT 0xA5
#define SRAM_START 0x200 /* ATmega2560: registers and I/O below */

struct sim {
    avr_t *avr;
    uint8_t *host;            /* board -> host */
    size_t host_n, host_cap;
    sim_byte_t *bus;          /* board -> servos */
    size_t bus_n, bus_cap;
    uint8_t send[SEND_CAP];   /* host -> board, waiting for XON */
    size_t send_head, send_tail;
    int xon;
    int dir;
    int realtime;
    uint32_t paint_from;      /* first SRAM address painted with STACK_PAINT */
    double wall0;
    uint64_t cycle0;
    avr_irq_t *uart0_in;
    avr_irq_t *uart1_in;
    uint8_t reply[256];       /* a servo's answer waiting for its time */
    size_t reply_n;
    void (*bus_cb)(void *, const sim_byte_t *);
    void *bus_ctx;
    void (*host_cb)(void *, uint8_t);
    void *host_ctx;
};

static double wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* Keep simulated time from running ahead of the wall clock (realtime mode only). */
static void pace(sim_t *s)
{
    double ahead = (double)(s->avr->cycle - s->cycle0) / s->avr->frequency - (wall_s() - s->wall0);
    if (ahead > 0.0005) {
        struct timespec ts;
        ts.tv_sec = (time_t)ahead;
        ts.tv_nsec = (long)((ahead - (double)ts.tv_sec) * 1e9);
        nanosleep(&ts, NULL);
    }
}

/* Replaces simavr's sleep callback: a sleeping core skips ahead to its next timer at once. */
static void on_sleep(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

static void feed(sim_t *s)
{
    while (s->xon && s->send_tail != s->send_head) {
        uint8_t b = s->send[s->send_tail];
        s->send_tail = (s->send_tail + 1) % SEND_CAP;
        avr_raise_irq(s->uart0_in, b);
    }
}

static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    sim_t *s = param;
    (void)irq;
    (void)value;
    s->xon = 1;
    feed(s);
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    ((sim_t *)param)->xon = 0;
}

static void on_host_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    sim_t *s = param;
    (void)irq;
    if (s->host_n == s->host_cap) {
        s->host_cap = s->host_cap ? 2 * s->host_cap : 4096;
        s->host = realloc(s->host, s->host_cap);
    }
    s->host[s->host_n++] = (uint8_t)value;
    if (s->host_cb)
        s->host_cb(s->host_ctx, (uint8_t)value);
}

static void on_bus_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
    sim_t *s = param;
    sim_byte_t b;
    (void)irq;
    b.cycle = s->avr->cycle;
    b.byte = (uint8_t)value;
    b.dir = (uint8_t)s->dir;
    if (s->bus_n == s->bus_cap) {
        s->bus_cap = s->bus_cap ? 2 * s->bus_cap : 65536;
        s->bus = realloc(s->bus, s->bus_cap * sizeof *s->bus);
    }
    s->bus[s->bus_n++] = b;
    if (s->bus_cb)
        s->bus_cb(s->bus_ctx, &b);
}

static void on_dir(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    ((sim_t *)param)->dir = value ? 1 : 0;
}

sim_t *sim_open(const char *elf_path, const uint8_t *eeprom, size_t eeprom_n)
{
    elf_firmware_t fw;
    sim_t *s;
    uint32_t flags = 0;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf_path, &fw) != 0) {
        fprintf(stderr, "sim: cannot read ELF %s\n", elf_path);
        return NULL;
    }
    if (!fw.mmcu[0] || !fw.frequency) {
        fprintf(stderr, "sim: %s has no .mmcu section naming its MCU and clock\n", elf_path);
        return NULL;
    }
    s = calloc(1, sizeof *s);
    s->avr = avr_make_mcu_by_name(fw.mmcu);
    if (!s->avr) {
        fprintf(stderr, "sim: simavr does not know MCU %s\n", fw.mmcu);
        free(s);
        return NULL;
    }
    avr_init(s->avr);
    s->avr->log = LOG_ERROR;
    avr_load_firmware(s->avr, &fw);
    s->avr->sleep = on_sleep;
    /* paint the free SRAM (above .data and .bss, up to RAMEND) to measure the stack */
    s->paint_from = SRAM_START + fw.datasize + fw.bsssize + 16;
    if (s->paint_from < s->avr->ramend)
        memset(s->avr->data + s->paint_from, STACK_PAINT, s->avr->ramend + 1u - s->paint_from);
    if (eeprom && eeprom_n) {
        avr_eeprom_desc_t d;
        d.ee = (uint8_t *)eeprom;
        d.offset = 0;
        d.size = (uint32_t)eeprom_n;
        avr_ioctl(s->avr, AVR_IOCTL_EEPROM_SET, &d);
    }
    avr_ioctl(s->avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_ioctl(s->avr, AVR_IOCTL_UART_SET_FLAGS('1'), &flags);
    s->uart0_in = avr_io_getirq(s->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    s->uart1_in = avr_io_getirq(s->avr, AVR_IOCTL_UART_GETIRQ('1'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(s->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_host_out, s);
    avr_irq_register_notify(avr_io_getirq(s->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), on_xon, s);
    avr_irq_register_notify(avr_io_getirq(s->avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), on_xoff, s);
    avr_irq_register_notify(avr_io_getirq(s->avr, AVR_IOCTL_UART_GETIRQ('1'), UART_IRQ_OUTPUT), on_bus_out, s);
    avr_irq_register_notify(avr_io_getirq(s->avr, AVR_IOCTL_IOPORT_GETIRQ('A'), IOPORT_IRQ_PIN0), on_dir, s);
    s->xon = 1;
    s->wall0 = wall_s();
    return s;
}

void sim_close(sim_t *s)
{
    if (!s)
        return;
    avr_terminate(s->avr);
    free(s->avr);
    free(s->host);
    free(s->bus);
    free(s);
}

/* Cycle timer: the servo's answer goes onto UART1's receive line (its fifo holds 64 bytes). */
static avr_cycle_count_t deliver_reply(avr_t *avr, avr_cycle_count_t when, void *param)
{
    sim_t *s = param;
    size_t i;
    (void)avr;
    (void)when;
    for (i = 0; i < s->reply_n; i++)
        avr_raise_irq(s->uart1_in, s->reply[i]);
    s->reply_n = 0;
    return 0;
}

void sim_bus_reply(sim_t *s, const uint8_t *buf, size_t n, uint64_t delay_cycles)
{
    if (n > sizeof s->reply)
        n = sizeof s->reply;
    memcpy(s->reply, buf, n);
    s->reply_n = n;
    avr_cycle_timer_register(s->avr, delay_cycles ? delay_cycles : 1, deliver_reply, s);
}

uint32_t sim_frequency(const sim_t *s) { return s->avr->frequency; }
uint64_t sim_cycle(const sim_t *s) { return s->avr->cycle; }

void sim_send(sim_t *s, const uint8_t *buf, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        size_t next = (s->send_head + 1) % SEND_CAP;
        if (next == s->send_tail)
            break; /* queue full: callers send far less than 64 KiB at a time */
        s->send[s->send_head] = buf[i];
        s->send_head = next;
    }
    feed(s);
}

size_t sim_send_pending(const sim_t *s)
{
    return (s->send_head + SEND_CAP - s->send_tail) % SEND_CAP;
}

int sim_run(sim_t *s, uint64_t cycles)
{
    uint64_t end = s->avr->cycle + cycles, next_pace = s->avr->cycle;
    while (s->avr->cycle < end) {
        int state = avr_run(s->avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "sim: firmware %s at cycle %llu\n", state == cpu_Done ? "stopped" : "crashed",
                    (unsigned long long)s->avr->cycle);
            return -1;
        }
        if (s->xon && s->send_tail != s->send_head)
            feed(s);
        if (s->realtime && s->avr->cycle >= next_pace) {
            pace(s);
            next_pace = s->avr->cycle + s->avr->frequency / 2000; /* every 0.5 ms simulated */
        }
    }
    return 0;
}

int sim_run_ms(sim_t *s, double ms)
{
    return sim_run(s, (uint64_t)(ms * s->avr->frequency / 1000.0));
}

long sim_run_until_eeprom_changes(sim_t *s, long n, uint64_t max_cycles)
{
    avr_eeprom_desc_t d;
    uint8_t *shadow;
    long changed = 0;
    uint64_t end = s->avr->cycle + max_cycles;
    size_t i, size = sim_eeprom_size(s);
    d.ee = NULL;
    d.offset = 0;
    d.size = 0;
    avr_ioctl(s->avr, AVR_IOCTL_EEPROM_GET, &d); /* ee = NULL: a pointer to the live bytes */
    if (!d.ee)
        return -1;
    shadow = malloc(size);
    memcpy(shadow, d.ee, size);
    while (changed < n && s->avr->cycle < end) {
        int state = avr_run(s->avr);
        if (state == cpu_Done || state == cpu_Crashed)
            break;
        if (s->xon && s->send_tail != s->send_head)
            feed(s);
        if (memcmp(shadow, d.ee, size) != 0) {
            for (i = 0; i < size; i++)
                if (shadow[i] != d.ee[i]) {
                    changed++;
                    shadow[i] = d.ee[i];
                }
        }
    }
    free(shadow);
    return changed;
}

const uint8_t *sim_host_out(const sim_t *s, size_t *n)
{
    *n = s->host_n;
    return s->host;
}

void sim_host_clear(sim_t *s) { s->host_n = 0; }

const sim_byte_t *sim_bus(const sim_t *s, size_t *n)
{
    *n = s->bus_n;
    return s->bus;
}

void sim_bus_clear(sim_t *s) { s->bus_n = 0; }

void sim_on_bus_byte(sim_t *s, void (*cb)(void *, const sim_byte_t *), void *ctx)
{
    s->bus_cb = cb;
    s->bus_ctx = ctx;
}

void sim_on_host_byte(sim_t *s, void (*cb)(void *, uint8_t), void *ctx)
{
    s->host_cb = cb;
    s->host_ctx = ctx;
}

void sim_set_realtime(sim_t *s, int on)
{
    s->realtime = on;
    s->wall0 = wall_s();
    s->cycle0 = s->avr->cycle;
}

size_t sim_eeprom_size(const sim_t *s)
{
    avr_eeprom_desc_t d;
    d.ee = NULL;
    d.offset = 0;
    d.size = 0;
    avr_ioctl(s->avr, AVR_IOCTL_EEPROM_GET, &d);
    return d.ee ? (size_t)s->avr->e2end + 1 : 0;
}

void sim_eeprom_get(const sim_t *s, uint8_t *out, size_t n)
{
    avr_eeprom_desc_t d;
    d.ee = out;
    d.offset = 0;
    d.size = (uint32_t)n;
    avr_ioctl(s->avr, AVR_IOCTL_EEPROM_GET, &d);
}

/* ATmega2560 data-space addresses of USART1's registers (datasheet register summary). */
#define UCSR1A_ADDR 0xC8
#define UBRR1L_ADDR 0xCC
#define UBRR1H_ADDR 0xCD
#define U2X1_BIT 1

uint32_t sim_bus_baud(const sim_t *s)
{
    static const uint32_t rates[] = {9600, 19200, 38400, 57600, 115200, 200000, 250000, 400000,
                                     500000, 1000000};
    uint16_t ubrr = (uint16_t)(s->avr->data[UBRR1L_ADDR] | ((s->avr->data[UBRR1H_ADDR] & 0x0F) << 8));
    unsigned div = (s->avr->data[UCSR1A_ADDR] & (1u << U2X1_BIT)) ? 8u : 16u;
    double baud = (double)s->avr->frequency / (div * (ubrr + 1.0)), best_err = 1e9;
    uint32_t best = 0;
    size_t i;
    for (i = 0; i < sizeof rates / sizeof rates[0]; i++) {
        double err = baud > rates[i] ? baud - rates[i] : rates[i] - baud;
        if (err < best_err) {
            best_err = err;
            best = rates[i];
        }
    }
    return best_err < 0.05 * best ? best : 0;
}

size_t sim_stack_peak(const sim_t *s)
{
    uint32_t a;
    for (a = s->paint_from; a <= s->avr->ramend; a++)
        if (s->avr->data[a] != STACK_PAINT)
            return (size_t)(s->avr->ramend + 1u - a);
    return 0;
}
