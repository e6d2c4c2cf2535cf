// The HuggieChest serial protocol, shared by the sketch and the host-side tests.
// Plain C with fixed-width integers and no floating point printf (the AVR libc has none),
// so the exact same code compiles for the Arduino Mega and, in the tests, for the host.
#ifndef HUGGIECHEST_PROTOCOL_H
#define HUGGIECHEST_PROTOCOL_H

#include <stdint.h>
#include <stdio.h>

#define HC_HEADER "#huggiechest v1 ms,pressure_pa,mic"
#define HC_MAX_LINE 48

// XOR of every byte: the NMEA checksum, over the bytes before '*'.
static inline uint8_t hc_checksum(const char *data, int length) {
  uint8_t cs = 0;
  for (int i = 0; i < length; i++) {
    cs ^= (uint8_t)data[i];
  }
  return cs;
}

// Writes "ms,pressure_pa,mic*CS\r\n" into out (at least HC_MAX_LINE bytes) and returns its
// length. pressure_centipa is the pressure in hundredths of a pascal, printed with two
// decimals; mic is the peak-to-peak ADC amplitude, 0..1023.
static inline int hc_format_line(char *out, uint32_t ms, uint32_t pressure_centipa,
                                 uint16_t mic) {
  int n = snprintf(out, HC_MAX_LINE, "%lu,%lu.%02lu,%u", (unsigned long)ms,
                   (unsigned long)(pressure_centipa / 100UL),
                   (unsigned long)(pressure_centipa % 100UL), (unsigned)mic);
  uint8_t cs = hc_checksum(out, n);
  n += snprintf(out + n, HC_MAX_LINE - n, "*%02X\r\n", (unsigned)cs);
  return n;
}

#endif
