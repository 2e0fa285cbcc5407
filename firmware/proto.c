/* proto.c: line checking, word reading and reply building. Texts follow
 * src/machine/protocol.rs word for word, so the firmware and the emulator
 * answer a bad line alike (firmware/test.sh compares them). */
#include "proto.h"
#include "board.h"
#include <avr/pgmspace.h>
#include <string.h>
#include <util/crc16.h>

char out[OUT_MAX];
uint8_t out_len;
char msg[104];
static uint8_t msg_len;

static uint16_t crc16(const char *s, uint8_t n) {
    uint16_t crc = 0xFFFF;
    while (n--)
        crc = _crc_xmodem_update(crc, (uint8_t)*s++);
    return crc;
}

void out_char(char c) {
    if (out_len < OUT_MAX - 6) /* room for "*CCCC\n" */
        out[out_len++] = c;
}

void out_str_P(const char *s) {
    char c;
    while ((c = (char)pgm_read_byte(s++)))
        out_char(c);
}

void out_u32(uint32_t v) {
    char d[10];
    uint8_t i = 0;
    /* A 32-bit division is about 600 cycles, a 16-bit one a third of
     * that: a motion's end (sequence number, counts) is built while the
     * next increment waits to be prepared (docs/firmware.md, "Motion"). */
    while (v > 0xFFFF) {
        d[i++] = (char)('0' + v % 10);
        v /= 10;
    }
    uint16_t u = (uint16_t)v;
    do {
        d[i++] = (char)('0' + u % 10);
        u /= 10;
    } while (u);
    while (i)
        out_char(d[--i]);
}

void out_i32(int32_t v) {
    if (v < 0) {
        out_char('-');
        out_u32((uint32_t)0 - (uint32_t)v);
    } else {
        out_u32((uint32_t)v);
    }
}

static const char HEX[] = "0123456789ABCDEF";

void out_hex(uint32_t v, uint8_t digits) {
    while (digits--)
        out_char(HEX[(v >> (4 * digits)) & 0xF]);
}

void out_begin(uint16_t seq) {
    out_len = 0;
    out_u32(seq);
    out_char(' ');
}

void out_text(const char *s) {
    uint8_t used = 0;
    for (; *s; s++) {
        uint8_t b = (uint8_t)*s;
        uint8_t plain = b >= 0x20 && b < 0x7F && b != '%';
        if (used + (plain ? 1 : 3) > 100)
            break;
        if (plain) {
            out_char((char)b);
            used++;
        } else {
            out_char('%');
            out_char(HEX[b >> 4]);
            out_char(HEX[b & 0xF]);
            used += 3;
        }
    }
}

void out_end(void) {
    uint16_t crc = crc16(out, out_len);
    out[out_len++] = '*';
    for (int8_t k = 3; k >= 0; k--)
        out[out_len++] = HEX[(crc >> (4 * k)) & 0xF];
    out[out_len++] = '\n';
}

void msg_begin_P(const char *s) {
    msg_len = 0;
    msg[0] = 0;
    msg_add_P(s);
}

void msg_word(const char *w, uint8_t n) {
    while (n-- && msg_len < sizeof msg - 1)
        msg[msg_len++] = *w++;
    msg[msg_len] = 0;
}

void msg_add_P(const char *s) {
    char c;
    while ((c = (char)pgm_read_byte(s++)))
        msg_word(&c, 1);
}

void msg_hex4(uint16_t v) {
    char h[4];
    for (uint8_t k = 0; k < 4; k++)
        h[k] = HEX[(v >> (12 - 4 * k)) & 0xF];
    msg_word(h, 4);
}

static int8_t hexval(char c) {
    if (c >= '0' && c <= '9')
        return c - '0';
    if (c >= 'a' && c <= 'f')
        return c - 'a' + 10;
    if (c >= 'A' && c <= 'F')
        return c - 'A' + 10;
    return -1;
}

uint8_t line_check(const char *line, uint8_t len, uint8_t *body_len) {
    while (len && (line[len - 1] == '\r' || line[len - 1] == '\n'))
        len--;
    if (len > MAX_LINE) {
        msg_begin_P(PSTR("a line longer than 200 bytes"));
        return LINE_SYNTAX;
    }
    int16_t star = -1;
    for (uint8_t i = 0; i < len; i++) {
        uint8_t b = (uint8_t)line[i];
        if (b < 0x20 || b >= 0x7F) {
            msg_begin_P(PSTR("a line that is not ASCII text"));
            return LINE_SYNTAX;
        }
        if (b == '*')
            star = i;
    }
    if (star < 0 || len - star - 1 != 4) {
        msg_begin_P(PSTR("a line without a checksum"));
        return LINE_CRC;
    }
    uint16_t sent = 0;
    for (uint8_t k = 0; k < 4; k++) {
        int8_t h = hexval(line[star + 1 + k]);
        if (h < 0) {
            msg_begin_P(PSTR("a line without a checksum"));
            return LINE_CRC;
        }
        sent = (uint16_t)(sent << 4) | (uint8_t)h;
    }
    uint16_t computed = crc16(line, (uint8_t)star);
    if (sent != computed) {
        msg_begin_P(PSTR("a bad checksum (sent "));
        msg_hex4(sent);
        msg_add_P(PSTR(", computed "));
        msg_hex4(computed);
        msg_add_P(PSTR(")"));
        return LINE_CRC;
    }
    *body_len = (uint8_t)star;
    return LINE_OK;
}

static const char *w_at, *w_end;

void words_begin(const char *body, uint8_t len) {
    w_at = body;
    w_end = body + len;
}

const char *word_next(uint8_t *n) {
    while (w_at < w_end && *w_at == ' ')
        w_at++;
    if (w_at == w_end)
        return 0;
    const char *w = w_at;
    while (w_at < w_end && *w_at != ' ')
        w_at++;
    *n = (uint8_t)(w_at - w);
    return w;
}

uint8_t word_is(const char *w, uint8_t n, const char *s) {
    return strlen_P(s) == n && memcmp_P(w, s, n) == 0;
}

uint8_t parse_u32(const char *w, uint8_t n, uint32_t *v) {
    if (n && *w == '+') {
        w++;
        n--;
    }
    if (!n)
        return 0;
    uint32_t x = 0;
    while (n--) {
        char c = *w++;
        if (c < '0' || c > '9')
            return 0;
        uint8_t d = (uint8_t)(c - '0');
        /* x * 10 + d <= 2^32 - 1, without a 32-bit division a digit. */
        if (x > 429496729UL || (x == 429496729UL && d > 5))
            return 0;
        x = x * 10 + d;
    }
    *v = x;
    return 1;
}

uint8_t parse_count(const char *w, uint8_t n, int32_t *v, uint8_t *big) {
    uint8_t neg = 0;
    if (n && (*w == '+' || *w == '-')) {
        neg = *w == '-';
        w++;
        n--;
    }
    if (!n)
        return 0;
    for (uint8_t i = 0; i < n; i++)
        if (w[i] < '0' || w[i] > '9')
            return 0;
    while (n > 1 && *w == '0') {
        w++;
        n--;
    }
    /* Within ±2^40 (the protocol's limit), compared as digits: no 64-bit
     * arithmetic for a number that can only be refused as out of range. */
    if (n > 13 || (n == 13 && memcmp_P(w, PSTR("1099511627776"), 13) > 0))
        return 0;
    *big = 1;
    if (n > 5)
        return 1;
    int32_t x = 0;
    while (n--)
        x = x * 10 + (*w++ - '0');
    if (x > MAX_STEPS)
        return 1;
    *big = 0;
    *v = neg ? -x : x;
    return 1;
}

uint8_t parse_hex(const char *w, uint8_t n, uint8_t digits, uint16_t *v) {
    if (!n || n > digits)
        return 0;
    uint16_t x = 0;
    while (n--) {
        int8_t h = hexval(*w++);
        if (h < 0)
            return 0;
        x = (uint16_t)(x << 4) | (uint8_t)h;
    }
    *v = x;
    return 1;
}
