/* terrain_las.c: ASPRS LAS 1.0 to 1.4, point data record formats 0 to 10.
 *
 * Facts from the LAS specifications used here: the public header starts with "LASF"; version
 * at bytes 24-25; header size (u16) at 94, offset to point data (u32) at 96, point format (u8)
 * at 104, record length (u16) at 105, legacy point count (u32) at 107; scales, offsets and
 * bounds (f64, max before min) from 131 to 226. LAS 1.4 adds a 64-bit point count at 247 in
 * its 375-byte header. Every record format starts with X, Y, Z as int32, so the coordinates
 * are scale * X + offset whatever the format; records may be longer than their format's
 * minimum (extra bytes). LASzip marks compressed files by setting bit 7 (and 6) of the format. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "terrain_reader.h"

#define LAS_BLOCK_BYTES (4u << 20) /* records read per block: about 4 MiB of them */

typedef struct Las {
  uint64_t data_off, count, next, block;
  uint32_t rec_len;
  double scale[3], offset[3];
  unsigned char* buf;
} Las;

static const uint16_t min_record[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};

static uint16_t u16le(const unsigned char* p) {
  return (uint16_t)(p[0] | p[1] << 8);
}
static uint32_t u32le(const unsigned char* p) {
  return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}
static uint64_t u64le(const unsigned char* p) {
  return (uint64_t)u32le(p) | (uint64_t)u32le(p + 4) << 32;
}
static double f64le(const unsigned char* p) {
  uint64_t u = u64le(p);
  double v;
  memcpy(&v, &u, 8);
  return v;
}
static int32_t i32le(const unsigned char* p) {
  uint32_t u = u32le(p);
  int32_t v;
  memcpy(&v, &u, 4);
  return v;
}

static int64_t las_read(tvPointReader* r, double* xyz, int64_t max, tvError* err) {
  Las* L = r->impl;
  uint64_t n = L->count - L->next;
  if (n > (uint64_t)max) n = (uint64_t)max;
  if (n > L->block) n = L->block;
  if (n == 0) return 0;
  int rc = tv_bytes_read_at(&r->src, L->data_off + L->next * L->rec_len, L->buf,
                            (size_t)(n * L->rec_len), "point records", err);
  if (rc != TV_OK) return rc;
  const unsigned char* p = L->buf;
  const double sx = L->scale[0], sy = L->scale[1], sz = L->scale[2];
  const double ox = L->offset[0], oy = L->offset[1], oz = L->offset[2];
  for (uint64_t k = 0; k < n; k++, p += L->rec_len) {
    xyz[3 * k] = (double)i32le(p) * sx + ox;
    xyz[3 * k + 1] = (double)i32le(p + 4) * sy + oy;
    xyz[3 * k + 2] = (double)i32le(p + 8) * sz + oz;
  }
  L->next += n;
  return (int64_t)n;
}

static int las_rewind(tvPointReader* r, tvError* err) {
  (void)err;
  ((Las*)r->impl)->next = 0;
  return TV_OK;
}

static double las_progress(const tvPointReader* r) {
  const Las* L = r->impl;
  return L->count ? (double)L->next / (double)L->count : 1.0;
}

static void las_close(tvPointReader* r) {
  Las* L = r->impl;
  if (L) free(L->buf);
  free(L);
  r->impl = NULL;
}

static const tvReaderOps las_ops = {las_read, las_rewind, las_progress, las_close};

int tv_terrain_points_open_las(tvPointReader* r, tvError* err) {
  const tvBytes* b = &r->src;
  const char* name = b->name;
  if (b->size == 0)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: empty file (0 bytes), expected a LAS header",
                        name);
  unsigned char h[375];
  memset(h, 0, sizeof h);
  size_t have = b->size < sizeof h ? (size_t)b->size : sizeof h;
  int rc = tv_bytes_read_at(b, 0, h, have, "LAS header", err);
  if (rc != TV_OK) return rc;
  if (have < 4 || memcmp(h, "LASF", 4) != 0)
    return tv_error_set(err, TV_ERR_FORMAT,
                        "%s: byte 0: magic '%.4s', expected 'LASF' (not a LAS file)", name,
                        have >= 4 ? (const char*)h : "");
  if (have < 227)
    return tv_error_set(err, TV_ERR_FORMAT,
                        "%s: %zu bytes, shorter than the 227-byte LAS header (cut file)", name,
                        have);
  int vmaj = h[24], vmin = h[25];
  if (vmaj != 1 || vmin > 4)
    return tv_error_set(err, TV_ERR_UNSUPPORTED,
                        "%s: byte 24: LAS version %d.%d, expected 1.0 to 1.4", name, vmaj, vmin);
  uint16_t hsize = u16le(h + 94);
  uint32_t data_off = u32le(h + 96);
  uint8_t fmt_byte = h[104];
  uint16_t rec_len = u16le(h + 105);
  uint32_t legacy = u32le(h + 107);
  if (fmt_byte & 0x80)
    return tv_error_set(err, TV_ERR_UNSUPPORTED,
                        "%s: byte 104: point format %d with the compression bit set: a LAZ file, "
                        "decompress it first (e.g. laszip -i FILE.laz -o FILE.las)",
                        name, fmt_byte & 0x3F);
  int fmt = fmt_byte & 0x3F;
  unsigned need_h = vmin >= 4 ? 375 : vmin == 3 ? 235 : 227;
  if (hsize < need_h)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: byte 94: header size %u < %u required by LAS 1.%d",
                        name, hsize, need_h, vmin);
  if (b->size < hsize)
    return tv_error_set(err, TV_ERR_FORMAT,
                        "%s: header size %u, the file has only %llu bytes (cut file)", name, hsize,
                        (unsigned long long)b->size);
  if (fmt > 10 || (fmt_byte & 0x40))
    return tv_error_set(err, TV_ERR_UNSUPPORTED, "%s: byte 104: point format %d, expected 0 to 10",
                        name, fmt_byte);
  if (rec_len < min_record[fmt])
    return tv_error_set(err, TV_ERR_FORMAT,
                        "%s: byte 105: point record length %u < %u required by format %d", name,
                        rec_len, min_record[fmt], fmt);
  if (data_off < hsize)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: byte 96: offset to point data %u < header size %u",
                        name, data_off, hsize);
  uint64_t count = legacy;
  if (vmin >= 4) {
    uint64_t c64 = u64le(h + 247);
    // the 64-bit count is authoritative in 1.4; legacy may be 0 for formats 6-10 or huge files
    if (c64 != 0 || legacy == 0) count = c64;
  }
  Las* L = calloc(1, sizeof *L);
  if (!L) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", name);
  r->impl = L;
  r->ops = &las_ops;
  for (int k = 0; k < 3; k++) {
    L->scale[k] = f64le(h + 131 + 8 * k);
    L->offset[k] = f64le(h + 155 + 8 * k);
    if (!(L->scale[k] != 0.0) || !isfinite(L->scale[k]) || !isfinite(L->offset[k]))
      return tv_error_set(err, TV_ERR_FORMAT,
                          "%s: byte %d: %c scale %g and offset %g, expected a finite "
                          "non-zero scale and a finite offset",
                          name, 131 + 8 * k, "xyz"[k], L -> scale[k], L -> offset[k]);
  }
  uint64_t avail = b->size > data_off ? b->size - data_off : 0;
  if (count > avail / rec_len)
    return tv_error_set(
        err, TV_ERR_FORMAT,
        "%s: header says %llu points of %u bytes (%.0f bytes from byte %u), the file "
        "has only %llu bytes there (room for %llu points)",
        name, (unsigned long long)count, rec_len, (double)count * rec_len, data_off,
        (unsigned long long)avail, (unsigned long long)(avail / rec_len));
  L->data_off = data_off;
  L->count = count;
  L->rec_len = rec_len;
  L->block = LAS_BLOCK_BYTES / rec_len;
  L->buf = malloc((size_t)L->block * rec_len);
  if (!L->buf) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for a read block", name);
  r->info.declared = (int64_t)count;
  r->info.has_bounds = 1;
  // bounds are stored max then min for each axis
  r->info.bounds[0] = f64le(h + 187);
  r->info.bounds[3] = f64le(h + 179);
  r->info.bounds[1] = f64le(h + 203);
  r->info.bounds[4] = f64le(h + 195);
  r->info.bounds[2] = f64le(h + 219);
  r->info.bounds[5] = f64le(h + 211);
  snprintf(r->info.detail, sizeof r->info.detail, "LAS %d.%d point format %d (%u-byte records)",
           vmaj, vmin, fmt, rec_len);
  return TV_OK;
}
