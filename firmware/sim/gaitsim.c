/* gaitsim: run the firmware ELF in simavr with its host UART on a pty, so the real
 * `gaitbot upload` / `gaitbot board` talk to an emulated board.
 *
 *   gaitsim FIRMWARE.elf [--eeprom FILE] [--bus-tty PATH] [--bus-log FILE] [--ms N] [--fast]
 *
 *   --eeprom FILE   EEPROM image: loaded at start if it exists, written back (atomically) at
 *                   exit; two runs with the same file are a power cycle of the board
 *   --bus-tty PATH  forward every servo-bus byte to this tty (e.g. a servo emulator's pty),
 *                   its speed set to the baud rate the firmware set on USART1; what comes back
 *                   (the servos' answers) goes to the firmware's bus receiver
 *   --bus-log FILE  write every servo-bus byte as a line "cycle byte dir" (decimal)
 *   --ms N          stop after N ms of simulated time (default: run until SIGINT/SIGTERM)
 *   --fast          do not pace simulated time to the wall clock (default: paced)
 *
 * Prints "uart0 /dev/pts/N" on stdout once the pty is ready, and "stopped at N ms" at exit. */
#define _XOPEN_SOURCE 700
#define _DEFAULT_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <unistd.h>

#include "harness.h"

static volatile sig_atomic_t stop_requested;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

typedef struct {
    int host_fd;    /* pty master */
    int bus_fd;     /* --bus-tty, or -1 */
    FILE *bus_log;  /* --bus-log, or NULL */
} io_t;

static void bus_byte(void *ctx, const sim_byte_t *b)
{
    io_t *io = ctx;
    if (io->bus_fd >= 0 && write(io->bus_fd, &b->byte, 1) != 1 && errno != EAGAIN)
        fprintf(stderr, "gaitsim: bus tty write failed: %s\n", strerror(errno));
    if (io->bus_log)
        fprintf(io->bus_log, "%llu %u %u\n", (unsigned long long)b->cycle, b->byte, b->dir);
}

static void host_byte(void *ctx, uint8_t b)
{
    io_t *io = ctx;
    if (write(io->host_fd, &b, 1) != 1 && errno != EAGAIN)
        fprintf(stderr, "gaitsim: pty write failed: %s\n", strerror(errno));
}

/* Raw mode on a tty: no echo, no line editing, no CR/LF translation. */
static int make_raw(int fd)
{
    struct termios t;
    if (tcgetattr(fd, &t) != 0)
        return -1;
    cfmakeraw(&t);
    return tcsetattr(fd, TCSANOW, &t);
}

/* Set the bus tty to the rate the firmware set on its USART1, as a real adapter would be. */
static void follow_baud(int fd, uint32_t baud)
{
    struct termios t;
    speed_t sp;
    switch (baud) {
    case 9600: sp = B9600; break;
    case 19200: sp = B19200; break;
    case 38400: sp = B38400; break;
    case 57600: sp = B57600; break;
    case 115200: sp = B115200; break;
    case 500000: sp = B500000; break;
    case 1000000: sp = B1000000; break;
    default:
        fprintf(stderr, "gaitsim: bus at %u bit/s has no termios speed; the tty keeps its own\n", baud);
        return;
    }
    if (tcgetattr(fd, &t) == 0) {
        cfsetispeed(&t, sp);
        cfsetospeed(&t, sp);
        tcsetattr(fd, TCSANOW, &t);
    }
}

static uint8_t *read_file(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    uint8_t *buf;
    long size;
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    buf = malloc(size > 0 ? (size_t)size : 1);
    *n = fread(buf, 1, (size_t)size, f);
    fclose(f);
    return buf;
}

/* Write the EEPROM image beside the target and rename it over: never half a file. */
static int save_eeprom(const sim_t *s, const char *path)
{
    size_t n = sim_eeprom_size(s);
    uint8_t *buf = malloc(n);
    char tmp[4096];
    FILE *f;
    int ok;
    snprintf(tmp, sizeof tmp, "%s.tmp", path);
    sim_eeprom_get(s, buf, n);
    f = fopen(tmp, "wb");
    ok = f && fwrite(buf, 1, n, f) == n;
    if (f) {
        ok = fflush(f) == 0 && fsync(fileno(f)) == 0 && ok;
        fclose(f);
    }
    free(buf);
    if (!ok || rename(tmp, path) != 0) {
        fprintf(stderr, "gaitsim: cannot write EEPROM image %s: %s\n", path, strerror(errno));
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    const char *elf = NULL, *eeprom_path = NULL, *bus_tty = NULL, *bus_log = NULL;
    double run_ms = -1;
    int fast = 0, i, slave_fd;
    uint8_t *eeprom = NULL;
    size_t eeprom_n = 0;
    sim_t *s;
    io_t io = {-1, -1, NULL};
    double done_ms = 0;
    int rc = 0;
    uint32_t bus_baud = 0;

    for (i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--eeprom") && i + 1 < argc) eeprom_path = argv[++i];
        else if (!strcmp(argv[i], "--bus-tty") && i + 1 < argc) bus_tty = argv[++i];
        else if (!strcmp(argv[i], "--bus-log") && i + 1 < argc) bus_log = argv[++i];
        else if (!strcmp(argv[i], "--ms") && i + 1 < argc) run_ms = atof(argv[++i]);
        else if (!strcmp(argv[i], "--fast")) fast = 1;
        else if (argv[i][0] != '-' && !elf) elf = argv[i];
        else {
            fprintf(stderr, "usage: gaitsim FIRMWARE.elf [--eeprom FILE] [--bus-tty PATH] [--bus-log FILE] "
                            "[--ms N] [--fast]\n");
            return 2;
        }
    }
    if (!elf) {
        fprintf(stderr, "gaitsim: no firmware ELF given (build it with make -C firmware)\n");
        return 2;
    }
    if (eeprom_path)
        eeprom = read_file(eeprom_path, &eeprom_n);
    s = sim_open(elf, eeprom, eeprom_n);
    free(eeprom);
    if (!s)
        return 1;

    io.host_fd = posix_openpt(O_RDWR | O_NOCTTY);
    if (io.host_fd < 0 || grantpt(io.host_fd) || unlockpt(io.host_fd)) {
        fprintf(stderr, "gaitsim: cannot make a pty: %s\n", strerror(errno));
        return 1;
    }
    /* Hold the slave open ourselves: the master then never reads EIO between clients, and
     * the slave is raw (no echo of our bytes back at us) before anyone opens it. */
    slave_fd = open(ptsname(io.host_fd), O_RDWR | O_NOCTTY);
    if (slave_fd < 0 || make_raw(slave_fd) != 0) {
        fprintf(stderr, "gaitsim: cannot set up %s: %s\n", ptsname(io.host_fd), strerror(errno));
        return 1;
    }
    fcntl(io.host_fd, F_SETFL, fcntl(io.host_fd, F_GETFL) | O_NONBLOCK);
    if (bus_tty) {
        io.bus_fd = open(bus_tty, O_RDWR | O_NOCTTY | O_NONBLOCK);
        if (io.bus_fd < 0) {
            fprintf(stderr, "gaitsim: cannot open bus tty %s: %s\n", bus_tty, strerror(errno));
            return 1;
        }
        make_raw(io.bus_fd);
    }
    if (bus_log && !(io.bus_log = fopen(bus_log, "w"))) {
        fprintf(stderr, "gaitsim: cannot write %s: %s\n", bus_log, strerror(errno));
        return 1;
    }
    sim_on_bus_byte(s, bus_byte, &io);
    sim_on_host_byte(s, host_byte, &io);
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    sim_set_realtime(s, !fast);
    printf("uart0 %s\n", ptsname(io.host_fd));
    fflush(stdout);

    while (!stop_requested && (run_ms < 0 || done_ms < run_ms)) {
        /* a sleeping core jumps to its next timer, so count simulated time, not slices */
        uint8_t buf[256];
        ssize_t got = read(io.host_fd, buf, sizeof buf);
        if (got > 0)
            sim_send(s, buf, (size_t)got);
        if (io.bus_fd >= 0 && (got = read(io.bus_fd, buf, sizeof buf)) > 0)
            sim_bus_reply(s, buf, (size_t)got, 1); /* the servos' answers, onto RX1 */
        if (io.bus_fd >= 0 && sim_bus_baud(s) != bus_baud) {
            bus_baud = sim_bus_baud(s);
            if (bus_baud)
                follow_baud(io.bus_fd, bus_baud);
        }
        if (sim_run_ms(s, 0.5) != 0) {
            rc = 1;
            break;
        }
        done_ms = (double)sim_cycle(s) * 1000.0 / sim_frequency(s);
    }
    if (io.bus_log)
        fclose(io.bus_log);
    if (eeprom_path && save_eeprom(s, eeprom_path) != 0)
        rc = 1;
    printf("stopped at %.1f ms\n", done_ms);
    fflush(stdout);
    sim_close(s);
    close(slave_fd);
    close(io.host_fd);
    return rc;
}
