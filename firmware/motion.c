/* motion.c: the step interrupt and everything that shares Timer1 with it.
 *
 * One Timer1 compare-A interrupt is one interpolation tick (GRBL's way: the
 * interrupt, not the main loop, owns the step pulses, so the line never
 * disturbs their timing). Each tick first samples the sensors, so the stop
 * condition is tested on the pose after the previous tick, before the next
 * edge: a guarded motion ends at the exact motor step the host's simulator
 * stops at. The interpolation is the protocol's round(m·t/n) done with one
 * 16-bit compare per motor (docs/firmware.md, "Motion"). Version 2 queues
 * motions: the next one waits prepared in a second bank and starts in the
 * interrupt that ends the one before, one step period after its last step. */
#include "motion.h"
#include "board.h"
#include <avr/interrupt.h>
#include <avr/wdt.h>
#include <util/atomic.h>

/* Shortest step period (OCR1A + 1 counts of 0.5 µs = 8 cycles), 20 µs by
 * default (50 000 steps/s); `make EXTRA_CFLAGS=-DMIN_OCR1A=N` changes it
 * (firmware/measure.sh does), within the bound checked below. */
#ifndef MIN_OCR1A
#if ENDSTOPS
#define MIN_OCR1A 45 /* the switch chain's check makes the interrupt longer: 43 478 steps/s */
#else
#define MIN_OCR1A 39
#endif
#endif

/* The step interrupt's worst case for a tick or an end (the switch to a
 * prepared motion, once a motion, is longer: 330), in cycles from the
 * vector to the end of reti, as arm-hil measures it (docs/firmware.md, "Timing"),
 * plus 8 for the hardware's entry and the instruction being finished.
 * Measure again after changing the interrupt (firmware/measure.sh). */
#if ENDSTOPS
#define STEP_ISR_CYCLES (300 + 8) /* a homing seek's end; its tick 291, six motors watching for a stall 289 */
#else
#define STEP_ISR_CYCLES (255 + 8)
#endif
#define PERIOD_CYCLES ((MIN_OCR1A + 1) * 8L)
/* At the top rate the step interrupt may take at most 85 % of the CPU:
 * the rest serves the line (a byte each way every 1 360 cycles at
 * 115 200 baud, up to 166 + 59 cycles of interrupts) and the main loop.
 * A margin, not the edge (firmware/measure.sh): heartbeats still come at
 * MIN_OCR1A 31 (256 cycles, the interrupt 99 % of the time), at 30 they
 * stop and the ticks fall behind. STARVE_OK builds past it, for that
 * measurement only. */
#ifndef STARVE_OK
_Static_assert(STEP_ISR_CYCLES * 100 <= PERIOD_CYCLES * 85,
               "MIN_OCR1A too low: the step interrupt would starve the main loop");
#endif

/* How much sooner the tick before a switch to a prepared motion ends its
 * period, in counts of 8 cycles: the switch writes its first edges 59
 * cycles later after the entry than a tick writes its own (the latch, the
 * swap, the new condition), and another interrupt may delay the switch's
 * entry by up to 174 cycles (the receive interrupt, docs/firmware.md,
 * "Timing"). 30 counts cover both, so the new motion's first step never
 * comes more than one step period after the old one's last (typically
 * 0.98 periods at speed 20). Not at the top rates, where the period is too
 * short to shorten (the gap is then a period and up to 233 cycles). */
#define SWITCH_LEAD 30

static volatile uint8_t m_stop;    /* STOP or the emergency-stop input: end at the next tick */
volatile uint8_t m_why;            /* set once, by whoever ends the motion (motion.h) */
static uint8_t m_running;          /* started and not yet collected (main loop only) */
volatile uint8_t m_end_s;
static volatile uint16_t m_t;
/* Version 2's queue: the main loop prepares the next motion in the other
 * bank (its DIR bits shifted into the 74HC595 but not latched) and sets
 * m_next_ready; the interrupt that finds the running motion done latches
 * them, swaps the banks and makes the new motion's first tick, one step
 * period after the last one's last edge. */
static volatile uint8_t m_next_ready;
static volatile uint8_t m_switched; /* a motion ended and the next started (main loop clears) */
static volatile uint8_t m_switch_s;
static struct bank {
    uint16_t r[6], thr[6], a[6];
    uint16_t n, ocr;
    uint8_t neg;     /* bit i: motor i counts down */
    uint8_t up;      /* DIR bits */
    uint8_t pend;    /* the next tick's pulses, computed one tick ahead */
    uint8_t watch;   /* the switch chain (ENDSTOPS): WATCH_SEEK, WATCH_STALL or 0 */
    uint8_t holds[16]; /* the truth table, one byte per sensor value */
} banks[2];
/* What a motion does with the switch chain on ADC6 (ENDSTOPS builds): a
 * homing seek ends where it closes (WHY_COND); an ordinary motion ends
 * where it closes after having been open (WHY_STALL: an endstop hit where
 * none should be, or a driver's DIAG output on the chain); a homing
 * back-off, which starts on its switch, ignores it. */
enum { WATCH_NONE = 0, WATCH_SEEK, WATCH_STALL };
/* The chain has been open since the motion (or the queue) started: a
 * closing is then a stall. A motion that starts on a switch (the one a
 * motor just homed to) arms only once it has left it. */
static volatile uint8_t sw_armed;
static struct bank *volatile cur = &banks[0];
static struct bank *volatile nxt = &banks[1];
static volatile uint16_t ms;
static volatile uint8_t beat_ms; /* since the motion's start or its last heartbeat */
static uint16_t last_burst;

/* One motor's share of a tick, with constant indices so every access is a
 * load or store at a fixed offset from the bank (a loop over i costs three
 * times as much). */
#define MOTOR(i)                                                                                   \
    do {                                                                                           \
        uint16_t r = b->r[i];                                                                      \
        if (r >= b->thr[i]) {                                                                      \
            b->r[i] = r - b->thr[i];                                                               \
            pulse |= 1 << (i);                                                                     \
        } else {                                                                                   \
            b->r[i] = r + b->a[i];                                                                 \
        }                                                                                          \
    } while (0)

/* The pulses of the tick after the one being made, into b->pend. */
static inline __attribute__((always_inline)) void next_pulses(struct bank *b) {
    uint8_t pulse = 0;
    MOTOR(0);
    MOTOR(1);
    MOTOR(2);
    MOTOR(3);
    MOTOR(4);
    MOTOR(5);
    b->pend = pulse;
}

#define end_now motion_end_isr

ISR(TIMER1_COMPA_vect) {
    uint8_t s = sensors(); /* the pose after tick m_t */
    struct bank *b = cur;
    /* The switch chain as the conversion started after the last tick's
     * edge saw it (docs/firmware.md, "Homing" and "Stalls"). */
#if ENDSTOPS
    uint8_t hit = 0;
    if (b->watch) {
        uint8_t closed = ADCH >= 128;
        if (b->watch == WATCH_SEEK)
            hit = closed;
        else if (closed)
            hit = sw_armed;
        else
            sw_armed = 1;
    }
#else
    const uint8_t hit = 0;
#endif
    if (!(m_stop | b->holds[s] | hit) && m_t != b->n) {
        /* This tick's edges, computed at the interrupt before: they come
         * a fixed time after the entry, whatever the counts (GRBL's way). */
        PORTC = b->pend;
#if ENDSTOPS
        if (b->watch)
            ADCSRA |= _BV(ADSC); /* the switch after this edge, for the next tick */
#endif
        uint16_t t = m_t + 1;
        m_t = t;
        next_pulses(b);
        /* The pulses were high for the computation above (>= 4 µs; A4988:
         * >= 1 µs, DRV8825: >= 1.9 µs) and stay low until the next entry. */
        PORTC = 0;
        /* The last tick, with the next motion prepared: this period is
         * SWITCH_LEAD counts shorter (see there). */
        if (t == b->n && m_next_ready) {
            uint16_t o = b->ocr - SWITCH_LEAD;
            if (TCNT1 + 4 < o) /* with room: a compare passed would run on to 0xFFFF */
                OCR1A = o;
        }
        return;
    }
    uint8_t why;
    if (m_stop)
        why = WHY_STOP;
    else if (hit && b->watch == WATCH_STALL)
        why = WHY_STALL;
    else if (b->holds[s] || hit)
        why = WHY_COND;
    else {
        why = WHY_END;
        if (m_next_ready) {
            /* The next motion's DIR bits, waiting in the shift register,
             * reach the drivers; the bookkeeping below takes the >= 650 ns
             * the drivers need before a STEP edge. */
            PORTD |= _BV(SR_LATCH_BIT);
            PORTD &= ~_BV(SR_LATCH_BIT);
            b = nxt;
            nxt = cur;
            cur = b;
            m_next_ready = 0;
            m_switch_s = s;
            m_switched = 1;
            m_t = 0;
            /* Its condition, before its first tick, on the same pose: the
             * condition first, as motion_start's first interrupt tests it. */
            if (b->holds[s]) {
                why = WHY_COND;
            } else if (b->n) {
                /* Its first tick, computed when it was prepared. */
                PORTC = b->pend;
#if ENDSTOPS
                if (b->watch)
                    ADCSRA |= _BV(ADSC);
#endif
                m_t = 1;
                OCR1A = b->ocr;
                if (TCNT1 >= b->ocr) /* a shorter period than the time spent here */
                    TCNT1 = b->ocr - 1;
                next_pulses(b);
                PORTC = 0;
                return;
            }
        }
    }
    end_now(why, s);
}

/* The emergency stop: normally closed to GND, so open (high) means stop. */
ISR(INT0_vect) {
    if (estop_open()) {
        m_stop = 1;
        /* At once, not at the next tick (up to 10 ms at speed 1). Step
         * interrupts do not nest, so a running timer means no end yet. */
        if (TIMSK1 & _BV(OCIE1A))
            end_now(WHY_STOP, sensors());
    }
}

ISR(TIMER0_COMPA_vect) {
    ms++;
    beat_ms++;
}

uint8_t motion_heartbeat_due(void) {
    uint8_t due = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (beat_ms >= HEARTBEAT_MS) {
            beat_ms -= HEARTBEAT_MS;
            due = 1;
        }
    }
    return due;
}

uint16_t millis(void) {
    uint16_t v;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { v = ms; }
    return v;
}

void motion_init(void) {
    /* Timer0: a 1 ms clock (CTC, /64, 250 counts). */
    TCCR0A = _BV(WGM01);
    OCR0A = 249;
    TIMSK0 = _BV(OCIE0A);
    TCCR0B = _BV(CS01) | _BV(CS00);
    /* INT0 on any change of the emergency-stop input; pull-up on. */
    PORTD |= _BV(ESTOP_BIT);
    EICRA = _BV(ISC00);
    EIFR = _BV(INTF0);
    EIMSK = _BV(INT0);
    last_burst = (uint16_t)-30;
}

/* A motion's numbers into a bank (docs/firmware.md, "Motion"). */
/* OCR1A for a rate in steps per second (>= 1), within the limits. */
static uint16_t ocr_for(uint32_t steps_per_s) {
    uint32_t period = 2000000UL / steps_per_s; /* 2 MHz counts */
    if (period > 65536UL)
        return 65535;
    return period > MIN_OCR1A + 1 ? (uint16_t)(period - 1) : MIN_OCR1A;
}

static void fill(struct bank *b, const int16_t counts[6], uint32_t speed, uint16_t table) {
    uint16_t n = 0;
    b->up = 0;
    b->neg = 0;
    for (uint8_t i = 0; i < 6; i++) {
        int16_t c = counts[i];
        uint16_t m = c < 0 ? (uint16_t)-c : (uint16_t)c;
        if (c < 0)
            b->neg |= 1 << i;
        else
            b->up |= 1 << i;
        b->a[i] = 2 * m;
        if (m > n)
            n = m;
    }
    for (uint8_t i = 0; i < 6; i++) {
        b->thr[i] = 2 * n - b->a[i];
        b->r[i] = n;
    }
    for (uint8_t s = 0; s < 16; s++)
        b->holds[s] = (table >> s) & 1;
    b->n = n;
    /* 2 MHz counts / (speed × 100 steps/s); in 16 bits where it fits (a
     * third of a 32-bit division's 600 cycles, on the way to the next
     * increment). */
    uint16_t period = speed > 0xFFFF ? 0 : 20000u / (uint16_t)speed;
    b->ocr = period > MIN_OCR1A + 1 ? (uint16_t)(period - 1) : MIN_OCR1A;
    b->watch = ENDSTOPS ? WATCH_STALL : WATCH_NONE;
    next_pulses(b); /* the first tick's pulses, ready for its interrupt */
}

/* The DIR bits into the 74HC595's shift register (not yet its outputs). */
static void shift_dirs(uint8_t up) {
    for (int8_t k = 7; k >= 0; k--) {
        if (up & (1 << k))
            PORTD |= _BV(SR_DATA_BIT);
        else
            PORTD &= ~_BV(SR_DATA_BIT);
        PORTD |= _BV(SR_CLOCK_BIT);
        PORTD &= ~_BV(SR_CLOCK_BIT);
    }
}

static void start_bank(struct bank *b);

void motion_start(const int16_t counts[6], uint32_t speed, uint16_t table) {
    m_next_ready = 0;
    m_switched = 0;
    struct bank *b = cur;
    fill(b, counts, speed, table);
#if ENDSTOPS
    /* ADCH valid before the first tick; a start on a closed switch arms
     * the stall input only once the chain has opened. */
    sw_armed = !motion_switch_closed();
#endif
    start_bank(b);
}

uint8_t motion_switch_closed(void) {
    /* The chain on ADC6 against the internal 1.1 V: any switch pressed
     * (open) lets the pull-up take it high. */
    ADMUX = _BV(REFS1) | _BV(REFS0) | _BV(ADLAR) | 6;
    ADCSRA = _BV(ADEN) | _BV(ADSC) | _BV(ADPS2); /* /16: 1 MHz, 13 µs */
    while (ADCSRA & _BV(ADSC))
        ;
    return ADCH >= 128;
}

void motion_start_home(const int16_t counts[6], uint32_t steps_per_s, uint8_t seek) {
    m_next_ready = 0;
    m_switched = 0;
    struct bank *b = cur;
    fill(b, counts, 1, 0);
    b->ocr = ocr_for(steps_per_s);
    b->watch = WATCH_NONE;
    if (seek) {
        motion_switch_closed(); /* ADCH valid before the first tick */
        b->watch = WATCH_SEEK;
    }
    start_bank(b);
}

static void start_bank(struct bank *b) {
    m_t = 0;
    m_why = WHY_NONE;
    m_running = 1;
    shift_dirs(b->up);
    PORTD |= _BV(SR_LATCH_BIT);
    PORTD &= ~_BV(SR_LATCH_BIT);
    /* Drivers on (and left on: holding torque keeps the pose). */
    PORTD &= ~_BV(ENABLE_BIT);
    DDRD |= _BV(ENABLE_BIT);
    TCCR1B = 0;
    TCCR1A = 0;
    TCNT1 = 0;
    OCR1A = b->ocr;
    TIFR1 = _BV(OCF1A) | _BV(ICF1) | _BV(TOV1);
    TIMSK1 = _BV(OCIE1A);
    /* Heartbeats count from the start, whatever the 1 ms clock's phase
     * was: the BUSY lines of a motion are the same every time. */
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        TCNT0 = 0;
        TIFR0 = _BV(OCF0A);
        beat_ms = 0;
    }
    TCCR1B = _BV(WGM12) | _BV(CS11); /* CTC, /8: 0.5 µs a count */
}

uint8_t motion_prepare(const int16_t counts[6], uint32_t speed, uint16_t table) {
    /* Not while a switch is uncollected: the main loop would prepare the
     * motion that has just started a second time. */
    if (m_next_ready || m_switched || !m_running || m_why != WHY_NONE)
        return 0;
    /* The interrupt touches the other bank only once m_next_ready is set. */
    struct bank *b = nxt;
    fill(b, counts, speed, table);
    shift_dirs(b->up);
    /* Every store into the bank before the flag that hands it over: the
     * flag is volatile, the bank is not, so without the barrier the
     * compiler may move the bank's stores after it (a memory clobber
     * orders them; the AVR itself does not reorder). */
    __asm__ __volatile__("" ::: "memory");
    m_next_ready = 1;
    return 1;
}

uint8_t motion_prepared(void) {
    return m_next_ready;
}

void motion_unprepare(void) {
    m_next_ready = 0;
}

uint8_t motion_switched(uint8_t *s) {
    uint8_t sw = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (m_switched) {
            m_switched = 0;
            *s = m_switch_s;
            sw = 1;
        }
    }
    return sw;
}

void motion_clear_stop(void) {
    m_stop = 0;
}

uint8_t motion_running(void) {
    return m_running;
}

uint8_t motion_event(void) {
    return m_running && (m_why != WHY_NONE || m_switched);
}

void motion_stop(void) {
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (m_running && m_why == WHY_NONE)
            end_now(WHY_STOP, sensors());
        m_next_ready = 0;
    }
}

uint8_t motion_ended(uint8_t *s, int16_t made[6]) {
    uint8_t why = m_why;
    if (!m_running || why == WHY_NONE)
        return WHY_NONE;
    *s = m_end_s;
    PORTC = 0;
    /* The steps made after tick t are the interpolation's round(m·t/n),
     * so the interrupt need not count them. */
    uint16_t t = m_t;
    struct bank *b = cur;
    for (uint8_t i = 0; i < 6; i++) {
        /* a = 2|m|: round(|m|·t/n) = (a·t + n) / 2n; all of them (|m|)
         * after the last tick, without six 32-bit divisions (4,000 cycles
         * on the way to the next increment). */
        int16_t c = !b->n ? 0
                    : t == b->n ? (int16_t)(b->a[i] / 2)
                                : (int16_t)(((uint32_t)b->a[i] * t + b->n) / (2UL * b->n));
        made[i] = (b->neg & (1 << i)) ? -c : c;
    }
    m_running = 0;
    return why;
}

void motion_progress(uint16_t *done, uint16_t *total) {
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        *done = m_t;
        *total = cur->n;
    }
}

/* Ultrasonic ranging (docs/firmware.md, "Ultrasonic ranging"): Timer1 runs
 * free at 0.5 µs a count from the burst's start, and its input capture
 * stamps the echo's first rising edge in hardware. Called only while no
 * motion runs (Timer1 is shared). */
int16_t range(void) {
    /* The previous burst's echoes die out within 30 ms. */
    while ((uint16_t)(millis() - last_burst) < 30)
        wdt_reset();
    TIMSK1 = 0;
    TCCR1B = 0;
    TCCR1A = 0;
    TCNT1 = 0;
    TIFR1 = _BV(ICF1) | _BV(OCF1A) | _BV(TOV1);
    TCCR1B = _BV(ICNC1) | _BV(ICES1) | _BV(CS11);
    /* 40 kHz on OC2B: CTC with TOP 199, toggle at the compare (OCR2B = TOP). */
    TCNT2 = 0;
    OCR2A = 199;
    OCR2B = 199;
    TCCR2A = _BV(COM2B0) | _BV(WGM21);
    TCCR2B = _BV(CS20);
    while (TCNT1 < 400) /* 200 µs: eight cycles of the burst */
        ;
    TCCR2B = 0;
    TCCR2A = 0;
    PORTD &= ~_BV(BURST_BIT);
    _Static_assert(BLANK_US >= 200 && BLANK_US <= 20000, "BLANK_US: from the burst's end to 20 ms");
    while (TCNT1 < 2 * BLANK_US) /* blanking: the burst, and a ringing tail if BLANK_US says so */
        ;
    TIFR1 = _BV(ICF1);
    uint8_t got = 0;
    for (;;) {
        if (TIFR1 & _BV(ICF1)) {
            got = 1;
            break;
        }
        if (TCNT1 >= 60000) /* 30 ms: far beyond the 600 mm range */
            break;
        wdt_reset();
    }
    uint16_t icr = ICR1;
    TCCR1B = 0;
    last_burst = millis();
    return got ? (int16_t)(icr / 20) : -1;
}
