/* main.c: start-up and the protocol's state machine (docs/protocol.md):
 * lines in, sequence numbers and the window of replies, sessions (version 1,
 * 2 or 3), commands, version 2's queue of motions, version 3's several
 * increments to a motion command. The behaviour is the
 * emulator's (src/machine/board.rs), which is the reference: where a case is
 * subtle the comment names the emulator's rule. */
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

enum { CMD_HELLO = 1, CMD_STEP, CMD_SENSE, CMD_RANGE, CMD_STOP, CMD_HOME };

struct request {
    uint8_t cmd;
    uint8_t big;     /* some count beyond MAX_STEPS (refused as `range`) */
    uint8_t compact; /* version 2's S/Q form */
    uint8_t after;   /* Q: only if the one before made all its steps */
    uint16_t table;
    uint32_t num; /* HELLO's version, STEP's and GRIP's speed */
    int16_t counts[6];
    uint8_t n; /* version 3: increments (1 … FRAME) */
    union {
        int16_t more[FRAME - 1][6]; /* version 3: the ones after the first */
        int32_t home[7]; /* HOME: motor, direction, fast, slow, back-off, max, at */
    };
};

/* The last accepted numbers (one in version 1, WINDOW in version 2) and
 * what a repeat of each gets. A motion's end is kept as numbers and
 * written again; of the other replies only the latest is kept, as text. */
enum { S_QUEUED = 1, S_RUNNING, S_DONE, S_SKIP, S_TEXT, S_GONE };
struct slot {
    uint16_t seq;
    uint8_t state;
    uint8_t compact : 1, after : 1, big : 1;
    uint8_t why : 4, s : 4;
    uint16_t table;
    uint16_t speed; /* at most 65535: from 500 on every speed is the fastest */
    int16_t v[6];   /* the counts asked; the steps made once it has ended */
    /* Version 3: increments, the one running (v holds it), the ticks of
     * those before it, and the ones after the first. */
    uint8_t n, at;
    uint16_t done_before;
    int16_t more[FRAME - 1][6];
};
static struct slot slots[WINDOW];
static uint8_t first, used; /* the oldest slot, how many */

static uint8_t reset_cause; /* MCUSR at start: kept for a debugger */
static uint32_t boot;
static int32_t pos[6];       /* every step made since start, under any host */
static uint8_t session;      /* the session's version; 0: no HELLO since start */
static uint16_t last;        /* L: the last number accepted */
static char stored[OUT_MAX]; /* the latest reply that is not a motion's end */
static uint8_t stored_len;
static uint16_t motion_seq;  /* the running motion's number */
static uint16_t full;        /* the last motion that made all its steps */
static uint8_t full_valid;

/* Homing (docs/protocol.md, "Homing and stalls"): the motors with a switch
 * on the chain (ENDSTOPS, board.h), those homed
 * since the start, and the cycle running (home_seq 0: none). */
static uint8_t homed;
/* A stall since the start: motions are refused until every switch has
 * homed again (docs/protocol.md, "Homing and stalls"). */
static uint8_t stalled;
static uint16_t home_seq;
static uint8_t home_m, home_phase, home_compact;
static int8_t home_dir;
static uint16_t home_fast, home_slow, home_backoff, home_max;
static int32_t home_at, home_made;
static uint16_t home_done; /* steps of the cycle's earlier phases */

static char line[MAX_LINE + 3]; /* the emulator keeps up to MAX_LINE + 3 bytes */
static uint8_t line_len, overflow, lost;

static uint16_t next_seq(uint16_t s) {
    return s == 0xFFFF ? 1 : s + 1;
}

static uint16_t prev_seq(uint16_t s) {
    return s <= 1 ? 0xFFFF : s - 1;
}

static uint8_t prev_running(const struct slot *q);

static void send_out(void) {
    serial_write(out, out_len);
}

static struct slot *slot_of(uint16_t seq) {
    for (uint8_t k = 0; k < used; k++) {
        struct slot *sl = &slots[(first + k) % WINDOW];
        if (sl->seq == seq)
            return sl;
    }
    return 0;
}

/* The k-th oldest slot. */
static struct slot *slot_at(uint8_t k) {
    return &slots[(first + k) % WINDOW];
}

/* A final reply that is not a motion's end: kept (as the only such one)
 * while its number is in the window, then sent. */
static void finish(uint16_t seq) {
    out_end();
    struct slot *sl = session ? slot_of(seq) : 0;
    if (sl) {
        for (uint8_t k = 0; k < used; k++)
            if (slot_at(k)->state == S_TEXT)
                slot_at(k)->state = S_GONE;
        sl->state = S_TEXT;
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

static void out_count(int16_t c) {
    /* Version 2's compact number: zigzag, base 32, the last digit 0x30 + d,
     * the others 0x50 + d (docs/protocol.md, "Version 2"). */
    uint16_t z = c < 0 ? (uint16_t)(((uint16_t)-c << 1) - 1) : (uint16_t)c << 1;
    int8_t k = 3;
    while (k > 0 && !(z >> (5 * k)))
        k--;
    for (; k > 0; k--)
        out_char((char)(0x50 + ((z >> (5 * k)) & 31)));
    out_char((char)(0x30 + (z & 31)));
}

/* A motion's end, from its slot: version 2's compact form or the words. */
static void say_end(const struct slot *sl) {
    out_begin(sl->seq);
    if (sl->state == S_SKIP) {
        out_char('K');
    } else if (sl->compact) {
        out_char(sl->why == WHY_END    ? 'F'
                 : sl->why == WHY_COND ? 'C'
                 : sl->why == WHY_STALL ? 'T'
                                        : 'X');
        out_hex(sl->s, 1);
        if (sl->why != WHY_END) {
            if (sl->n > 1) /* version 3: the increment it ended in */
                out_char((char)('0' + sl->at));
            for (uint8_t i = 0; i < 6; i++)
                out_count(sl->v[i]);
        }
    } else {
        out_str_P(sl->why == WHY_END    ? PSTR("DONE end")
                  : sl->why == WHY_COND ? PSTR("DONE cond")
                  : sl->why == WHY_STALL ? PSTR("DONE stall")
                                         : PSTR("DONE stop"));
        out_char(' ');
        out_hex(sl->s, 1);
        for (uint8_t i = 0; i < 6; i++) {
            out_char(' ');
            out_i32(sl->v[i]);
        }
    }
    /* The emulator's note, in both forms. */
    if (sl->state != S_SKIP && sl->why == WHY_STALL)
        out_str_P(PSTR(" stalled: position unknown"));
    out_end();
    send_out();
}

static void ended(struct slot *sl, uint8_t why, uint8_t s, const int16_t *made) {
    sl->state = S_DONE;
    sl->why = why;
    sl->s = s;
    for (uint8_t i = 0; i < 6; i++) {
        sl->v[i] = made[i];
        pos[i] += made[i];
    }
    if (why == WHY_END) {
        full = sl->seq;
        full_valid = 1;
    }
    say_end(sl);
}

static void start_slot(struct slot *sl);

static uint16_t ticks_of(const int16_t *v) {
    uint16_t t = 0;
    for (uint8_t i = 0; i < 6; i++) {
        uint16_t m = v[i] < 0 ? (uint16_t)-v[i] : (uint16_t)v[i];
        if (m > t)
            t = m;
    }
    return t;
}

/* Version 3: the running increment made all its steps; the next one of the
 * same command takes its place (no reply between them). */
static void next_increment(struct slot *sl) {
    for (uint8_t i = 0; i < 6; i++)
        pos[i] += sl->v[i];
    sl->done_before += ticks_of(sl->v);
    memcpy(sl->v, sl->more[sl->at], sizeof sl->v);
    sl->at++;
}

/* Every queued motion is answered K, unexecuted. */
static void discard_queue(void) {
    motion_unprepare();
    for (uint8_t k = 0; k < used; k++) {
        struct slot *sl = slot_at(k);
        if (sl->state == S_QUEUED) {
            sl->state = S_SKIP;
            say_end(sl);
        }
    }
}

static struct slot *first_queued(void) {
    for (uint8_t k = 0; k < used; k++)
        if (slot_at(k)->state == S_QUEUED)
            return slot_at(k);
    return 0;
}

static void home_phase_start(void) {
    int16_t counts[6] = {0, 0, 0, 0, 0, 0};
    int16_t n = home_phase == 1 ? (int16_t)home_max : home_phase == 2 ? (int16_t)home_backoff
                                                                       : (int16_t)(2 * home_backoff);
    counts[home_m] = home_phase == 2 ? (int16_t)(-home_dir * n) : (int16_t)(home_dir * n);
    motion_start_home(counts, home_phase == 1 ? home_fast : home_slow, home_phase != 2);
}

static void home_fail(const char *text_P, uint16_t n, const char *tail_P) {
    uint16_t seq = home_seq;
    home_seq = 0;
    msg_begin_P(text_P);
    if (tail_P) {
        char d[6];
        uint8_t k = 0;
        do {
            d[k++] = (char)('0' + n % 10);
            n /= 10;
        } while (n);
        char w[6];
        for (uint8_t i = 0; i < k; i++)
            w[i] = d[k - 1 - i];
        msg_word(w, k);
        msg_add_P(tail_P);
    }
    error_line(seq, PSTR("home"));
    finish(seq);
}

/* A phase of the homing cycle ended: the next phase, its end, or its error. */
static void home_next(uint8_t why, uint8_t s, const int16_t *made) {
    (void)s;
    pos[home_m] += made[home_m];
    int16_t m = made[home_m] < 0 ? -made[home_m] : made[home_m];
    home_done += (uint16_t)m;
    home_made += made[home_m];
    if (why == WHY_STOP) {
        /* Like a motion: its end with the steps the cycle made. */
        struct slot *sl = slot_of(home_seq);
        home_seq = 0;
        if (sl) {
            sl->state = S_DONE;
            sl->compact = home_compact;
            sl->why = WHY_STOP;
            sl->s = s;
            for (uint8_t i = 0; i < 6; i++)
                sl->v[i] = 0;
            sl->v[home_m] = home_made > 32767 ? 32767 : home_made < -32767 ? -32767 : (int16_t)home_made;
            say_end(sl);
        }
        return;
    }
    if (home_phase == 1) {
        if (why != WHY_COND) {
            home_fail(PSTR("no switch after "), home_max, PSTR(" steps"));
            return;
        }
        home_phase = 2;
    } else if (home_phase == 2) {
        if (motion_switch_closed()) {
            home_fail(PSTR("switch still closed after backing off "), home_backoff, PSTR(" steps"));
            return;
        }
        home_phase = 3;
    } else {
        if (why != WHY_COND) {
            home_fail(PSTR("switch lost on the slow seek"), 0, 0);
            return;
        }
        pos[home_m] = home_at;
        homed |= (uint8_t)(1 << home_m);
        if ((homed & ENDSTOPS) == ENDSTOPS)
            stalled = 0;
        uint16_t seq = home_seq;
        home_seq = 0;
        out_begin(seq);
        out_str_P(PSTR("HOMED "));
        out_u32(home_m + 1);
        out_char(' ');
        out_counters(pos, ' ');
        finish(seq);
        return;
    }
    home_phase_start();
}

/* Send the end of a motion that has ended, if one has; start or discard
 * what is queued behind it; prepare the next one. */
static void collect(void) {
    uint8_t s;
    struct slot *run = slot_of(motion_seq);
    if (motion_switched(&s) && run && run->state == S_RUNNING) {
        /* It made all its steps, and the prepared one started at once. */
        if (run->at + 1 < run->n) {
            next_increment(run);
        } else {
            /* The one behind it runs now: its second increment is prepared
             * before the reply is built (2,700 cycles), or a first
             * increment of one tick (8,000 cycles at speed 20) could end
             * before it. */
            struct slot *q = first_queued();
            if (q) {
                q->state = S_RUNNING;
                motion_seq = q->seq;
                if (q->n > 1)
                    motion_prepare(q->more[0], q->speed, q->table);
            }
            ended(run, WHY_END, s, run->v);
            run = q;
        }
    }
    int16_t made[6];
    uint8_t why;
    if (home_seq) {
        why = motion_ended(&s, made);
        if (why != WHY_NONE)
            home_next(why, s, made);
        return;
    }
    why = motion_ended(&s, made);
    if (why == WHY_STALL) {
        /* The counts are not trusted: no motor is homed now. */
        homed = 0;
        stalled = 1;
    }
    if (why == WHY_END && run && run->state == S_RUNNING && run->at + 1 < run->n) {
        /* The next increment was not prepared in time: start it now. */
        next_increment(run);
        motion_unprepare();
        motion_start(run->v, run->speed, run->table);
        why = WHY_NONE;
    }
    if (why != WHY_NONE && run && run->state == S_RUNNING) {
        ended(run, why, s, made);
        if (why != WHY_END) {
            discard_queue();
        } else {
            motion_unprepare();
            struct slot *q = first_queued();
            if (q)
                start_slot(q);
        }
    }
    /* The next one, ready before the running one ends (no gap): the
     * running command's next increment, or the first queued one. */
    run = slot_of(motion_seq);
    if (run && run->state == S_RUNNING && run->at + 1 < run->n) {
        if (motion_running() && !motion_prepared())
            motion_prepare(run->more[run->at], run->speed, run->table);
        return;
    }
    struct slot *q = first_queued();
    if (q && motion_running() && !motion_prepared() && !q->big && q->speed &&
        (!q->after || prev_running(q)))
        motion_prepare(q->v, q->speed, q->table);
}

static void hello(uint16_t seq, uint32_t version) {
    if (version < 1 || version > PROTOCOL_VERSION) {
        ERROR(seq, "version", "this board speaks protocols 1 to 3");
        return;
    }
    /* As STOP would: the old session's motion gets its end, its queue K. */
    motion_stop();
    collect();
    discard_queue();
    session = (uint8_t)version;
    last = seq;
    full_valid = 0;
    first = 0;
    used = 1;
    slots[0].seq = seq;
    slots[0].state = S_TEXT;
    out_begin(seq);
    out_str_P(PSTR("HELLO "));
    out_u32(version);
    out_str_P(PSTR(" boot="));
    out_hex(boot, 8);
    out_str_P(PSTR(" motors=6 sensors=4 max_steps=32767 rate=100 sonar_us=10 heartbeat_ms=100 "
                   "held=0 "));
    if (version >= 2)
        out_str_P(PSTR("window=4 "));
    if (version >= 3)
        out_str_P(PSTR("frame=4 "));
    if (ENDSTOPS) {
        out_str_P(PSTR("endstops="));
        out_hex(ENDSTOPS, 2);
        out_str_P(PSTR(" homed="));
        out_hex(homed, 2);
        out_char(' ');
    }
    out_str_P(PSTR("pos="));
    out_counters(pos, ',');
    finish(seq);
}

/* Start a motion from its slot: refused (range, the emergency stop), or
 * discarded (a Q whose predecessor did not make all its steps), or run. */
static void start_slot(struct slot *sl) {
    uint16_t seq = sl->seq;
    if (sl->after && !(full_valid && full == prev_seq(seq))) {
        sl->state = S_SKIP;
        say_end(sl);
        return;
    }
    if (sl->speed == 0 || sl->big) {
        msg_begin_P(PSTR("speed must be 1 or more and each count within \xC2\xB1" "32767"));
        error_line(seq, PSTR("range"));
        finish(seq);
        discard_queue();
        return;
    }
    motion_clear_stop();
    if (estop_open()) {
        msg_begin_P(PSTR("the emergency-stop input is open"));
        error_line(seq, PSTR("estop"));
        finish(seq);
        discard_queue();
        return;
    }
    sl->state = S_RUNNING;
    motion_seq = seq;
    motion_start(sl->v, sl->speed, sl->table);
}

/* After a stall, until every switch has homed again, a motion that moves
 * a motor not homed since is refused (`ERR unhomed`, consuming seq): one
 * that moves only homed motors is not, so the host can move a motor off
 * its switch before the next one homes (the switches share one input). */
static uint8_t refused_unhomed(uint16_t seq, const struct request *r) {
    if (!stalled || (homed & ENDSTOPS) == ENDSTOPS)
        return 0;
    uint8_t moves = 0;
    /* Every increment of a version-3 command, not only its first. */
    for (uint8_t k = 0; k == 0 || k < r->n; k++) {
        const int16_t *counts = k ? r->more[k - 1] : r->counts;
        for (uint8_t i = 0; i < 6; i++)
            if (counts[i])
                moves |= (uint8_t)(1 << i);
    }
    if (!(moves & ~homed))
        return 0;
    msg_begin_P(PSTR("position unknown: home first"));
    error_line(seq, PSTR("unhomed"));
    finish(seq);
    return 1;
}

static void execute(uint16_t seq, const struct request *r, uint8_t pending) {
    switch (r->cmd) {
    case CMD_STEP: {
        if (refused_unhomed(seq, r))
            return;
        struct slot *sl = slot_of(seq);
        sl->state = S_QUEUED;
        sl->compact = r->compact;
        sl->after = r->after;
        sl->big = r->big;
        sl->speed = r->num > 0xFFFF ? 0xFFFF : (uint16_t)r->num;
        sl->table = r->table;
        memcpy(sl->v, r->counts, sizeof sl->v);
        sl->n = r->n;
        sl->at = 0;
        sl->done_before = 0;
        memcpy(sl->more, r->more, sizeof sl->more);
        if (!pending)
            start_slot(sl);
        return;
    }
    case CMD_STOP:
        motion_stop();
        collect();
        discard_queue();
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
    case CMD_HOME: {
        /* docs/protocol.md, "Homing and stalls". This board has no homing
         * switches (every pin is in use: docs/firmware.md, "Endstops"), so
         * its HELLO has no `endstops` (0) and a well-formed HOME moves
         * nothing and says so. */
        const int32_t *h = r->home;
        if (r->big || h[0] < 1 || h[0] > 6 || (h[1] != 1 && h[1] != -1) || h[2] < 1 || h[3] < 1 ||
            h[4] < 1 || h[5] < 1) {
            msg_begin_P(PSTR("HOME needs a motor 1 to 6, a direction 1 or -1, and speeds, back-off and "
                             "limit of 1 or more"));
            error_line(seq, PSTR("range"));
        } else if (!(ENDSTOPS & (1 << (h[0] - 1)))) {
            char m = (char)('0' + h[0]);
            msg_begin_P(PSTR("motor "));
            msg_word(&m, 1);
            msg_add_P(PSTR(" has no switch"));
            error_line(seq, PSTR("home"));
        } else if (h[2] > 0xFFFF || h[3] > 0xFFFF || h[4] > 16383) {
            msg_begin_P(PSTR("HOME's speeds at most 65535, its back-off at most 16383"));
            error_line(seq, PSTR("range"));
        } else {
            /* The cycle runs from the main loop (home_next), phase by phase:
             * seek fast, back off slowly, seek slowly. */
            motion_clear_stop();
            if (estop_open()) {
                msg_begin_P(PSTR("the emergency-stop input is open"));
                error_line(seq, PSTR("estop"));
                finish(seq);
                return;
            }
            home_m = (uint8_t)(h[0] - 1);
            homed &= (uint8_t)~(1 << home_m);
            home_dir = (int8_t)h[1];
            home_fast = (uint16_t)h[2];
            home_slow = (uint16_t)h[3];
            home_backoff = (uint16_t)h[4];
            home_max = (uint16_t)h[5];
            home_at = h[6];
            home_made = 0;
            home_done = 0;
            home_phase = 1;
            home_compact = session >= 2;
            home_seq = seq;
            slot_of(seq)->state = S_RUNNING;
            motion_seq = seq;
            home_phase_start();
            return;
        }
        finish(seq);
        return;
    }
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

/* Ticks done and the total of what runs: a homing cycle counts all its
 * phases against its most (max + 3 x back-off). */
static void progress(uint16_t *done, uint16_t *total) {
    motion_progress(done, total);
    struct slot *run = slot_of(motion_seq);
    if (!home_seq && run && run->state == S_RUNNING && run->n > 1) {
        /* Version 3: the whole command's ticks. */
        *done += run->done_before;
        *total = run->done_before + ticks_of(run->v);
        for (uint8_t k = run->at; k + 1 < run->n; k++)
            *total += ticks_of(run->more[k]);
    }
    if (home_seq) {
        *done += home_done;
        *total = home_max + 3 * home_backoff;
    }
}

/* Motions accepted and not yet ended. */
static uint8_t pending_motions(void) {
    uint8_t n = 0;
    for (uint8_t k = 0; k < used; k++)
        n += slot_at(k)->state == S_QUEUED || slot_at(k)->state == S_RUNNING;
    return n;
}

static uint8_t prev_running(const struct slot *q) {
    struct slot *p = slot_of(prev_seq(q->seq));
    return p && p->state == S_RUNNING;
}

static void say_seq_error(uint16_t seq) {
    uint16_t want = next_seq(last);
    out_begin(seq);
    out_str_P(PSTR("ERR seq expected "));
    out_u32(want);
    if (session >= 2) {
        out_str_P(PSTR(" (or a repeat of the last 4)"));
    } else {
        out_str_P(PSTR(" (or "));
        out_u32(last);
        out_str_P(PSTR(" again)"));
    }
    out_end();
    send_out();
}

/* A repeated number: BUSY while its motion runs or waits, else its reply. */
static void repeat(struct slot *sl) {
    uint16_t done = 0, total = 0;
    switch (sl->state) {
    case S_RUNNING:
        progress(&done, &total);
        /* fall through */
    case S_QUEUED:
        if (sl->state == S_QUEUED) {
            total = ticks_of(sl->v);
            for (uint8_t k = 0; k + 1 < sl->n; k++)
                total += ticks_of(sl->more[k]);
        }
        out_begin(sl->seq);
        out_str_P(PSTR("BUSY "));
        out_u32(done);
        out_char(' ');
        out_u32(total);
        out_end();
        send_out();
        return;
    case S_DONE:
    case S_SKIP:
        say_end(sl);
        return;
    case S_TEXT:
        serial_write(stored, stored_len);
        return;
    case S_GONE:
        say_seq_error(sl->seq);
        return;
    }
}

/* The sequence-number rules (docs/protocol.md; the emulator's `sequenced`),
 * then the command, or its syntax error (`ok` = 0, text in msg). */
static void sequenced(uint16_t seq, uint8_t ok, const struct request *r) {
    if (!session) {
        ERROR(seq, "nosession", "no HELLO since the board started");
        return;
    }
    struct slot *sl = slot_of(seq);
    if (sl) {
        repeat(sl);
        return;
    }
    if (seq != next_seq(last)) {
        say_seq_error(seq);
        return;
    }
    uint8_t pending = pending_motions();
    if (pending && ok && r->cmd == CMD_STOP) {
        /* End it before its slot can leave the window. */
        motion_stop();
        collect();
        discard_queue();
        pending = 0;
    }
    if (pending) {
        if (session < 2 || !ok || r->cmd != CMD_STEP || home_seq) {
            ERROR(seq, "busy", "the motors are running: only STOP or HELLO now");
            return;
        }
        if (pending >= WINDOW) {
            ERROR(seq, "busy", "the queue is full: 4 motions");
            return;
        }
    }
    last = seq;
    uint8_t cap = session >= 2 ? WINDOW : 1;
    if (used == cap) {
        first = (first + 1) % WINDOW;
        used--;
    }
    sl = slot_at(used++);
    sl->seq = seq;
    sl->state = S_TEXT; /* until its reply says otherwise */
    if (!ok) {
        error_line(seq, PSTR("syntax"));
        finish(seq);
        return;
    }
    execute(seq, r, pending);
}

/* Version 2's compact number (docs/protocol.md): its low 32 bits, digits,
 * first digit, whether the others are all zero, whether it reaches 2^32. */
struct cnum {
    uint32_t v;
    uint8_t n, top, rest_zero, over;
};

static uint8_t read_cnum(const char **p, const char *end, struct cnum *c) {
    c->v = 0;
    c->n = 0;
    c->top = 0;
    c->rest_zero = 1;
    c->over = 0;
    while (*p < end) {
        uint8_t ch = (uint8_t)*(*p)++;
        uint8_t d, last = 0;
        if (ch >= 0x30 && ch < 0x50) {
            d = ch - 0x30;
            last = 1;
        } else if (ch >= 0x50 && ch < 0x70 && !(c->n == 0 && ch == 0x50)) {
            d = ch - 0x50;
        } else {
            return 0;
        }
        if (c->n == 0)
            c->top = d;
        else if (d)
            c->rest_zero = 0;
        if (c->v >> 27)
            c->over = 1;
        c->v = (c->v << 5) | d;
        c->n++;
        if (last)
            return 1;
        if (c->n == 9)
            return 0;
    }
    return 0;
}

/* `S<speed><m1>…<m6>` or `Q…` (version 3: up to FRAME sets of six
 * counts) into r: 1 when well formed. */
static uint8_t parse_compact(const char *w, uint8_t n, struct request *r) {
    const char *p = w + 1, *end = w + n;
    struct cnum c;
    if (!read_cnum(&p, end, &c) || c.over)
        return 0;
    r->num = c.v;
    for (r->n = 0; r->n == 0 || p < end; r->n++) {
        /* Version 2 reads one set; version 1 refuses S/Q after parsing. */
        if (r->n >= (session == 2 ? 1 : FRAME))
            return 0;
        int16_t *v = r->n ? r->more[r->n - 1] : r->counts;
        /* A set takes about 3,000 cycles to read: between sets, an
         * increment that has just started (one tick is 8,000 cycles at
         * speed 20) gets the next one prepared behind it. */
        if (r->n)
            collect();
        for (uint8_t i = 0; i < 6; i++) {
            if (!read_cnum(&p, end, &c))
                return 0;
            /* Within ±2^40 (zigzagged: at most 2^41), else malformed. */
            if (c.n == 9 && !(c.top < 2 || (c.top == 2 && c.rest_zero)))
                return 0;
            if (c.over || c.n > 4 || c.v >= 65535) {
                r->big = 1;
            } else {
                uint16_t z = (uint16_t)c.v;
                v[i] = (z & 1) ? -(int16_t)(z >> 1) - 1 : (int16_t)(z >> 1);
            }
        }
    }
    r->compact = 1;
    r->after = w[0] == 'Q';
    return p == end;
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
    } else if (word_is(w, n, PSTR("HOME"))) {
        r->cmd = CMD_HOME;
        for (uint8_t i = 0; i < 7; i++) {
            NEED("HOME's seven numbers");
            uint8_t big;
            if (!parse_count(w, n, &r->home[i], &big))
                FAIL("HOME `", w, n, "` is not a number");
            r->big |= big;
        }
    } else if ((w[0] == 'S' || w[0] == 'Q') && n > 1) {
        if (!parse_compact(w, n, r))
            FAIL("`", w, n, "` is not a speed and six counts");
        /* A version-1 session does not know the compact form. */
        if (session < 2)
            FAIL("unknown command `", w, n, "`");
        r->cmd = CMD_STEP;
    } else {
        FAIL("unknown command `", w, n, "`");
    }
    if (r->cmd == CMD_STEP) {
        w = word_next(&n);
        if (w && !parse_hex(w, n, 4, &r->table))
            FAIL("condition `", w, n, "` is not 4 hex digits");
    } else if (steps) {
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
    while ((c = serial_get()) != -1) {
        if (c == SERIAL_LOST) {
            lost = 1;
        } else if (c == '\n') {
            collect(); /* a STOP acts on the motion as it stands now */
            if (lost) {
                /* Bytes of this line never reached the ring: the host
                 * resends it, as after a bad checksum. */
                ERROR(0, "crc", "bytes lost: the line came faster than the board read it");
            } else if (overflow) {
                ERROR(0, "syntax", "line too long");
            } else if (line_len && !(line_len == 1 && line[0] == '\r')) {
                handle_line();
            }
            line_len = 0;
            overflow = 0;
            lost = 0;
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
    out_str_P(PSTR(" 3"));
    out_end();
    send_out();

    for (;;) {
        wdt_reset();
        receive();
        /* The receive interrupt acts on a STOP with the next number itself. */
        serial_stop_seq(session ? next_seq(last) : 0);
        collect();
        if (motion_running()) {
            if (motion_heartbeat_due()) {
                uint16_t done, total;
                progress(&done, &total);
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
         * unless a byte, a motion's end or a switch to the prepared motion
         * came in meanwhile (a switch needs the next one prepared now, not
         * after the next interrupt: the new motion may be one tick long). */
        cli();
        if (serial_idle() && !motion_event()) {
            sleep_enable();
            sei();
            sleep_cpu();
            sleep_disable();
        }
        sei();
    }
}
