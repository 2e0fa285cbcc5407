/* serial.c: USART0 rings. One-byte indices into 256-byte buffers wrap by
 * themselves; each index is written by one side only (the ISR or the main
 * loop), so no locking is needed beyond reading a byte atomically. */
#include "serial.h"
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

static volatile uint8_t rx_buf[256], tx_buf[256];
static volatile uint8_t rx_head, rx_tail, tx_head, tx_tail;

void serial_init(void) {
    /* 16 MHz / (8 × 17) = 117 647 baud, +2.1 % (docs/firmware.md, "Serial"). */
    UCSR0A = _BV(U2X0);
    UBRR0H = 0;
    UBRR0L = 16;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

ISR(USART_RX_vect) {
    uint8_t b = UDR0;
    uint8_t next = rx_head + 1;
    /* A full ring drops the byte: the line is then garbled, and its CRC says so. */
    if (next != rx_tail) {
        rx_buf[rx_head] = b;
        rx_head = next;
    }
}

ISR(USART_UDRE_vect) {
    if (tx_tail == tx_head) {
        UCSR0B &= ~_BV(UDRIE0); /* drained: also tells the harness the line is quiet */
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail++;
}

int16_t serial_get(void) {
    if (rx_tail == rx_head)
        return -1;
    uint8_t b = rx_buf[rx_tail];
    rx_tail++;
    return b;
}

uint8_t serial_idle(void) {
    return rx_tail == rx_head;
}

void serial_write(const char *s, uint8_t n) {
    while (n--) {
        uint8_t next = tx_head + 1;
        while (next == tx_tail)
            wdt_reset();
        tx_buf[tx_head] = (uint8_t)*s++;
        tx_head = next;
        UCSR0B |= _BV(UDRIE0);
    }
}
