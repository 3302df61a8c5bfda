/*
 * Cycle counter for bench/kernel_cycles.c: runs the ELF in simavr at 16 MHz and turns the
 * PORTA marks into cycles per call.
 *
 *   bench_runner BENCH.elf
 *
 * Prints one line per mark: "mark=N calls=C mean_cycles=M max_cycles=X" with the cost of an
 * empty mark pair already subtracted.
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <avr_ioport.h>
#include <sim_avr.h>
#include <sim_elf.h>

#define MARKS 8
#define MARK_EMPTY 4
#define CYCLE_LIMIT 400000000ull /* 25 s of AVR time: the bench needs about 1 s */

static struct {
    uint64_t calls, total, max;
} stats[MARKS];
static uint8_t current;
static avr_cycle_count_t started;
static avr_t *avr;

static void on_port(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (current && current < MARKS) {
        uint64_t n = avr->cycle - started;
        stats[current].calls++;
        stats[current].total += n;
        if (n > stats[current].max) {
            stats[current].max = n;
        }
    }
    current = (uint8_t)value;
    started = avr->cycle;
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s BENCH.elf\n", argv[0]);
        return 2;
    }
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(argv[1], &fw) != 0) {
        fprintf(stderr, "error: cannot read %s: build it with make -C firmware-avr bench\n",
                argv[1]);
        return 1;
    }
    avr = avr_make_mcu_by_name("atmega2560");
    if (!avr) {
        fprintf(stderr, "error: this simavr has no atmega2560 core\n");
        return 1;
    }
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    avr->frequency = 16000000;
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('A'), IOPORT_IRQ_PIN_ALL),
                            on_port, NULL);
    int state = cpu_Running;
    while (state != cpu_Done && state != cpu_Crashed && avr->cycle < CYCLE_LIMIT) {
        state = avr_run(avr);
    }
    if (state != cpu_Done) {
        fprintf(stderr, "error: the bench did not finish (state %d at cycle %llu)\n", state,
                (unsigned long long)avr->cycle);
        return 1;
    }
    double overhead =
        stats[MARK_EMPTY].calls ? (double)stats[MARK_EMPTY].total / stats[MARK_EMPTY].calls : 0;
    for (int mark = 1; mark < MARKS; mark++) {
        if (mark == MARK_EMPTY || !stats[mark].calls) {
            continue;
        }
        printf("mark=%d calls=%llu mean_cycles=%.1f max_cycles=%.0f\n", mark,
               (unsigned long long)stats[mark].calls,
               (double)stats[mark].total / stats[mark].calls - overhead,
               (double)stats[mark].max - overhead);
    }
    return 0;
}
