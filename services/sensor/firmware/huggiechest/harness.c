// Host build of the firmware's line formatting, for the tests: reads "ms centipa mic" triples
// on stdin, writes the lines the board would send.
#include "huggiechest_protocol.h"

int main(void) {
  unsigned long ms, centipa;
  unsigned mic;
  char out[HC_MAX_LINE];
  puts(HC_HEADER);
  while (scanf("%lu %lu %u", &ms, &centipa, &mic) == 3) {
    int n = hc_format_line(out, (uint32_t)ms, (uint32_t)centipa, (uint16_t)mic);
    fwrite(out, 1, (size_t)n, stdout);
  }
  return 0;
}
