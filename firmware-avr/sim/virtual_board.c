/*
 * Virtual Mona board: the real firmware ELF in simavr (ATmega2560, 16 MHz) with UART0 on a
 * pty, ADC0..ADC7 answered from a scene the host sets over a control socket, EEPROM kept in a
 * file, and resets on request (now, after N cycles, or after N EEPROM byte writes).
 *
 *   virtual_board FIRMWARE.elf [--eeprom FILE] [--control SOCKET] [--measure-rate SECONDS]
 *   virtual_board --bootloader BOOT.hex --flash FILE [--eeprom FILE] [--control SOCKET]
 *
 * With --bootloader it runs as a new Arduino Mega does: flash comes from FILE (256 KiB, created
 * holding only the bootloader), the bootloader image sits in the boot section at 0x3E000, and
 * every reset starts there (high fuse 0xD8, BOOTRST). Self-programming (SPM) changes flash; the
 * file is rewritten whenever the PC leaves the boot section with flash changed, and at exit.
 * While the PC is in the boot section simulated time is paced to the wall clock, so that the
 * bootloader's 0.83 s wait for avrdude lasts 0.83 s (free-running it would pass in 0.2 s), and
 * UART polling does not sleep (simavr's POLL_SLEEP would slow the polling bootloader 75-fold).
 *
 * The first line on stdout is "port: /dev/pts/N"; simavr's own chatter goes to stderr. The pty
 * is the harness's own bridge (not simavr 1.6's uart_pty, whose thread stops passing input on
 * after ~600 bytes arrive while the MCU sends nothing): bytes from the host go into UART0 only
 * while its receive FIFO has room, the rest wait in the kernel's pty buffer (so a host that
 * writes faster than the line blocks, as on a real port), and output is buffered up to
 * PTY_OUT_BYTES while the host does not read. When the parent process dies (even by SIGKILL)
 * the harness exits.
 * Control protocol (one line per command, one reply line "ok [value]" or "error <why>"):
 *   mv ON0 .. ON7 OFF0 .. OFF7   millivolts at ADC0..7 while the neighbour's emitter is on/off
 *   noise SEED SIGMA_MV          Gaussian noise added to every conversion (SIGMA 0: none)
 *   reset                        reset the MCU now (EEPROM kept)
 *   reset-after-cycles N         reset once N more cycles have run
 *   reset-after-writes N         reset right after the N-th further EEPROM byte write
 *   cycles                       the MCU cycle counter
 *   reset-after-cycles N next-write   reset N cycles after the next EEPROM byte write lands
 *   reset-cancel                 forget every reset armed above that has not happened
 *   stats                        "conversions=N sets=N resets=N eeprom_writes=N cycles=N
 *                                 boots=N watchdog_resets=N rx_bytes=N tx_bytes=N
 *                                 tx_dropped=N write_cycle=N anchor_cycle=N"; boots counts
 *                                 every start at the reset vector, watchdog_resets those with
 *                                 WDRF set in MCUSR; write_cycle is the latest EEPROM byte
 *                                 write's cycle, anchor_cycle the write a next-write reset
 *                                 counted from
 * The neighbour's emitter is a 500 Hz square wave (on for the first 16000 cycles of every
 * 32000), like the firmware's own EMIT MODULATED. --measure-rate runs without pty or socket
 * for SECONDS of simulated time with a fixed neighbour and prints the measurement-set rate
 * counted from the firmware's status LED (PB7).
 */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <avr_adc.h>
#include <avr_eeprom.h>
#include <avr_ioport.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_hex.h>

#define MCU_NAME "atmega2560"
#define MCU_HZ 16000000UL
#define VREF_MV 5000u
#define EEPROM_BYTES 4096u
#define EECR_DATA_ADDR 0x3F /* EECR in data space */
#define EECR_EEPE 0x02u
#define EMITTER_HALF_CYCLES 16000u /* 1 ms at 16 MHz: a 500 Hz square wave */
#define POLL_EVERY 20000u          /* instructions between control socket polls */
#define LINE_MAX_BYTES 512
#define FLASH_BYTES (256u * 1024u)
#define BOOT_START 0x3E000u      /* byte address: the 8 KiB boot section of high fuse 0xD8 */
#define PACE_EVERY_CYCLES 16000u /* 1 ms of simulated time between wall-clock checks */
#define PTY_POLL_CYCLES 2000u    /* ~1.4 byte times at 115200 baud: the FIFO never runs dry */
#define PTY_IN_BYTES 256u
#define PTY_OUT_BYTES 65536u /* output kept while the host does not read; then dropped */
#define MCUSR_DATA_ADDR 0x54
#define MCUSR_WDRF 0x08u

static volatile sig_atomic_t stop_requested;
static avr_t *avr;
static avr_irq_t *adc_irqs;
static uint32_t mv_on[8], mv_off[8];
static double noise_sigma;
static uint64_t noise_state = 1;
static uint8_t *eeprom;
static uint8_t eeprom_shadow[EEPROM_BYTES];
static const char *eeprom_path;
static uint64_t reset_at_cycle;      /* 0: none */
static long reset_after_writes = -1; /* < 0: none */
static int reset_now;
static const char *flash_path; /* bootloader mode: the flash file */
static uint8_t *flash_shadow;  /* the flash as last saved */
static int in_boot;            /* the PC was in the boot section at the last check */
static uint64_t conversions, resets, eeprom_writes, led_toggles, boots, watchdog_resets;
static long reset_cycles_after_write = -1; /* >= 0: armed for the next EEPROM byte write */
static uint64_t write_cycle, anchor_cycle; /* the latest byte write; the one counted from */

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

/* xorshift64* and Box-Muller: reproducible noise from the seed the host sends. */
static double uniform01(void)
{
    noise_state ^= noise_state >> 12;
    noise_state ^= noise_state << 25;
    noise_state ^= noise_state >> 27;
    return ((noise_state * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
}

static double gaussian(void)
{
    double u = uniform01(), v = uniform01();
    return sqrt(-2.0 * log(u + 1e-300)) * cos(2.0 * M_PI * v);
}

/* A conversion starts: answer the muxed channel with the scene's millivolts for this moment. */
static void on_adc_trigger(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    union {
        avr_adc_mux_t mux;
        uint32_t v;
    } e = {.v = value};
    if (e.mux.kind != ADC_MUX_SINGLE || e.mux.src >= 8) {
        return;
    }
    int on = (avr->cycle / EMITTER_HALF_CYCLES) % 2 == 0;
    double mv = on ? mv_on[e.mux.src] : mv_off[e.mux.src];
    if (noise_sigma > 0) {
        mv += noise_sigma * gaussian();
    }
    mv = mv < 0 ? 0 : mv > VREF_MV ? VREF_MV : mv;
    conversions++;
    avr_raise_irq(adc_irqs + ADC_IRQ_ADC0 + e.mux.src, (uint32_t)(mv + 0.5));
}

static void on_led(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    (void)param;
    led_toggles++;
}

static int save_eeprom(void)
{
    if (!eeprom_path) {
        return 0;
    }
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", eeprom_path);
    FILE *f = fopen(tmp, "wb");
    if (!f || fwrite(eeprom, 1, EEPROM_BYTES, f) != EEPROM_BYTES || fflush(f) != 0) {
        fprintf(stderr, "error: cannot write EEPROM file %s: %s\n", tmp, strerror(errno));
        if (f) {
            fclose(f);
        }
        return -1;
    }
    fclose(f);
    return rename(tmp, eeprom_path);
}

/* Runs after simavr's own EECR handler: a set EEPE means one byte was just written. */
static void on_eecr_write(avr_t *a, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)a;
    (void)addr;
    (void)param;
    if (!(v & EECR_EEPE) || memcmp(eeprom, eeprom_shadow, EEPROM_BYTES) == 0) {
        return;
    }
    memcpy(eeprom_shadow, eeprom, EEPROM_BYTES);
    eeprom_writes++;
    write_cycle = avr->cycle;
    save_eeprom();
    if (reset_after_writes > 0 && --reset_after_writes == 0) {
        reset_now = 1; /* power fails right after this byte landed */
        reset_after_writes = -1;
    }
    if (reset_cycles_after_write >= 0) {
        anchor_cycle = avr->cycle;
        reset_at_cycle = avr->cycle + (uint64_t)reset_cycles_after_write;
        reset_now = reset_cycles_after_write == 0;
        reset_cycles_after_write = -1;
    }
}

static int load_eeprom(const char *path)
{
    avr_eeprom_desc_t desc = {.ee = NULL, .offset = 0, .size = 1};
    avr_ioctl(avr, AVR_IOCTL_EEPROM_GET, &desc); /* ee = NULL: a pointer to simavr's array */
    eeprom = desc.ee;
    eeprom_path = path;
    if (path) {
        FILE *f = fopen(path, "rb");
        if (f) {
            size_t n = fread(eeprom, 1, EEPROM_BYTES, f);
            fclose(f);
            if (n != EEPROM_BYTES) {
                fprintf(stderr, "error: EEPROM file %s has %zu bytes, expected %u\n", path, n,
                        EEPROM_BYTES);
                return -1;
            }
        } else if (errno != ENOENT || save_eeprom() != 0) {
            fprintf(stderr, "error: cannot open EEPROM file %s: %s\n", path, strerror(errno));
            return -1;
        }
    }
    memcpy(eeprom_shadow, eeprom, EEPROM_BYTES);
    return 0;
}

static avr_t *load_board(const char *elf_path)
{
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf_path, &fw) != 0) {
        fprintf(stderr, "error: cannot read firmware ELF %s: build it with make -C firmware-avr\n",
                elf_path);
        return NULL;
    }
    avr_t *a = avr_make_mcu_by_name(MCU_NAME);
    if (!a) {
        fprintf(stderr, "error: this simavr has no %s core\n", MCU_NAME);
        return NULL;
    }
    avr_init(a);
    avr_load_firmware(a, &fw);
    a->frequency = MCU_HZ;
    a->vcc = a->avcc = a->aref = VREF_MV;
    return a;
}

static int save_flash(const avr_t *a)
{
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp", flash_path);
    FILE *f = fopen(tmp, "wb");
    if (!f || fwrite(a->flash, 1, FLASH_BYTES, f) != FLASH_BYTES || fclose(f) != 0 ||
        rename(tmp, flash_path) != 0) {
        fprintf(stderr, "error: cannot write flash file %s: %s\n", flash_path, strerror(errno));
        return -1;
    }
    memcpy(flash_shadow, a->flash, FLASH_BYTES);
    return 0;
}

/* The bootloader polls UCSR0A: simavr's default sleep in every poll would slow it 75-fold. */
static void no_poll_sleep(avr_t *a)
{
    uint32_t flags = 0;
    avr_ioctl(a, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~AVR_UART_FLAG_POLL_SLEEP;
    avr_ioctl(a, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
}

/* Bootloader mode: flash from the file (or erased), then the bootloader into its section. */
static avr_t *load_bootloader_board(const char *hex_path, const char *path)
{
    avr_t *a = avr_make_mcu_by_name(MCU_NAME);
    if (!a) {
        fprintf(stderr, "error: this simavr has no %s core\n", MCU_NAME);
        return NULL;
    }
    avr_init(a);
    a->frequency = MCU_HZ;
    a->vcc = a->avcc = a->aref = VREF_MV;
    memset(a->flash, 0xFF, FLASH_BYTES);
    FILE *f = fopen(path, "rb");
    if (f) {
        size_t n = fread(a->flash, 1, FLASH_BYTES, f);
        fclose(f);
        if (n != FLASH_BYTES) {
            fprintf(stderr, "error: flash file %s has %zu bytes, expected %u\n", path, n,
                    FLASH_BYTES);
            return NULL;
        }
    } else if (errno != ENOENT) {
        fprintf(stderr, "error: cannot open flash file %s: %s\n", path, strerror(errno));
        return NULL;
    }
    ihex_chunk_p chunks = NULL;
    int count = read_ihex_chunks(hex_path, &chunks);
    if (count <= 0) {
        fprintf(stderr, "error: cannot read bootloader image %s (apt install arduino-core-avr)\n",
                hex_path);
        return NULL;
    }
    for (int i = 0; i < count; i++) {
        if (chunks[i].baseaddr < BOOT_START || chunks[i].baseaddr + chunks[i].size > FLASH_BYTES) {
            fprintf(stderr, "error: %s has data at 0x%05x outside the boot section\n", hex_path,
                    chunks[i].baseaddr);
            free_ihex_chunks(chunks);
            return NULL;
        }
        memcpy(a->flash + chunks[i].baseaddr, chunks[i].data, chunks[i].size);
    }
    free_ihex_chunks(chunks);
    a->reset_pc = BOOT_START;
    a->pc = BOOT_START; /* avr_init() reset the core before reset_pc was set */
    no_poll_sleep(a);
    flash_path = path;
    flash_shadow = malloc(FLASH_BYTES);
    if (!flash_shadow || save_flash(a) != 0) {
        return NULL;
    }
    return a;
}

static double wall_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* Bootloader mode, every PACE_EVERY_CYCLES: keep simulated time from running ahead of the
 * wall clock inside the boot section, and save flash when the PC leaves it changed. */
static void boot_section_check(void)
{
    static double wall0;
    static uint64_t cycle0;
    int boot = avr->pc >= BOOT_START;
    if (boot && !in_boot) {
        wall0 = wall_seconds();
        cycle0 = avr->cycle;
    }
    if (boot) {
        double ahead = (double)(avr->cycle - cycle0) / MCU_HZ - (wall_seconds() - wall0);
        if (ahead > 0) {
            usleep((useconds_t)(ahead * 1e6));
        }
    } else if (in_boot && memcmp(flash_shadow, avr->flash, FLASH_BYTES) != 0) {
        save_flash(avr);
    }
    in_boot = boot;
}

/* The pty bridge between the host and UART0 (see the top of this file). */
DEFINE_FIFO(uint16_t, uart_fifo); /* the accessors of avr_uart.h's receive FIFO */

static struct {
    int master, slave; /* the slave stays open here, so a host that closes it causes no EIO */
    char name[64];
    avr_uart_t *uart;
    avr_irq_t *irq;
    uint8_t in[PTY_IN_BYTES]; /* read from the host, not yet in the UART's FIFO */
    size_t in_len, in_pos;
    uint8_t out[PTY_OUT_BYTES]; /* ring: from the UART, not yet written to the host */
    size_t out_head, out_len;
    uint64_t rx_bytes, tx_bytes, tx_dropped;
} host_link = {.master = -1, .slave = -1};

static void on_uart_output(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    host_link.tx_bytes++;
    if (host_link.out_len == PTY_OUT_BYTES) {
        host_link.tx_dropped++; /* nobody reads: the line's bytes are lost, as on a real port */
        return;
    }
    host_link.out[(host_link.out_head + host_link.out_len++) % PTY_OUT_BYTES] = (uint8_t)value;
}

static int open_link(avr_t *a)
{
    for (avr_io_t *io = a->io_port; io; io = io->next) {
        if (io->irq_ioctl_get == AVR_IOCTL_UART_GETIRQ('0')) {
            host_link.uart = (avr_uart_t *)io; /* avr_io_t is its first member */
        }
    }
    struct termios raw;
    if (!host_link.uart ||
        openpty(&host_link.master, &host_link.slave, host_link.name, NULL, NULL) != 0) {
        fprintf(stderr, "error: cannot open a pty for UART0: %s\n", strerror(errno));
        return -1;
    }
    if (tcgetattr(host_link.slave, &raw) == 0) {
        cfmakeraw(&raw); /* no echo or line editing before the host configures the port */
        tcsetattr(host_link.slave, TCSANOW, &raw);
    }
    fcntl(host_link.master, F_SETFL, fcntl(host_link.master, F_GETFL) | O_NONBLOCK);
    host_link.irq = avr_io_getirq(a, AVR_IOCTL_UART_GETIRQ('0'), 0);
    avr_irq_register_notify(host_link.irq + UART_IRQ_OUTPUT, on_uart_output, NULL);
    return 0;
}

/* Move bytes both ways; input only while the UART receives and its FIFO has room. */
static void pump_link(void)
{
    while (host_link.out_len) {
        size_t run = PTY_OUT_BYTES - host_link.out_head;
        ssize_t n = write(host_link.master, host_link.out + host_link.out_head,
                          run < host_link.out_len ? run : host_link.out_len);
        if (n <= 0) {
            break; /* the host's buffer is full (EAGAIN): keep the rest for the next pump */
        }
        host_link.out_head = (host_link.out_head + (size_t)n) % PTY_OUT_BYTES;
        host_link.out_len -= (size_t)n;
    }
    if (host_link.in_pos == host_link.in_len) {
        ssize_t n = read(host_link.master, host_link.in, sizeof host_link.in);
        host_link.in_pos = 0;
        host_link.in_len = n > 0 ? (size_t)n : 0;
    }
    /* Held while the receiver is off (a booting firmware), as simavr's XON/XOFF would. */
    while (host_link.in_pos < host_link.in_len && avr_regbit_get(avr, host_link.uart->rxen) &&
           !uart_fifo_isfull(&host_link.uart->input)) {
        avr_raise_irq(host_link.irq + UART_IRQ_INPUT, host_link.in[host_link.in_pos++]);
        host_link.rx_bytes++;
    }
}

/* After every instruction: count starts at the reset vector, and which were the watchdog's
 * (WDRF survives simavr's watchdog reset; the firmware clears MCUSR at boot). */
static void watch_boots(void)
{
    static int at_vector;
    int now = avr->pc == avr->reset_pc;
    if (now && !at_vector) {
        boots++;
        if (avr->data[MCUSR_DATA_ADDR] & MCUSR_WDRF) {
            watchdog_resets++;
        }
    }
    at_vector = now;
}

static void do_reset(void)
{
    avr_reset(avr); /* starts at reset_pc: 0x3E000 in bootloader mode */
    if (flash_path) {
        no_poll_sleep(avr);
    }
    avr->vcc = avr->avcc = avr->aref = VREF_MV;
    resets++;
    reset_now = 0;
}

/* One control command; writes the reply line into out. */
static void control_command(char *line, char *out, size_t cap)
{
    char *cmd = strtok(line, " \t\r\n");
    if (!cmd) {
        snprintf(out, cap, "error empty command\n");
        return;
    }
    if (strcmp(cmd, "mv") == 0) {
        uint32_t v[16];
        for (int i = 0; i < 16; i++) {
            char *tok = strtok(NULL, " \t\r\n");
            char *end;
            double d = tok ? strtod(tok, &end) : -1;
            if (!tok || *end || d < 0 || d > VREF_MV) {
                snprintf(out, cap, "error mv needs 16 values in 0..%u\n", VREF_MV);
                return;
            }
            v[i] = (uint32_t)(d + 0.5);
        }
        memcpy(mv_on, v, sizeof mv_on);
        memcpy(mv_off, v + 8, sizeof mv_off);
        snprintf(out, cap, "ok\n");
    } else if (strcmp(cmd, "noise") == 0) {
        char *seed = strtok(NULL, " \t\r\n"), *sigma = strtok(NULL, " \t\r\n");
        if (!seed || !sigma || atof(sigma) < 0) {
            snprintf(out, cap, "error noise needs SEED SIGMA_MV\n");
            return;
        }
        noise_state = strtoull(seed, NULL, 10) * 2 + 1;
        noise_sigma = atof(sigma);
        snprintf(out, cap, "ok\n");
    } else if (strcmp(cmd, "reset") == 0) {
        do_reset();
        snprintf(out, cap, "ok\n");
    } else if (strcmp(cmd, "reset-after-cycles") == 0 || strcmp(cmd, "reset-after-writes") == 0) {
        char *tok = strtok(NULL, " \t\r\n");
        long long n = tok ? atoll(tok) : 0;
        if (n <= 0 && !(n == 0 && tok && tok[0] == '0')) {
            snprintf(out, cap, "error %s needs a count\n", cmd);
            return;
        }
        if (n == 0 && strcmp(cmd, "reset-after-writes") == 0) {
            snprintf(out, cap, "error %s needs a positive count\n", cmd);
            return;
        }
        char *anchor = strtok(NULL, " \t\r\n");
        if (anchor && (cmd[12] != 'c' || strcmp(anchor, "next-write") != 0)) {
            snprintf(out, cap, "error %s takes a count%s\n", cmd,
                     cmd[12] == 'c' ? " and optionally next-write" : "");
            return;
        }
        if (cmd[12] == 'c' && anchor) {
            reset_cycles_after_write = (long)n;
        } else if (cmd[12] == 'c') {
            reset_at_cycle = avr->cycle + (uint64_t)n;
        } else {
            reset_after_writes = (long)n;
        }
        snprintf(out, cap, "ok\n");
    } else if (strcmp(cmd, "reset-cancel") == 0) {
        reset_at_cycle = 0;
        reset_after_writes = reset_cycles_after_write = -1;
        snprintf(out, cap, "ok\n");
    } else if (strcmp(cmd, "cycles") == 0) {
        snprintf(out, cap, "ok %llu\n", (unsigned long long)avr->cycle);
    } else if (strcmp(cmd, "stats") == 0) {
        snprintf(out, cap,
                 "ok conversions=%llu sets=%llu resets=%llu eeprom_writes=%llu cycles=%llu "
                 "boots=%llu watchdog_resets=%llu rx_bytes=%llu tx_bytes=%llu tx_dropped=%llu "
                 "write_cycle=%llu anchor_cycle=%llu\n",
                 (unsigned long long)conversions, (unsigned long long)led_toggles,
                 (unsigned long long)resets, (unsigned long long)eeprom_writes,
                 (unsigned long long)avr->cycle, (unsigned long long)boots,
                 (unsigned long long)watchdog_resets, (unsigned long long)host_link.rx_bytes,
                 (unsigned long long)host_link.tx_bytes, (unsigned long long)host_link.tx_dropped,
                 (unsigned long long)write_cycle, (unsigned long long)anchor_cycle);
    } else {
        snprintf(out, cap, "error unknown command %s\n", cmd);
    }
}

/* The host's driver keeps a connection open; a second client (make flash's reset, a test)
 * may connect beside it. */
#define CONTROL_CLIENTS 4
static int listen_fd = -1;
static struct {
    int fd; /* -1: free */
    char buf[LINE_MAX_BYTES];
    size_t len;
} clients[CONTROL_CLIENTS] = {{.fd = -1}, {.fd = -1}, {.fd = -1}, {.fd = -1}};

static int open_control(const char *path)
{
    struct sockaddr_un addr = {.sun_family = AF_UNIX};
    if (strlen(path) >= sizeof addr.sun_path) {
        fprintf(stderr, "error: control socket path too long: %s\n", path);
        return -1;
    }
    strcpy(addr.sun_path, path);
    unlink(path);
    listen_fd = socket(AF_UNIX, SOCK_STREAM, 0);
    if (listen_fd < 0 || bind(listen_fd, (struct sockaddr *)&addr, sizeof addr) != 0 ||
        listen(listen_fd, CONTROL_CLIENTS) != 0) {
        fprintf(stderr, "error: cannot listen on %s: %s\n", path, strerror(errno));
        return -1;
    }
    return 0;
}

static void drop_client(int i)
{
    close(clients[i].fd);
    clients[i].fd = -1;
}

/* Answer every whole line client i has sent. */
static void serve_client(int i)
{
    ssize_t n = read(clients[i].fd, clients[i].buf + clients[i].len,
                     sizeof clients[i].buf - 1 - clients[i].len);
    if (n <= 0) {
        drop_client(i);
        return;
    }
    clients[i].len += (size_t)n;
    char *nl;
    while ((nl = memchr(clients[i].buf, '\n', clients[i].len)) != NULL) {
        *nl = 0;
        char reply[256];
        control_command(clients[i].buf, reply, sizeof reply);
        if (write(clients[i].fd, reply, strlen(reply)) < 0) {
            drop_client(i);
            return;
        }
        size_t used = (size_t)(nl + 1 - clients[i].buf);
        memmove(clients[i].buf, nl + 1, clients[i].len - used);
        clients[i].len -= used;
    }
    if (clients[i].len == sizeof clients[i].buf - 1) {
        clients[i].len = 0; /* an over-long line: drop it */
    }
}

/* Serve whatever the hosts sent; never blocks the simulation. */
static void poll_control(void)
{
    if (listen_fd < 0) {
        return;
    }
    struct pollfd p[CONTROL_CLIENTS + 1];
    p[0] = (struct pollfd){.fd = listen_fd, .events = POLLIN};
    for (int i = 0; i < CONTROL_CLIENTS; i++) {
        p[i + 1] = (struct pollfd){.fd = clients[i].fd, .events = POLLIN};
    }
    if (poll(p, CONTROL_CLIENTS + 1, 0) <= 0) {
        return;
    }
    for (int i = 0; i < CONTROL_CLIENTS; i++) {
        if (clients[i].fd >= 0 && p[i + 1].revents) {
            serve_client(i);
        }
    }
    if (p[0].revents & POLLIN) {
        int fd = accept(listen_fd, NULL, NULL);
        for (int i = 0; i < CONTROL_CLIENTS && fd >= 0; i++) {
            if (clients[i].fd < 0) {
                clients[i].fd = fd;
                clients[i].len = 0;
                fd = -1;
            }
        }
        if (fd >= 0) {
            close(fd); /* all taken */
        }
    }
}

static int measure_rate(double seconds)
{
    static const uint32_t on[8] = {2000, 1500, 500, 0, 0, 0, 300, 1200};
    for (int i = 0; i < 8; i++) {
        mv_on[i] = on[i] + 100u;
        mv_off[i] = 100u;
    }
    uint64_t warmup = MCU_HZ / 10, end = warmup + (uint64_t)(seconds * MCU_HZ);
    uint64_t toggles_at_warmup = 0;
    int state = cpu_Running;
    while (state != cpu_Done && state != cpu_Crashed && avr->cycle < end) {
        state = avr_run(avr);
        if (avr->cycle >= warmup && !toggles_at_warmup) {
            toggles_at_warmup = led_toggles + 1; /* +1 keeps it non-zero */
        }
    }
    if (state == cpu_Crashed || state == cpu_Done) {
        fprintf(stderr, "error: the firmware stopped at pc=0x%05x\n", avr->pc);
        return 1;
    }
    uint64_t sets = led_toggles - (toggles_at_warmup - 1);
    printf("sets=%llu sim_seconds=%.3f achieved_hz=%.2f conversions=%llu\n",
           (unsigned long long)sets, seconds, sets / seconds, (unsigned long long)conversions);
    return 0;
}

int main(int argc, char **argv)
{
    const char *elf = NULL, *eeprom_file = NULL, *control = NULL;
    const char *boot_hex = NULL, *flash_file = NULL;
    double rate_seconds = 0;
    int bad = 0;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--bootloader") == 0 && i + 1 < argc) {
            boot_hex = argv[++i];
        } else if (strcmp(argv[i], "--flash") == 0 && i + 1 < argc) {
            flash_file = argv[++i];
        } else if (strcmp(argv[i], "--eeprom") == 0 && i + 1 < argc) {
            eeprom_file = argv[++i];
        } else if (strcmp(argv[i], "--control") == 0 && i + 1 < argc) {
            control = argv[++i];
        } else if (strcmp(argv[i], "--measure-rate") == 0 && i + 1 < argc) {
            rate_seconds = atof(argv[++i]);
        } else if (!elf && argv[i][0] != '-') {
            elf = argv[i];
        } else {
            bad = 1;
        }
    }
    int boot_mode = boot_hex || flash_file;
    if (bad || (boot_mode ? (elf || !boot_hex || !flash_file || rate_seconds > 0) : !elf)) {
        fprintf(stderr,
                "usage: %s FIRMWARE.elf [--eeprom FILE] [--control SOCKET] "
                "[--measure-rate SECONDS]\n"
                "       %s --bootloader BOOT.hex --flash FILE [--eeprom FILE] [--control SOCKET]\n",
                argv[0], argv[0]);
        return 2;
    }
    /* simavr prints its own messages on stdout; keep stdout for the port line alone. */
    fflush(stdout);
    int saved_stdout = dup(STDOUT_FILENO);
    dup2(STDERR_FILENO, STDOUT_FILENO);

    avr = boot_mode ? load_bootloader_board(boot_hex, flash_file) : load_board(elf);
    if (!avr || load_eeprom(eeprom_file) != 0) {
        return 1;
    }
    adc_irqs = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, 0);
    avr_irq_register_notify(adc_irqs + ADC_IRQ_OUT_TRIGGER, on_adc_trigger, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 7), on_led, NULL);
    avr_register_io_write(avr, EECR_DATA_ADDR, on_eecr_write, NULL);

    if (rate_seconds > 0) {
        fflush(stdout);
        dup2(saved_stdout, STDOUT_FILENO);
        return measure_rate(rate_seconds);
    }
    if (control && open_control(control) != 0) {
        return 1;
    }
    if (open_link(avr) != 0) {
        return 1;
    }
    fflush(stdout);
    dup2(saved_stdout, STDOUT_FILENO);
    close(saved_stdout);
    printf("port: %s\n", host_link.name);
    fflush(stdout);
    pid_t parent = getppid();

    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    int state = cpu_Running;
    uint32_t since_poll = 0;
    uint64_t paced_at = 0, pumped_at = 0;
    while (!stop_requested && state != cpu_Done && state != cpu_Crashed) {
        watch_boots();
        state = avr_run(avr);
        if (avr->cycle - pumped_at >= PTY_POLL_CYCLES) {
            pumped_at = avr->cycle;
            pump_link();
        }
        if (flash_path && avr->cycle - paced_at >= PACE_EVERY_CYCLES) {
            paced_at = avr->cycle;
            boot_section_check();
        }
        if (reset_now || (reset_at_cycle && avr->cycle >= reset_at_cycle)) {
            reset_at_cycle = 0;
            do_reset();
            state = cpu_Running;
        }
        if (++since_poll >= POLL_EVERY) {
            since_poll = 0;
            poll_control();
            if (getppid() != parent) {
                stop_requested = 1; /* orphaned: whoever started the board is gone */
            }
        }
    }
    if (control) {
        unlink(control);
    }
    if (flash_path && memcmp(flash_shadow, avr->flash, FLASH_BYTES) != 0 && save_flash(avr) != 0) {
        return 1;
    }
    if (state == cpu_Crashed) {
        fprintf(stderr, "error: the firmware crashed at pc=0x%05x\n", avr->pc);
        return 1;
    }
    return 0;
}
