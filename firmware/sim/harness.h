/* A libsimavr harness for the real firmware ELF: UART0 (host link) fed and captured, UART1
 * (servo bus) captured byte by byte with the cycle it was sent and the direction pin's level,
 * EEPROM loaded before boot and read back at any time (a simulated reboot is: read the
 * EEPROM, close, open a new simulation with it).
 *
 * simavr pitfalls handled here: avr->sleep is replaced (else the simulation paces itself to
 * the wall clock); the UART flags are cleared with AVR_IOCTL_UART_SET_FLAGS (else polled
 * firmware is slowed by usleep); UART0 input goes through a queue released on the UART's
 * XON/XOFF signals (its own input buffer holds 64 bytes); simavr counts 11 bits per 8N1 byte,
 * so time on its wire is 10 % longer than on a real one; EEPROM writes take no simulated time
 * (a real ATmega takes ~3.4 ms a byte); the ELF has no .eeprom section to reset the EEPROM. */
#ifndef GB_SIM_HARNESS_H
#define GB_SIM_HARNESS_H

#include <stddef.h>
#include <stdint.h>

typedef struct {
    uint64_t cycle;   /* when the firmware wrote the byte to UDR1 */
    uint8_t byte;
    uint8_t dir;      /* level of the direction pin (PA0, Arduino D22) then */
} sim_byte_t;

typedef struct sim sim_t;

/* Load the ELF; eeprom (eeprom_n bytes, or NULL for an erased chip) is in place before the
 * first instruction. Returns NULL with a message on stderr when the ELF cannot be loaded. */
sim_t *sim_open(const char *elf_path, const uint8_t *eeprom, size_t eeprom_n);
void sim_close(sim_t *s);

uint32_t sim_frequency(const sim_t *s);
uint64_t sim_cycle(const sim_t *s);

/* Queue bytes for UART0 (host -> board); delivered as the UART can take them. */
void sim_send(sim_t *s, const uint8_t *buf, size_t n);
size_t sim_send_pending(const sim_t *s);

/* A servo's answer: bytes that reach UART1's receiver delay_cycles from now (one at a time:
 * a second call before the first is delivered replaces it). */
void sim_bus_reply(sim_t *s, const uint8_t *buf, size_t n, uint64_t delay_cycles);

/* Run for cycles; returns 0, or -1 if the firmware crashed or stopped. */
int sim_run(sim_t *s, uint64_t cycles);
int sim_run_ms(sim_t *s, double ms);

/* Run until n EEPROM bytes have changed since this call (or max_cycles pass); returns the
 * number changed. Used to cut the power in the middle of a commit. */
long sim_run_until_eeprom_changes(sim_t *s, long n, uint64_t max_cycles);

/* Bytes the board sent the host (UART0 TX), and servo bus bytes (UART1 TX). */
const uint8_t *sim_host_out(const sim_t *s, size_t *n);
void sim_host_clear(sim_t *s);
const sim_byte_t *sim_bus(const sim_t *s, size_t *n);
void sim_bus_clear(sim_t *s);

/* Called for every bus byte as it is sent (optional, e.g. to forward it to a pty). */
void sim_on_bus_byte(sim_t *s, void (*cb)(void *ctx, const sim_byte_t *b), void *ctx);
/* Called for every host byte as it is sent (optional). */
void sim_on_host_byte(sim_t *s, void (*cb)(void *ctx, uint8_t b), void *ctx);

/* Pace simulated time to the wall clock (for a pty a person or a program talks to). */
void sim_set_realtime(sim_t *s, int on);

/* The servo bus baud rate the firmware set on USART1 (from UBRR1 and U2X1), rounded to the
 * nearest of the rates the firmware offers; 0 before it set one. ATmega2560 registers. */
uint32_t sim_bus_baud(const sim_t *s);

/* Deepest stack use so far, bytes: SRAM above .data/.bss is painted before boot and the
 * lowest byte the firmware overwrote there is found. */
size_t sim_stack_peak(const sim_t *s);

/* EEPROM contents: size, copy out. */
size_t sim_eeprom_size(const sim_t *s);
void sim_eeprom_get(const sim_t *s, uint8_t *out, size_t n);

#endif
