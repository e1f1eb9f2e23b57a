/* terrain_lzf.c: decompression of LZF, the compressor of PCD binary_compressed data.
 *
 * The format, as documented with liblzf: a stream of chunks, each opened by a control byte c.
 *   c < 32:   a literal run: the next c + 1 bytes are copied to the output.
 *   c >= 32:  a back reference: length L = c >> 5 (7 means 7 + the next byte), distance
 *             D = ((c & 31) << 8 | next byte) + 1; copy L + 2 bytes starting D bytes back in
 *             the output (the copy may overlap what it writes, so it goes byte by byte).
 * Written here from that description with every read and write bounds-checked, since the
 * input is untrusted. */
#include <string.h>

#include "terrain_reader.h"

int tv_lzf_decompress(const unsigned char* in, size_t in_len, unsigned char* out, size_t out_len,
                      const char** why, size_t* at) {
  size_t ip = 0, op = 0;
  while (ip < in_len) {
    unsigned c = in[ip++];
    if (c < 32) {
      size_t run = (size_t)c + 1;
      if (run > in_len - ip) {
        *why = "literal run past the end of the compressed data";
        *at = ip - 1;
        return -1;
      }
      if (run > out_len - op) {
        *why = "literal run past the end of the output";
        *at = ip - 1;
        return -1;
      }
      memcpy(out + op, in + ip, run);
      ip += run;
      op += run;
      continue;
    }
    size_t len = c >> 5;
    if (len == 7) {
      if (ip >= in_len) {
        *why = "back reference cut short";
        *at = ip - 1;
        return -1;
      }
      len += in[ip++];
    }
    if (ip >= in_len) {
      *why = "back reference cut short";
      *at = ip - 1;
      return -1;
    }
    size_t dist = (((size_t)c & 31) << 8 | in[ip++]) + 1;
    len += 2;
    if (dist > op) {
      *why = "back reference before the start of the output";
      *at = ip - 2;
      return -1;
    }
    if (len > out_len - op) {
      *why = "back reference past the end of the output";
      *at = ip - 2;
      return -1;
    }
    const unsigned char* ref = out + op - dist;
    for (size_t k = 0; k < len; k++) out[op + k] = ref[k];
    op += len;
  }
  if (op != out_len) {
    *why = "data ends before the output is full";
    *at = in_len;
    return -1;
  }
  return 0;
}
