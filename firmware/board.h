/* board.h: the pins and fixed numbers of the armscript board (docs/firmware.md,
 * "Pins"). One place, so the wiring table and the code cannot drift apart. */
#ifndef BOARD_H
#define BOARD_H

#include <avr/io.h>
#include <stdint.h>

#define PROTOCOL_VERSION 3   /* the highest it speaks; 1 and 2 too */
#define WINDOW 4              /* version 2: motions held at once, numbers repeatable */
#define FRAME 4               /* version 3: the most increments one S/Q carries */
#define MAX_LINE 200          /* bytes before the newline (docs/protocol.md) */
#define MAX_STEPS 32767       /* largest |count| of one motor in one command */
#define RATE 100              /* steps per second per unit of speed */
#define HEARTBEAT_MS 100
#define SONAR_US 10
/* The receiver's blanking after the burst's start, µs: the burst itself
 * (200 µs), no more by default, so the paper's line still hears the
 * documented range's near faces (docs/firmware.md, "Ultrasonic ranging");
 * a transducer that rings on after the burst needs a longer one
 * (`make EXTRA_CFLAGS=-DBLANK_US=300`) and a line calibrated for it. */
#ifndef BLANK_US
#define BLANK_US 200
#endif
/* Motors with a homing switch on the chain at ADC6 (bit m-1: motor m; the
 * Nano's A6, docs/firmware.md, "Endstops"): `make EXTRA_CFLAGS=-DENDSTOPS=0x07`.
 * 0: no switches (and a step interrupt without the switch check). */
#ifndef ENDSTOPS
#define ENDSTOPS 0
#endif

/* PORTD */
#define ESTOP_BIT PD2         /* INT0, normally closed to GND: high = open = stop */
#define BURST_BIT PD3         /* OC2B, the 40 kHz burst */
#define SR_DATA_BIT PD4       /* 74HC595 SER */
#define SR_CLOCK_BIT PD5      /* 74HC595 SRCLK */
#define SR_LATCH_BIT PD6      /* 74HC595 RCLK */
#define ENABLE_BIT PD7        /* /ENABLE of all drivers, pulled up: high = off */

/* PORTB */
#define ECHO_BIT PB0          /* ICP1 */
#define LEDS_BIT PB5          /* the beams' LEDs */
#define SENSOR_MASK 0x1E      /* PB1..PB4: upper, lower beam, left, right switch */

/* PORTC: STEP of M1..M6 on PC0..PC5 */
#define STEP_MASK 0x3F

/* The protocol's sensor bits from one read of PINB: bit 0 upper beam
 * blocked (high), 1 lower blocked (high), 2 left closed (low), 3 right
 * closed (low). */
static inline uint8_t sensors(void) {
    return ((PINB >> 1) ^ 0x0C) & 0x0F;
}

static inline uint8_t estop_open(void) {
    return (PIND >> ESTOP_BIT) & 1;
}

#endif
