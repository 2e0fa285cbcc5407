/* main.c: start-up and the protocol's state machine (docs/protocol.md):
 * lines in, sequence numbers and the stored reply, sessions, commands. The
 * behaviour is the emulator's (src/machine/board.rs), which is the
 * reference: where a case is subtle the comment names the emulator's rule. */
#include "board.h"
#include "motion.h"
#include "proto.h"
#include "serial.h"
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <string.h>

enum { CMD_HELLO = 1, CMD_STEP, CMD_SENSE, CMD_RANGE, CMD_STOP };

struct request {
    uint8_t cmd;
    uint8_t big; /* some count beyond MAX_STEPS (refused as `range`) */
    uint16_t table;
    uint32_t num; /* HELLO's version, STEP's and GRIP's speed */
    int16_t counts[6];
};

static uint8_t reset_cause; /* MCUSR at start: kept for a debugger */
static uint32_t boot;
static int32_t pos[6];       /* every step made since start, under any host */
static uint8_t session;      /* a HELLO since start */
static uint16_t last;        /* L: the last number accepted */
static char stored[OUT_MAX]; /* the final reply to L, for repeats */
static uint8_t stored_len;   /* 0: none yet (L's motion still runs) */
static uint16_t motion_seq;

static char line[MAX_LINE + 3]; /* the emulator keeps up to MAX_LINE + 3 bytes */
static uint8_t line_len, overflow;

static void send_out(void) {
    serial_write(out, out_len);
}

/* A final reply: kept for repeats when it answers L, then sent. */
static void finish(uint16_t seq) {
    out_end();
    if (session && seq == last) {
        memcpy(stored, out, out_len);
        stored_len = out_len;
    }
    send_out();
}

/* `N ERR code text`, the text taken from msg (flash strings go there first:
 * string literals would otherwise sit in RAM). */
static void error_line(uint16_t seq, const char *code_P) {
    out_begin(seq);
    out_str_P(PSTR("ERR "));
    out_str_P(code_P);
    if (msg[0]) {
        out_char(' ');
        out_text(msg);
    }
}

static void say_error(uint16_t seq, const char *code_P) {
    error_line(seq, code_P);
    out_end();
    send_out();
}

#define ERROR(seq, code, text)                                                                   \
    do {                                                                                         \
        msg_begin_P(PSTR(text));                                                                 \
        say_error(seq, PSTR(code));                                                              \
    } while (0)

static void out_counters(const int32_t *v, char sep) {
    for (uint8_t i = 0; i < 6; i++) {
        if (i)
            out_char(sep);
        out_i32(v[i]);
    }
}

/* Send the DONE of a motion that has ended, if one has. */
static void collect(void) {
    uint8_t s;
    int16_t made[6];
    uint8_t why = motion_ended(&s, made);
    if (why == WHY_NONE)
        return;
    out_begin(motion_seq);
    out_str_P(why == WHY_END ? PSTR("DONE end") : why == WHY_COND ? PSTR("DONE cond") : PSTR("DONE stop"));
    out_char(' ');
    out_hex(s, 1);
    for (uint8_t i = 0; i < 6; i++) {
        pos[i] += made[i];
        out_char(' ');
        out_i32(made[i]);
    }
    finish(motion_seq);
}

static uint16_t next_seq(uint16_t s) {
    return s == 0xFFFF ? 1 : s + 1;
}

static void hello(uint16_t seq, uint32_t version) {
    if (version != PROTOCOL_VERSION) {
        ERROR(seq, "version", "this board speaks protocol 1");
        return;
    }
    /* As STOP would: the old session's motion gets its DONE stop. */
    motion_stop();
    collect();
    session = 1;
    last = seq;
    stored_len = 0;
    out_begin(seq);
    out_str_P(PSTR("HELLO 1 boot="));
    out_hex(boot, 8);
    out_str_P(PSTR(" motors=6 sensors=4 max_steps=32767 rate=100 sonar_us=10 heartbeat_ms=100 "
                   "held=0 pos="));
    out_counters(pos, ',');
    finish(seq);
}

static void execute(uint16_t seq, const struct request *r) {
    switch (r->cmd) {
    case CMD_STEP:
        if (r->num == 0 || r->big) {
            msg_begin_P(PSTR("speed must be 1 or more and each count within \xC2\xB1" "32767"));
            error_line(seq, PSTR("range"));
            finish(seq);
            return;
        }
        motion_clear_stop();
        if (estop_open()) {
            msg_begin_P(PSTR("the emergency-stop input is open"));
            error_line(seq, PSTR("estop"));
            finish(seq);
            return;
        }
        motion_seq = seq;
        motion_start(r->counts, r->num, r->table);
        return;
    case CMD_STOP:
        motion_stop();
        collect();
        out_begin(seq);
        out_str_P(PSTR("STOPPED "));
        out_counters(pos, ' ');
        finish(seq);
        return;
    case CMD_SENSE:
        out_begin(seq);
        out_str_P(PSTR("SENSE "));
        out_hex(sensors(), 1);
        finish(seq);
        return;
    case CMD_RANGE: {
        int16_t c = range();
        out_begin(seq);
        out_str_P(PSTR("RANGE "));
        if (c < 0)
            out_char('-');
        else
            out_u32((uint16_t)c);
        finish(seq);
        return;
    }
    }
}

/* The sequence-number rules (docs/protocol.md; the emulator's `sequenced`),
 * then the command, or its syntax error (`ok` = 0, text in msg). */
static void sequenced(uint16_t seq, uint8_t ok, const struct request *r) {
    if (!session) {
        ERROR(seq, "nosession", "no HELLO since the board started");
        return;
    }
    if (seq == last) {
        if (motion_running() && motion_seq == seq) {
            uint16_t done, total;
            motion_progress(&done, &total);
            out_begin(seq);
            out_str_P(PSTR("BUSY "));
            out_u32(done);
            out_char(' ');
            out_u32(total);
            out_end();
            send_out();
        } else if (stored_len) {
            serial_write(stored, stored_len);
        }
        return;
    }
    if (seq != next_seq(last)) {
        uint16_t want = next_seq(last);
        out_begin(seq);
        out_str_P(PSTR("ERR seq expected "));
        out_u32(want);
        out_str_P(PSTR(" (or "));
        out_u32(last);
        out_str_P(PSTR(" again)"));
        out_end();
        send_out();
        return;
    }
    if (motion_running() && !(ok && r->cmd == CMD_STOP)) {
        ERROR(seq, "busy", "the motors are running: only STOP or HELLO now");
        return;
    }
    last = seq;
    stored_len = 0;
    if (!ok) {
        error_line(seq, PSTR("syntax"));
        finish(seq);
        return;
    }
    execute(seq, r);
}

/* Parse a body after its sequence number; 0 and the reason in msg when it
 * is malformed (the texts of protocol.rs's parse_request). */
static uint8_t parse(struct request *r) {
    const char *w;
    uint8_t n;
    memset(r, 0, sizeof *r);
#define FAIL(a, word, wn, b)                                                                     \
    do {                                                                                         \
        msg_begin_P(PSTR("a malformed line: "));                                                         \
        msg_add_P(PSTR(a));                                                                              \
        msg_word(word, wn);                                                                      \
        msg_add_P(PSTR(b));                                                                              \
        return 0;                                                                                \
    } while (0)
#define NEED(what)                                                                               \
    do {                                                                                         \
        w = word_next(&n);                                                                       \
        if (!w)                                                                                  \
            FAIL("missing " what, "", 0, "");                                                    \
    } while (0)
    NEED("command");
    uint8_t steps = 0;
    if (word_is(w, n, PSTR("HELLO"))) {
        r->cmd = CMD_HELLO;
        NEED("version");
        if (!parse_u32(w, n, &r->num))
            FAIL("version `", w, n, "` is not a number");
    } else if (word_is(w, n, PSTR("STEP"))) {
        steps = 6;
    } else if (word_is(w, n, PSTR("GRIP"))) {
        steps = 1;
    } else if (word_is(w, n, PSTR("SENSE"))) {
        r->cmd = CMD_SENSE;
    } else if (word_is(w, n, PSTR("RANGE"))) {
        r->cmd = CMD_RANGE;
    } else if (word_is(w, n, PSTR("STOP"))) {
        r->cmd = CMD_STOP;
    } else {
        FAIL("unknown command `", w, n, "`");
    }
    if (steps) {
        r->cmd = CMD_STEP;
        NEED("speed");
        if (!parse_u32(w, n, &r->num))
            FAIL("speed `", w, n, "` is not a number");
        for (uint8_t i = 0; i < steps; i++) {
            /* GRIP's one count is M6's. */
            uint8_t m = steps == 6 ? i : 5;
            char name[3] = {'M', (char)('1' + i), 0};
            w = word_next(&n);
            if (!w) {
                if (steps == 6)
                    FAIL("missing ", name, 2, "");
                FAIL("missing steps", "", 0, "");
            }
            uint8_t big;
            int32_t v;
            if (!parse_count(w, n, &v, &big)) {
                msg_begin_P(PSTR("a malformed line: "));
                if (steps == 6) {
                    msg_word(name, 2);
                    msg_add_P(PSTR(" `"));
                } else {
                    msg_add_P(PSTR("steps `"));
                }
                msg_word(w, n);
                msg_add_P(PSTR("` is not a step count"));
                return 0;
            }
            r->counts[m] = (int16_t)v;
            r->big |= big;
        }
        w = word_next(&n);
        if (w) {
            if (!parse_hex(w, n, 4, &r->table))
                FAIL("condition `", w, n, "` is not 4 hex digits");
        }
    }
    w = word_next(&n);
    if (w)
        FAIL("unexpected `", w, n, "`");
    return 1;
}

static void handle_line(void) {
    uint8_t body_len;
    uint8_t bad = line_check(line, line_len, &body_len);
    if (bad) {
        say_error(0, bad == LINE_CRC ? PSTR("crc") : PSTR("syntax"));
        return;
    }
    words_begin(line, body_len);
    uint8_t n;
    const char *w = word_next(&n);
    uint32_t seq;
    if (!w) {
        msg_begin_P(PSTR("a malformed line: missing sequence number"));
        say_error(0, PSTR("syntax"));
        return;
    }
    if (!parse_u32(w, n, &seq) || seq > 0xFFFF) {
        msg_begin_P(PSTR("a malformed line: sequence number `"));
        msg_word(w, n);
        msg_add_P(PSTR("` is not a number"));
        say_error(0, PSTR("syntax"));
        return;
    }
    struct request r;
    uint8_t ok;
    if (seq == 0) {
        /* Numbered 0: malformed, yet with a readable number (the emulator
         * runs it through the sequence rules, which never accept 0). */
        msg_begin_P(PSTR("a malformed line: sequence number 0"));
        ok = 0;
        r.cmd = 0;
    } else {
        ok = parse(&r);
    }
    if (ok && r.cmd == CMD_HELLO) {
        hello((uint16_t)seq, r.num);
        return;
    }
    sequenced((uint16_t)seq, ok, &r);
}

static void receive(void) {
    int16_t c;
    while ((c = serial_get()) >= 0) {
        if (c == '\n') {
            collect(); /* a STOP acts on the motion as it stands now */
            if (overflow) {
                ERROR(0, "syntax", "line too long");
            } else if (line_len && !(line_len == 1 && line[0] == '\r')) {
                handle_line();
            }
            line_len = 0;
            overflow = 0;
        } else if (line_len >= sizeof line) {
            overflow = 1;
        } else {
            line[line_len++] = (char)c;
        }
    }
}

/* The low half of the boot id: the LSBs of 16 conversions of the internal
 * temperature sensor (noise, so two boards with equal counters still differ). */
static uint16_t adc_noise(void) {
    uint16_t v = 0;
    ADMUX = _BV(REFS1) | _BV(REFS0) | _BV(MUX3); /* 1.1 V reference, channel 8 */
    ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);
    for (uint8_t i = 0; i < 16; i++) {
        ADCSRA |= _BV(ADSC);
        for (uint16_t k = 0; (ADCSRA & _BV(ADSC)) && k < 20000; k++)
            ;
        v = (uint16_t)(v << 1) | (ADCL & 1);
        (void)ADCH;
    }
    ADCSRA = 0;
    return v;
}

int main(void) {
    reset_cause = MCUSR;
    MCUSR = 0;
    wdt_enable(WDTO_250MS);
    (void)reset_cause;
    /* Outputs: STEP low, DIR shift register, the burst low, the beams'
     * LEDs on. /ENABLE stays an input: its pull-up keeps the drivers off
     * until the first motion. */
    DDRC = STEP_MASK;
    PORTC = 0;
    DDRD = _BV(BURST_BIT) | _BV(SR_DATA_BIT) | _BV(SR_CLOCK_BIT) | _BV(SR_LATCH_BIT);
    DDRB = _BV(LEDS_BIT);
    PORTB = _BV(LEDS_BIT) | SENSOR_MASK; /* pull-ups on the sensor inputs */

    uint16_t count = eeprom_read_word((uint16_t *)0) + 1;
    eeprom_update_word((uint16_t *)0, count);
    boot = ((uint32_t)count << 16) | adc_noise();

    serial_init();
    motion_init();
    set_sleep_mode(SLEEP_MODE_IDLE);
    sei();

    out_begin(0);
    out_str_P(PSTR("BOOT "));
    out_hex(boot, 8);
    out_str_P(PSTR(" 1"));
    out_end();
    send_out();

    for (;;) {
        wdt_reset();
        receive();
        collect();
        if (motion_running()) {
            if (motion_heartbeat_due()) {
                uint16_t done, total;
                motion_progress(&done, &total);
                out_begin(motion_seq);
                out_str_P(PSTR("BUSY "));
                out_u32(done);
                out_char(' ');
                out_u32(total);
                out_end();
                send_out();
            }
        }
        /* Sleep until the next interrupt (the 1 ms clock at the latest),
         * unless a byte or a motion's end came in meanwhile. */
        cli();
        if (serial_idle() && !(motion_running() && !(TIMSK1 & _BV(OCIE1A)))) {
            sleep_enable();
            sei();
            sleep_cpu();
            sleep_disable();
        }
        sei();
    }
}
