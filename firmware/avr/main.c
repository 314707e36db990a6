/* Board support for the ATmega2560 (Arduino Mega 2560) at 16 MHz.
 *
 *   USART0 (D0 RX, D1 TX, the USB serial chip): host link, 115200 8N1, interrupt-driven rings.
 *   USART1 (D18 TX1, D19 RX1): servo bus, up to 1 Mbps 8N1; D22 (PA0) drives the half-duplex
 *          buffer's direction: high while sending. The bus is read once per play (present pose,
 *          for the ramp), polled; sync writes get no reply.
 *   Timer0: CTC at exactly 1 kHz (16 MHz / 64 / 250), the player's tick counter.
 *   EEPROM: the two gait slots of core/storage.h at addresses 0..1023.
 *
 * The main loop sleeps (idle mode) until an interrupt: a ms tick or a host byte. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/eeprom.h>
#include <avr/sleep.h>
#include <util/atomic.h>

#include "app.h"

#if defined(__has_include)
#if __has_include(<avr/avr_mcu_section.h>)
/* simavr reads the MCU and clock from this ELF section (the header ships with simavr). */
#include <avr/avr_mcu_section.h>
AVR_MCU(F_CPU, "atmega2560");
#endif
#endif

#define HOST_BAUD 115200UL
#define DIR_DDR DDRA
#define DIR_PORT PORTA
#define DIR_BIT PA0

#define RING 128 /* power of two */

static volatile uint32_t ticks_ms;
static volatile uint8_t rx_buf[RING], tx_buf[RING];
static volatile uint8_t rx_head, rx_tail, tx_head, tx_tail;

ISR(TIMER0_COMPA_vect)
{
    ticks_ms++;
}

ISR(USART0_RX_vect)
{
    uint8_t b = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1u) & (RING - 1u));
    if (next != rx_tail) { /* full: the byte is lost and the frame's CRC will say so */
        rx_buf[rx_head] = b;
        rx_head = next;
    }
}

ISR(USART0_UDRE_vect)
{
    if (tx_tail == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1u) & (RING - 1u));
}

/* The tick counter, read atomically. */
static uint32_t now_ms(void)
{
    uint32_t t;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { t = ticks_ms; }
    return t;
}

/* UBRR for baud with U2X (8 samples a bit), rounded to nearest. */
static uint16_t ubrr_u2x(uint32_t baud)
{
    return (uint16_t)((F_CPU + 4u * baud) / (8u * baud) - 1u);
}

/* Queue reply bytes for the host; waits only when the ring is full. */
static void host_write(void *ctx, const uint8_t *buf, uint8_t n)
{
    uint8_t i;
    (void)ctx;
    for (i = 0; i < n; i++) {
        uint8_t next = (uint8_t)((tx_head + 1u) & (RING - 1u));
        while (next == tx_tail)
            ;
        tx_buf[tx_head] = buf[i];
        tx_head = next;
        UCSR0B |= _BV(UDRIE0);
    }
}

/* Send a packet on the servo bus: direction high, bytes out, wait for the last stop bit. */
static void bus_write(void *ctx, const uint8_t *buf, uint16_t n)
{
    uint16_t i;
    (void)ctx;
    UCSR1A |= _BV(TXC1); /* writing 1 clears it */
    DIR_PORT |= _BV(DIR_BIT);
    for (i = 0; i < n; i++) {
        while (!(UCSR1A & _BV(UDRE1)))
            ;
        UDR1 = buf[i];
    }
    while (!(UCSR1A & _BV(TXC1)))
        ;
    DIR_PORT &= (uint8_t)~_BV(DIR_BIT);
    while (UCSR1A & _BV(RXC1))
        (void)UDR1; /* what the receiver heard while we sent */
}

/* Wait up to timeout_ms (whole ticks, so timeout_ms to timeout_ms + 1) for n bus bytes. */
static uint16_t bus_read(void *ctx, uint8_t *buf, uint16_t n, uint16_t timeout_ms)
{
    uint16_t got = 0;
    uint32_t t0 = now_ms();
    (void)ctx;
    while (got < n && (uint32_t)(now_ms() - t0) <= timeout_ms) {
        if (UCSR1A & _BV(RXC1))
            buf[got++] = UDR1;
    }
    return got;
}

static void bus_set_baud(void *ctx, uint32_t baud)
{
    (void)ctx;
    UBRR1 = ubrr_u2x(baud);
    UCSR1A = _BV(U2X1);
    UCSR1C = _BV(UCSZ11) | _BV(UCSZ10); /* 8N1 */
    UCSR1B = _BV(TXEN1) | _BV(RXEN1);
    PORTD |= _BV(PD2); /* pull-up on RX1: the line floats while the buffer sends */
}

static uint32_t board_now_ms(void *ctx)
{
    (void)ctx;
    return now_ms();
}

static uint8_t ee_read(void *ctx, uint16_t addr)
{
    (void)ctx;
    return eeprom_read_byte((const uint8_t *)(uintptr_t)addr);
}

/* ~3.4 ms per changed byte on the chip; an unchanged byte is skipped. */
static void ee_write(void *ctx, uint16_t addr, uint8_t value)
{
    (void)ctx;
    eeprom_update_byte((uint8_t *)(uintptr_t)addr, value);
}

static const app_board_t board = {
    host_write, bus_write, bus_read, bus_set_baud, board_now_ms, {ee_read, ee_write, 0}, "mega2560", 0
};

static app_t app;

static void hw_init(void)
{
    /* timer0: CTC, /64, compare at 249 -> 1000.000 Hz */
    TCCR0A = _BV(WGM01);
    OCR0A = 249;
    TCCR0B = _BV(CS01) | _BV(CS00);
    TIMSK0 = _BV(OCIE0A);
    /* host link */
    UBRR0 = ubrr_u2x(HOST_BAUD);
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
    /* bus: direction pin low (listen), 1 Mbps until a gait says otherwise */
    DIR_DDR |= _BV(DIR_BIT);
    DIR_PORT &= (uint8_t)~_BV(DIR_BIT);
    bus_set_baud(0, 1000000UL);
    set_sleep_mode(SLEEP_MODE_IDLE);
}

int main(void)
{
    uint32_t polled = 0;
    hw_init();
    sei();
    app_init(&app, &board, now_ms());
    polled = now_ms(); /* the first poll, and so pose 0, falls on a tick boundary */
    for (;;) {
        uint32_t now;
        cli();
        if (rx_head == rx_tail && ticks_ms == polled) {
            sleep_enable();
            sei(); /* the instruction after sei runs before any interrupt: no lost wake-up */
            sleep_cpu();
            sleep_disable();
        }
        sei();
        now = now_ms();
        while (rx_head != rx_tail) {
            uint8_t b = rx_buf[rx_tail];
            rx_tail = (uint8_t)((rx_tail + 1u) & (RING - 1u));
            app_host_byte(&app, b, now);
        }
        if (now != polled) {
            polled = now;
            app_poll(&app, now);
        }
    }
}
