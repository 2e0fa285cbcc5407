/* shim.c: the harness's one contact with libsimavr. It owns the simulated
 * ATmega328P and everything that must happen at an exact simulated cycle:
 * counting STEP edges with the DIR lines of the 74HC595, feeding received
 * bytes into the UART at the baud's pace (through a model of the USART's
 * two-byte receive FIFO and shift register, with its overrun), the echo on
 * the capture pin, input
 * pins held against the firmware's own pull-ups, and the worst-case cycles
 * of each interrupt. The Rust side (src/sim.rs) sees plain functions and
 * numbers: avr_t is a large struct whose layout depends on simavr's build
 * options, so it never crosses the FFI boundary. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <avr_adc.h>
#include <avr_extint.h>
#include <avr_ioport.h>
#include <avr_timer.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>

/* ATmega328P data-space addresses (datasheet, "Register Summary"). */
#define R_PINB 0x23
#define R_PIND 0x29
#define R_DDRD 0x2A
#define R_PORTD 0x2B
#define R_MCUSR 0x54
#define R_TIMSK1 0x6F
#define R_OCR1AL 0x88
#define R_OCR1AH 0x89
#define R_UCSR0A 0xC0
#define R_UCSR0B 0xC1
#define R_UBRR0L 0xC4
#define R_UBRR0H 0xC5
#define OCIE1A 1
#define UDRIE0 5
#define U2X0 1
#define DOR0 3
#define EXTRF 1

/* Events hil_run() returns (bits). */
enum {
    EV_STEP = 1,   /* motors stepped: read hil_counters() */
    EV_TX = 2,     /* bytes sent: hil_take_tx() */
    EV_BURST = 4,  /* an ultrasonic burst began: hil_burst_cycle() */
    EV_RESET = 8,  /* the MCU restarted (watchdog, pin, jump to 0) */
    EV_IDLE = 16,  /* asleep, nothing to send, receive or time: only the host can wake it */
    EV_CRASH = 32, /* simavr stopped the core */
    EV_LIMIT = 64, /* the cycle budget ran out */
};

#define NVEC 26
#define RETI 0x9518

typedef struct hil {
    avr_t *avr;
    uint32_t events;
    int64_t counters[6];  /* motor positions: every STEP edge with the drivers on */
    uint8_t frozen;       /* motors that stall: their STEP edges move nothing */
    uint8_t step_level;   /* PC0..PC5 as last seen */
    uint8_t ser, sr, dirs; /* 74HC595: SER level, shift register, latched outputs */
    uint8_t srclk, rclk;
    uint8_t tx[4096];
    uint32_t tx_len;
    uint8_t rx[4096];
    uint32_t rx_head, rx_len;
    int feeding;
    /* The USART's receiver as the ATmega328P has it: a two-level FIFO
     * (fifo[0] is UDR0, handed to simavr's UART, whose own 64-byte FIFO
     * holds only that one) and the shift register. A frame that completes
     * while both FIFO levels and the shift register are full overwrites the
     * shift register (that frame is lost) and flags DOR0 on the frame that
     * next moves into the FIFO. */
    avr_uart_t *uart;
    uint8_t fifo[2], fifo_dor[2], fifo_stop[2];
    uint8_t fifo_n;        /* frames in the FIFO */
    uint8_t sr_full, sr_byte, sr_dor, sr_stop;
    uint8_t in_udr;        /* fifo[0] is in simavr's UART, not yet read */
    uint8_t read_seen;     /* simavr's XON: the firmware read UDR0 */
    uint64_t overruns;     /* frames lost to an overrun */
    uint64_t last_toggle, burst_cycle;
    int echo_pending;
    uint8_t in_b, in_d; /* levels the harness drives on PB0..PB4 and PD2 */
    /* Interrupt timing: vector being served, since when, worst case each. */
    int isr_vec;
    uint64_t isr_start;
    uint32_t isr_max[NVEC];
    uint64_t isr_count[NVEC];
    /* M1's step intervals within motions (cycles), for the rate measurement. */
    uint64_t last_edge;
    uint32_t edge_min, edge_max;
    uint64_t edge_first, edge_count; /* for the mean interval */
    uint64_t resets;
    uint64_t runs, sleeping_runs; /* avr_run calls, for the speed report */
    /* The drivers' timing: each STEP pin's last rising and falling edge,
     * the shortest high and low time seen, and the shortest time from a
     * DIR latch (RCLK) to the next STEP edge (the DIR set-up time). */
    uint64_t rise_at[6], fall_at[6], latch_at, last_write;
    uint32_t high_min, low_min, setup_min;
    /* STOP latency: from the receive interrupt of a STOP line's last byte
     * (or the emergency-stop input opening) to the step timer's interrupt
     * being switched off, with the step period then and the ticks between. */
    uint8_t line[48];
    uint32_t line_n;
    int stop_line_fed;     /* a STOP line's newline was fed; its receive interrupt not yet seen */
    uint64_t stop_from;    /* armed: the cycle it counts from (0: not) */
    uint32_t stop_period;  /* the step period when it was armed, cycles */
    uint32_t stop_ticks, stop_last_tick;
    uint64_t stops, stop_lat_max, stop_ticks_max;
    uint32_t stop_permille_max;
} hil_t;

static void drive_inputs(hil_t *h) {
    avr_t *avr = h->avr;
    /* As external levels, so the firmware's pull-ups do not override them
     * on every PORT write (simavr models an internal pull-up as a 1). */
    avr_ioport_external_t eb = {.name = 'B', .mask = 0x1F, .value = h->in_b};
    avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('B'), &eb);
    avr_ioport_external_t ed = {.name = 'D', .mask = 0x04, .value = h->in_d};
    avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('D'), &ed);
    for (int i = 0; i < 5; i++)
        avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), i), (h->in_b >> i) & 1);
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2), (h->in_d >> 2) & 1);
    /* A reset clears the PIN registers but not the (filtered) IRQ values. */
    avr->data[R_PINB] = (avr->data[R_PINB] & ~0x1F) | h->in_b;
    avr->data[R_PIND] = (avr->data[R_PIND] & ~0x04) | h->in_d;
}

static void on_step(struct avr_irq_t *irq, uint32_t value, void *param) {
    hil_t *h = param;
    uint8_t bit = 1 << irq->irq;
    uint8_t was = h->step_level & bit;
    h->step_level = value ? (h->step_level | bit) : (h->step_level & ~bit);
    avr_t *avr = h->avr;
    int p = irq->irq;
    if (was && !value) {
        uint64_t hi = avr->cycle - h->rise_at[p];
        if (hi < h->high_min)
            h->high_min = (uint32_t)hi;
        h->fall_at[p] = avr->cycle;
    }
    if (was || !value)
        return;
    if (h->fall_at[p] && avr->cycle - h->fall_at[p] < 1600000 && avr->cycle - h->fall_at[p] < h->low_min)
        h->low_min = (uint32_t)(avr->cycle - h->fall_at[p]);
    h->rise_at[p] = avr->cycle;
    if (h->latch_at > h->last_write && avr->cycle - h->latch_at < h->setup_min)
        h->setup_min = (uint32_t)(avr->cycle - h->latch_at);
    if (h->last_write != avr->cycle) {
        h->last_write = avr->cycle;
        if (h->stop_from)
            h->stop_ticks++;
    }
    /* /ENABLE is pulled up: the drivers move only while it is driven low. */
    int enabled = (avr->data[R_DDRD] & 0x80) && !(avr->data[R_PORTD] & 0x80);
    if (!enabled)
        return;
    int m = irq->irq;
    if ((h->frozen >> m) & 1)
        return;
    h->counters[m] += (h->dirs >> m) & 1 ? 1 : -1;
    if (m == 0) {
        if (!h->edge_count++)
            h->edge_first = avr->cycle;
        uint64_t d = avr->cycle - h->last_edge;
        /* Gaps over 0.1 s are between motions, not within one. */
        if (h->last_edge && d < 1600000) {
            if (d < h->edge_min)
                h->edge_min = (uint32_t)d;
            if (d > h->edge_max)
                h->edge_max = (uint32_t)d;
        }
        h->last_edge = avr->cycle;
    }
    h->events |= EV_STEP;
}

/* The 74HC595 on PD4 (SER), PD5 (SRCLK), PD6 (RCLK): shift on SRCLK's
 * rising edge, copy to the outputs on RCLK's. Q0…Q5 are M1…M6's DIR. */
static void on_portd(struct avr_irq_t *irq, uint32_t value, void *param) {
    hil_t *h = param;
    switch (irq->irq) {
    case 4:
        h->ser = value & 1;
        break;
    case 5:
        if (value && !h->srclk)
            h->sr = (uint8_t)(h->sr << 1) | h->ser;
        h->srclk = value & 1;
        break;
    case 6:
        if (value && !h->rclk) {
            h->dirs = h->sr;
            h->latch_at = h->avr->cycle;
        }
        h->rclk = value & 1;
        break;
    }
}

static void on_tx(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    hil_t *h = param;
    if (h->tx_len < sizeof h->tx)
        h->tx[h->tx_len++] = (uint8_t)value;
    h->events |= EV_TX;
}

/* simavr raises XON whenever its receive FIFO is empty after a read (of
 * UDR0, or of UCSR0A while nothing waits): with a byte handed over, the
 * firmware has read it. Acted on after the instruction (hil_run), not
 * inside simavr's read. */
static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    hil_t *h = param;
    if (value && h->in_udr)
        h->read_seen = 1;
}

/* OC2B toggles at 40 kHz during a burst: the first toggle after a quiet
 * millisecond is a burst's start. */
static void on_burst(struct avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)value;
    hil_t *h = param;
    uint64_t now = h->avr->cycle;
    if (!h->last_toggle || now - h->last_toggle > 16000) {
        h->burst_cycle = now;
        h->events |= EV_BURST;
    }
    h->last_toggle = now;
}

/* A fed line that is a STOP (`N STOP` with or without its `*CRC`) while
 * the step timer runs arms the latency measurement at its last byte. */
static int track_line(hil_t *h, uint8_t b) {
    if (b != '\n') {
        if (h->line_n < sizeof h->line)
            h->line[h->line_n] = b;
        h->line_n++;
        return 0;
    }
    uint32_t n = h->line_n < sizeof h->line ? h->line_n : 0;
    h->line_n = 0;
    uint32_t k = 0;
    while (k < n && h->line[k] >= '0' && h->line[k] <= '9')
        k++;
    return k && k + 5 <= n && !memcmp(h->line + k, " STOP", 5) &&
           (k + 5 == n || h->line[k + 5] == '*' || h->line[k + 5] == '\r');
}

static void stop_arm(hil_t *h) {
    avr_t *avr = h->avr;
    h->stop_from = avr->cycle;
    h->stop_period = ((uint32_t)(avr->data[R_OCR1AL] | (avr->data[R_OCR1AH] << 8)) + 1) * 8;
    h->stop_ticks = 0;
}

static uint32_t cycles_per_byte(avr_t *avr) {
    uint32_t ubrr = avr->data[R_UBRR0L] | (avr->data[R_UBRR0H] << 8);
    uint32_t per_bit = (ubrr + 1) * ((avr->data[R_UCSR0A] & (1 << U2X0)) ? 8 : 16);
    return per_bit * 10; /* 8N1: start, eight data bits, stop */
}

/* fifo[0] into UDR0: simavr's UART takes it and raises RXC at once (its
 * own pacing, 11 bit times a byte counting a parity bit, is the line's
 * job here, so it is set to one cycle while the byte goes in). */
static void to_udr(hil_t *h) {
    avr_t *avr = h->avr;
    avr_cycle_count_t cpb = h->uart ? h->uart->cycles_per_byte : 0;
    if (h->uart)
        h->uart->cycles_per_byte = 1;
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), h->fifo[0]);
    if (h->uart)
        h->uart->cycles_per_byte = cpb;
    /* DOR0 is read with the frame (UCSR0A before UDR0), so it is set after
     * simavr's input, which clears it. */
    if (h->fifo_dor[0])
        avr->data[R_UCSR0A] |= 1 << DOR0;
    else
        avr->data[R_UCSR0A] &= ~(1 << DOR0);
    /* The STOP latency counts from this byte's receive interrupt. */
    if (h->fifo_stop[0] && (avr->data[R_TIMSK1] & (1 << OCIE1A)))
        h->stop_line_fed = 1;
    h->in_udr = 1;
}

static void fifo_push(hil_t *h, uint8_t b, uint8_t dor, uint8_t stop) {
    h->fifo[h->fifo_n] = b;
    h->fifo_dor[h->fifo_n] = dor;
    h->fifo_stop[h->fifo_n] = stop;
    if (h->fifo_n++ == 0)
        to_udr(h);
}

/* The firmware read UDR0: the next frame moves up, the shift register's
 * into the FIFO. */
static void udr_read(hil_t *h) {
    h->read_seen = 0;
    h->in_udr = 0;
    if (!h->fifo_n)
        return;
    h->fifo_n--;
    h->fifo[0] = h->fifo[1];
    h->fifo_dor[0] = h->fifo_dor[1];
    h->fifo_stop[0] = h->fifo_stop[1];
    if (h->sr_full) {
        h->sr_full = 0;
        h->fifo[h->fifo_n] = h->sr_byte;
        h->fifo_dor[h->fifo_n] = h->sr_dor;
        h->fifo_stop[h->fifo_n] = h->sr_stop;
        h->fifo_n++;
    }
    if (h->fifo_n)
        to_udr(h);
    else
        h->avr->data[R_UCSR0A] &= ~(1 << DOR0);
}

/* One frame's stop bit every 10 bit times while the host has bytes,
 * whether or not the firmware has read the ones before. */
static avr_cycle_count_t feed(avr_t *avr, avr_cycle_count_t when, void *param) {
    hil_t *h = param;
    if (!h->rx_len) {
        h->feeding = 0;
        return 0;
    }
    uint8_t b = h->rx[h->rx_head];
    h->rx_head = (h->rx_head + 1) % sizeof h->rx;
    h->rx_len--;
    uint8_t stop = (uint8_t)track_line(h, b);
    if (h->fifo_n < 2) {
        fifo_push(h, b, 0, stop);
    } else if (!h->sr_full) {
        h->sr_full = 1;
        h->sr_byte = b;
        h->sr_dor = 0;
        h->sr_stop = stop;
    } else {
        /* Overrun: the frame waiting in the shift register is lost. */
        h->overruns++;
        h->sr_byte = b;
        h->sr_dor = 1;
        h->sr_stop = stop;
    }
    return when + cycles_per_byte(avr);
}

static avr_cycle_count_t echo_off(avr_t *avr, avr_cycle_count_t when, void *param) {
    (void)avr;
    (void)when;
    hil_t *h = param;
    h->in_b &= ~1;
    drive_inputs(h);
    h->echo_pending = 0;
    return 0;
}

static avr_cycle_count_t echo_on(avr_t *avr, avr_cycle_count_t when, void *param) {
    (void)when;
    hil_t *h = param;
    h->in_b |= 1;
    drive_inputs(h);
    /* A 100 µs pulse: only its rising edge is captured. */
    avr_cycle_timer_register_usec(avr, 100, echo_off, h);
    return 0;
}

static void connect(hil_t *h) {
    avr_t *avr = h->avr;
    for (int i = 0; i < 6; i++)
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), i), on_step, h);
    for (int i = 4; i <= 6; i++)
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), i), on_portd, h);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_tx, h);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), on_xon, h);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_TIMER_GETIRQ('2'), TIMER_IRQ_OUT_COMP + 1),
                            on_burst, h);
}

/* After any reset: simavr has cancelled every cycle timer and cleared the
 * I/O registers; the world outside the chip is as it was. */
static void after_reset(hil_t *h) {
    h->resets++;
    h->feeding = 0;
    h->fifo_n = h->sr_full = h->in_udr = h->read_seen = 0;
    h->echo_pending = 0;
    h->isr_vec = -1;
    /* simavr polls a low-level INT0/INT1 every cycle while the pin is low
     * (the reset value of EICRA asks for that), which slows the simulation
     * tenfold; the firmware uses INT0 on any change and INT1 not at all. */
    avr_extint_set_strict_lvl_trig(h->avr, 0, 0);
    avr_extint_set_strict_lvl_trig(h->avr, 1, 0);
    uint32_t flags = 0; /* no console echo of UART lines, no sleeping in polls */
    avr_ioctl(h->avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    drive_inputs(h);
    if (h->rx_len) {
        h->feeding = 1;
        avr_cycle_timer_register(h->avr, cycles_per_byte(h->avr), feed, h);
    }
}

/* simavr's default sleeps in real time while the core sleeps; the harness
 * runs as fast as it can and stops time itself when the board is idle. */
static void no_sleep(avr_t *avr, avr_cycle_count_t how_long) {
    (void)avr;
    (void)how_long;
}

hil_t *hil_new(const char *elf, uint32_t temp_mv, char *err, size_t errlen) {
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0) {
        snprintf(err, errlen, "cannot read the firmware image %s", elf);
        return NULL;
    }
    avr_t *avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        snprintf(err, errlen, "this simavr has no atmega328p");
        return NULL;
    }
    avr->log = 0;
    avr_init(avr);
    avr->frequency = 16000000;
    avr_load_firmware(avr, &fw);
    avr->frequency = 16000000; /* the image may not say; the board runs at 16 MHz */
    avr->sleep = no_sleep;
    hil_t *h = calloc(1, sizeof *h);
    if (!h) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    h->avr = avr;
    for (avr_io_t *io = avr->io_port; io; io = io->next)
        if (!strcmp(io->kind, "uart") && ((avr_uart_t *)io)->name == '0')
            h->uart = (avr_uart_t *)io;
    h->edge_min = UINT32_MAX;
    h->high_min = h->low_min = h->setup_min = UINT32_MAX;
    /* Idle levels: beams clear (low), switches open (high), e-stop closed (low). */
    h->in_b = 0x18;
    h->in_d = 0;
    connect(h);
    after_reset(h);
    h->resets = 0;
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_TEMP), temp_mv);
    return h;
}

void hil_free(hil_t *h) {
    if (!h)
        return;
    avr_terminate(h->avr);
    free(h->avr);
    free(h);
}

uint32_t hil_run(hil_t *h, uint64_t budget) {
    avr_t *avr = h->avr;
    uint64_t end = avr->cycle + budget;
    h->events = 0;
    while (!h->events) {
        avr_flashaddr_t pc = avr->pc;
        if (h->isr_vec < 0 && pc < NVEC * 4 && pc != 0 && (pc & 3) == 0) {
            h->isr_vec = (int)(pc / 4);
            h->isr_start = avr->cycle;
            if (h->isr_vec == 18 && h->stop_line_fed) {
                h->stop_line_fed = 0;
                if (!h->stop_from)
                    stop_arm(h);
            }
        }
        uint16_t op = avr->flash[pc] | (avr->flash[pc + 1] << 8);
        int state = avr_run(avr);
        h->runs++;
        if (state == cpu_Sleeping)
            h->sleeping_runs++;
        if (state == cpu_Done || state == cpu_Crashed) {
            h->events |= EV_CRASH;
            break;
        }
        if (h->isr_vec >= 0 && op == RETI) {
            uint32_t d = (uint32_t)(avr->cycle - h->isr_start);
            if (d > h->isr_max[h->isr_vec])
                h->isr_max[h->isr_vec] = d;
            h->isr_count[h->isr_vec]++;
            h->isr_vec = -1;
        }
        if (h->stop_from && !(avr->data[R_TIMSK1] & (1 << OCIE1A))) {
            uint64_t lat = avr->cycle - h->stop_from;
            h->stops++;
            if (lat > h->stop_lat_max)
                h->stop_lat_max = lat;
            uint32_t pm = (uint32_t)(lat * 1000 / h->stop_period);
            if (pm > h->stop_permille_max)
                h->stop_permille_max = pm;
            if (h->stop_ticks > h->stop_ticks_max)
                h->stop_ticks_max = h->stop_ticks;
            h->stop_from = 0;
        }
        if (h->read_seen)
            udr_read(h);
        if (avr->pc == 0) {
            after_reset(h);
            h->events |= EV_RESET;
        }
        if (state == cpu_Sleeping && !(avr->data[R_TIMSK1] & (1 << OCIE1A)) &&
            !(avr->data[R_UCSR0B] & (1 << UDRIE0)) && !h->rx_len && !h->fifo_n && !h->sr_full &&
            !h->echo_pending)
            h->events |= EV_IDLE;
        if (avr->cycle >= end)
            h->events |= EV_LIMIT;
    }
    return h->events;
}

uint64_t hil_cycle(const hil_t *h) {
    return h->avr->cycle;
}

void hil_counters(const hil_t *h, int64_t out[6]) {
    memcpy(out, h->counters, sizeof h->counters);
}

uint32_t hil_take_tx(hil_t *h, uint8_t *buf, uint32_t cap) {
    uint32_t n = h->tx_len < cap ? h->tx_len : cap;
    memcpy(buf, h->tx, n);
    memmove(h->tx, h->tx + n, h->tx_len - n);
    h->tx_len -= n;
    return n;
}

/* Queue bytes from the host; returns how many fitted. */
uint32_t hil_push_rx(hil_t *h, const uint8_t *buf, uint32_t n) {
    uint32_t k = 0;
    for (; k < n && h->rx_len < sizeof h->rx; k++) {
        h->rx[(h->rx_head + h->rx_len) % sizeof h->rx] = buf[k];
        h->rx_len++;
    }
    if (h->rx_len && !h->feeding) {
        h->feeding = 1;
        avr_cycle_timer_register(h->avr, cycles_per_byte(h->avr), feed, h);
    }
    return k;
}

/* Sensor levels as the protocol's bits (1 upper blocked, 2 lower blocked,
 * 4 left closed, 8 right closed) and the emergency stop (1: open). */
void hil_set_inputs(hil_t *h, uint8_t bits, uint8_t estop_open) {
    uint8_t b = (uint8_t)(((bits & 3) | ((~bits) & 0x0C)) << 1); /* switches are active low */
    h->in_b = (h->in_b & 1) | b;
    uint8_t d = estop_open ? 0x04 : 0;
    if (d && !h->in_d && (h->avr->data[R_TIMSK1] & (1 << OCIE1A)) && !h->stop_from)
        stop_arm(h);
    h->in_d = d;
    drive_inputs(h);
}

uint64_t hil_burst_cycle(const hil_t *h) {
    return h->burst_cycle;
}

/* The echo's rising edge on ICP1 at an absolute cycle (in the future). */
void hil_echo_at(hil_t *h, uint64_t cycle) {
    uint64_t now = h->avr->cycle;
    h->echo_pending = 1;
    avr_cycle_timer_register(h->avr, cycle > now ? cycle - now : 1, echo_on, h);
}

/* The reset button: a restart with EXTRF set, as the real pin gives. */
void hil_reset_pin(hil_t *h) {
    avr_reset(h->avr);
    h->avr->data[R_MCUSR] |= 1 << EXTRF;
    after_reset(h);
}

uint32_t hil_isr_max(const hil_t *h, uint32_t vec, uint64_t *count) {
    if (vec >= NVEC)
        return 0;
    *count = h->isr_count[vec];
    return h->isr_max[vec];
}

void hil_step_intervals(const hil_t *h, uint32_t *min, uint32_t *max, uint64_t *span, uint64_t *edges) {
    *min = h->edge_min == UINT32_MAX ? 0 : h->edge_min;
    *max = h->edge_max;
    *span = h->edge_count ? h->last_edge - h->edge_first : 0;
    *edges = h->edge_count;
}

uint64_t hil_resets(const hil_t *h) {
    return h->resets;
}

void hil_runs(const hil_t *h, uint64_t *runs, uint64_t *sleeping) {
    *runs = h->runs;
    *sleeping = h->sleeping_runs;
}

/* The drivers' timing (shortest STEP high, STEP low, DIR set-up to a STEP
 * edge, in cycles; 0 when never seen) and the STOP latencies (how many,
 * the longest in cycles, the longest in thousandths of a step period, the
 * most ticks made meanwhile). */
void hil_timing(const hil_t *h, uint64_t out[7]) {
    out[0] = h->high_min == UINT32_MAX ? 0 : h->high_min;
    out[1] = h->low_min == UINT32_MAX ? 0 : h->low_min;
    out[2] = h->setup_min == UINT32_MAX ? 0 : h->setup_min;
    out[3] = h->stops;
    out[4] = h->stop_lat_max;
    out[5] = h->stop_permille_max;
    out[6] = h->stop_ticks_max;
}

/* The homing switch chain on ADC6 (docs/firmware.md, "Homing"): high (5 V)
 * while any switch is pressed. */
void hil_set_switch(hil_t *h, uint8_t pressed) {
    avr_raise_irq(avr_io_getirq(h->avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC6), pressed ? 5000 : 0);
}

/* Where the motors stand (a start the firmware does not know), and the
 * motors whose STEP edges move nothing (a stall). */
void hil_set_counters(hil_t *h, const int64_t c[6]) {
    memcpy(h->counters, c, sizeof h->counters);
}

void hil_freeze(hil_t *h, uint8_t mask) {
    h->frozen = mask;
}

/* 1 while the step timer's interrupt is on (a motion runs). */
uint8_t hil_stepping(const hil_t *h) {
    return (h->avr->data[R_TIMSK1] & (1 << OCIE1A)) != 0;
}

/* Frames lost to receive overruns (the USART's DOR0). */
uint64_t hil_overruns(const hil_t *h) {
    return h->overruns;
}
