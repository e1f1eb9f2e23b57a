/* terrain_crc.c: CRC-32C (Castagnoli), the checksum of terrain files.
 *
 * Reflected polynomial 0x82F63B78, initial value and final xor 0xFFFFFFFF, the variant of
 * iSCSI and ext4; "123456789" gives 0xE3069283. The software path is slice-by-8 over tables
 * built on the stack for each call (8 KiB, a few microseconds), so there is no global state;
 * on x86-64 processors with SSE 4.2 the crc32 instruction gives the same values ten times
 * faster, which keeps verifying a large terrain at load time cheap. */
#include <string.h>

#include "terrain_internal.h"

static void crc_tables(uint32_t tab[8][256]) {
  for (uint32_t b = 0; b < 256; b++) {
    uint32_t c = b;
    for (int k = 0; k < 8; k++) c = (c >> 1) ^ (0x82F63B78u & (0u - (c & 1u)));
    tab[0][b] = c;
  }
  for (uint32_t b = 0; b < 256; b++)
    for (int s = 1; s < 8; s++) tab[s][b] = (tab[s - 1][b] >> 8) ^ tab[0][tab[s - 1][b] & 0xFF];
}

uint32_t tv_crc32c_sw(uint32_t crc, const void* data, size_t n) {
  uint32_t tab[8][256];
  crc_tables(tab);
  const unsigned char* p = data;
  uint32_t c = ~crc;
  // bytes one at a time until 8 remain in whole words, then eight per step
  while (n >= 8) {
    uint32_t lo =
        (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
    uint32_t hi =
        (uint32_t)p[4] | (uint32_t)p[5] << 8 | (uint32_t)p[6] << 16 | (uint32_t)p[7] << 24;
    lo ^= c;
    c = tab[7][lo & 0xFF] ^ tab[6][(lo >> 8) & 0xFF] ^ tab[5][(lo >> 16) & 0xFF] ^
        tab[4][lo >> 24] ^ tab[3][hi & 0xFF] ^ tab[2][(hi >> 8) & 0xFF] ^
        tab[1][(hi >> 16) & 0xFF] ^ tab[0][hi >> 24];
    p += 8;
    n -= 8;
  }
  while (n--) c = (c >> 8) ^ tab[0][(c ^ *p++) & 0xFF];
  return ~c;
}

#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target("sse4.2"))) static uint32_t crc32c_hw(uint32_t crc, const void* data,
                                                            size_t n) {
  const unsigned char* p = data;
  uint64_t c = ~crc;
  while (n >= 8) {
    uint64_t w;
    memcpy(&w, p, 8);
    c = __builtin_ia32_crc32di(c, w);
    p += 8;
    n -= 8;
  }
  uint32_t c32 = (uint32_t)c;
  while (n--) c32 = __builtin_ia32_crc32qi(c32, *p++);
  return ~c32;
}
#endif

uint32_t tv_crc32c(uint32_t crc, const void* data, size_t n) {
#if defined(__x86_64__) && defined(__GNUC__)
  if (__builtin_cpu_supports("sse4.2")) return crc32c_hw(crc, data, n);
#endif
  return tv_crc32c_sw(crc, data, n);
}
