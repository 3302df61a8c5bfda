/*
 * Runs an ELF in simavr (ATmega2560, 16 MHz) and copies what it sends on UART0 to stdout,
 * until it sleeps with interrupts off. For test/kernel_vectors.c (make -C firmware-avr
 * avr-vectors).
 *
 *   uart_runner PROGRAM.elf
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>

#define CYCLE_LIMIT 2000000000ull /* 125 s of AVR time: the vector check needs about 1 s */

static FILE *uart_out;

static void on_byte(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    putc((int)(value & 0xFFu), uart_out);
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s PROGRAM.elf\n", argv[0]);
        return 2;
    }
    /* simavr prints its own messages on stdout: those go to stderr, the UART to stdout */
    uart_out = fdopen(dup(STDOUT_FILENO), "w");
    if (!uart_out || dup2(STDERR_FILENO, STDOUT_FILENO) < 0) {
        perror("uart_runner");
        return 1;
    }
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(argv[1], &fw) != 0) {
        fprintf(stderr, "error: cannot read %s: build it with make -C firmware-avr avr-vectors\n",
                argv[1]);
        return 1;
    }
    avr_t *avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) {
        fprintf(stderr, "error: this simavr has no atmega2560 core\n");
        return 1;
    }
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    avr->frequency = 16000000;
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~AVR_UART_FLAG_STDIO; /* the bytes go to stdout once, from on_byte */
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_byte, NULL);
    int state = cpu_Running;
    while (state != cpu_Done && state != cpu_Crashed && avr->cycle < CYCLE_LIMIT) {
        state = avr_run(avr);
    }
    fflush(uart_out);
    if (state != cpu_Done) {
        fprintf(stderr, "error: %s did not finish (state %d at cycle %llu)\n", argv[1], state,
                (unsigned long long)avr->cycle);
        return 1;
    }
    return 0;
}
