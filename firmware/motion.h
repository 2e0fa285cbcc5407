/* motion.h: step generation (one interpolation tick per Timer1 compare
 * interrupt), the stop condition sampled in that interrupt, the emergency
 * stop, the millisecond clock and ultrasonic ranging. */
#ifndef MOTION_H
#define MOTION_H

#include "board.h"
#include <stdint.h>

/* WHY_STALL: the stall input (the switch chain, ENDSTOPS builds) closed
 * during an ordinary motion (docs/firmware.md, "Stalls"). */
enum why { WHY_NONE = 0, WHY_END, WHY_COND, WHY_STOP, WHY_STALL };

extern volatile uint8_t m_why, m_end_s;

/* End the running motion now, from an interrupt or with interrupts off:
 * the step timer stops, so no STEP edge comes after this. Inline, so the
 * receive interrupt (serial.c) calls no function (a call would make it
 * save every register on every byte). */
static inline __attribute__((always_inline)) void motion_end_isr(uint8_t why, uint8_t s) {
    TIMSK1 = 0;
    TCCR1B = 0;
    PORTC = 0;
    m_end_s = s;
    m_why = why;
}

/* STOP from the receive interrupt: ends a running motion at once. */
static inline __attribute__((always_inline)) void motion_stop_isr(void) {
    if (TIMSK1 & _BV(OCIE1A))
        motion_end_isr(WHY_STOP, sensors());
}

void motion_init(void);
/* Start a motion of counts[6] at speed (>= 1; checked by the caller) with
 * truth table `table` (0: no condition). Sets the DIR lines and enables
 * the drivers. */
void motion_start(const int16_t counts[6], uint32_t speed, uint16_t table);
/* A homing move of counts[6] at a rate in steps per second; with `seek` it
 * also ends (WHY_COND) at the first tick after which the switch input is
 * closed, or before any tick if it already is. */
void motion_start_home(const int16_t counts[6], uint32_t steps_per_s, uint8_t seek);
/* The homing switch input now (a blocking conversion, 25 µs). */
uint8_t motion_switch_closed(void);
/* Version 2: prepare the motion that follows the running one, so the step
 * interrupt starts it the moment the running one has made all its steps.
 * 0 when it cannot now (one is prepared already, or none runs). */
uint8_t motion_prepare(const int16_t counts[6], uint32_t speed, uint16_t table);
/* 1 while a prepared motion waits. */
uint8_t motion_prepared(void);
/* Forget the prepared motion (the running one was stopped). */
void motion_unprepare(void);
/* 1 once after the interrupt ended a motion (all steps made) and started
 * the prepared one; *s gets the sensor bits at that tick. */
uint8_t motion_switched(uint8_t *s);
/* Forget an earlier STOP or emergency stop: call before checking the
 * emergency-stop input and starting, so a press in between is not lost. */
void motion_clear_stop(void);
/* 1 while the step interrupt runs a motion (its end not yet collected). */
uint8_t motion_running(void);
/* 1 when the step interrupt has news the main loop has not collected: an
 * end, or a switch to the prepared motion (which then needs its successor
 * prepared). Call with interrupts off before sleeping. */
uint8_t motion_event(void);
/* How the motion ended, or WHY_NONE while it runs; *sensors gets the bits
 * at the end and made[] the signed steps each motor made. */
uint8_t motion_ended(uint8_t *sensors, int16_t made[6]);
/* End a running motion now (STOP, HELLO): the next collect says WHY_STOP. */
void motion_stop(void);
/* Ticks done and total of the running motion. */
void motion_progress(uint16_t *done, uint16_t *total);

/* 1 once every HEARTBEAT_MS of a motion, counted from its start. */
uint8_t motion_heartbeat_due(void);
/* Milliseconds since start (wraps). */
uint16_t millis(void);

/* One ultrasonic ranging: the echo time in 10 µs units, or -1 for none. */
int16_t range(void);

#endif
