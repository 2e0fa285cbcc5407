/* proto.h: the line protocol's text on the board side: checking a received
 * line (CRC-16, printable ASCII), reading its words, and building framed
 * replies, with the same texts as the Rust reference (src/machine/protocol.rs). */
#ifndef PROTO_H
#define PROTO_H

#include <stdint.h>

/* A reply under construction: `BODY` then "*CCCC\n" by out_end(). */
#define OUT_MAX 208
extern char out[OUT_MAX];
extern uint8_t out_len;

void out_begin(uint16_t seq);
/* Strings in flash (PSTR): literals would otherwise take RAM. */
void out_str_P(const char *s);
void out_char(char c);
void out_u32(uint32_t v);
void out_i32(int32_t v);
void out_hex(uint32_t v, uint8_t digits);
/* Free text: bytes outside printable ASCII and '%' as %XX, cut to 100 bytes. */
void out_text(const char *s);
void out_end(void);

/* Scratch for composing an error text before out_text(). */
extern char msg[104];
void msg_begin_P(const char *s);
void msg_add_P(const char *s);
void msg_word(const char *w, uint8_t n);
void msg_hex4(uint16_t v);

/* Check a line (its bytes before '\n'): 0 and the body's length in
 * *body_len, or an error code with its text in msg. */
enum { LINE_OK = 0, LINE_SYNTAX, LINE_CRC };
uint8_t line_check(const char *line, uint8_t len, uint8_t *body_len);

/* Words of a body, separated by runs of spaces. */
void words_begin(const char *body, uint8_t len);
/* The next word (pointer, length in *n), or 0 at the end. */
const char *word_next(uint8_t *n);

/* Rust's str::parse for u16/u32 (an optional '+', decimal digits, no
 * overflow) and for a step count (i64 within ±2^40). Return 1 when good. */
uint8_t parse_u32(const char *w, uint8_t n, uint32_t *v);
uint8_t parse_count(const char *w, uint8_t n, int32_t *v, uint8_t *big);
/* 1 … digits hex digits, either case. */
uint8_t parse_hex(const char *w, uint8_t n, uint8_t digits, uint16_t *v);
/* The word equals the flash string s. */
uint8_t word_is(const char *w, uint8_t n, const char *s);

#endif
