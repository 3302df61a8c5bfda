/*
 * Virtual Mona board: the real firmware ELF in simavr with UART0 on a pty.
 *
 *   virtual_board FIRMWARE.elf
 *
 * The first line on stdout is "port: /dev/pts/N"; simavr's own chatter goes to stderr.
 * The board runs until the MCU stops or the process gets SIGINT/SIGTERM.
 */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <sim_avr.h>
#include <sim_elf.h>
#include <uart_pty.h>

#define MCU_NAME "atmega2560"
#define MCU_HZ 16000000UL

static volatile sig_atomic_t stop_requested;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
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
    avr_t *avr = avr_make_mcu_by_name(MCU_NAME);
    if (!avr) {
        fprintf(stderr, "error: this simavr has no %s core\n", MCU_NAME);
        return NULL;
    }
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    avr->frequency = MCU_HZ;
    return avr;
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s FIRMWARE.elf\n", argv[0]);
        return 2;
    }
    /* simavr prints its own messages on stdout; keep stdout for the port line alone. */
    fflush(stdout);
    int saved_stdout = dup(STDOUT_FILENO);
    dup2(STDERR_FILENO, STDOUT_FILENO);

    avr_t *avr = load_board(argv[1]);
    if (!avr) {
        return 1;
    }
    static uart_pty_t pty;
    uart_pty_init(avr, &pty);
    uart_pty_connect(&pty, '0');

    fflush(stdout);
    dup2(saved_stdout, STDOUT_FILENO);
    close(saved_stdout);
    printf("port: %s\n", pty.pty.slavename);
    fflush(stdout);

    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    int state = cpu_Running;
    while (!stop_requested && state != cpu_Done && state != cpu_Crashed) {
        state = avr_run(avr);
    }
    uart_pty_stop(&pty);
    if (state == cpu_Crashed) {
        fprintf(stderr, "error: the firmware crashed at pc=0x%05x\n", avr->pc);
        return 1;
    }
    return 0;
}
