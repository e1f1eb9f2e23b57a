/* terrain_file.c: the terrain file (.tvt): writing, mapping and checking it.
 *
 * Layout (all integers and floats little-endian; README.md "The terrain file"):
 *   0    magic 89 54 56 54 0D 0A 1A 0A ("\x89TVT\r\n\x1a\n": catches text-mode and 7-bit
 *        transfers as PNG's signature does)
 *   8    u32 version (1)          12  u32 header bytes (128)
 *   16   i32 nx                   20  i32 ny
 *   24   f64 cell (m)             32  f64 x0   40 f64 y0 (local, m)
 *   48   f64 geo_origin[3]        72  u32 layer count   76 u32 metadata bytes
 *   80   u64 layer table offset   88  u64 metadata offset   96 u64 first data offset
 *   104  u64 file bytes           112 u32 flags (0)   116 u32 reserved (0)   120 u32 reserved
 *   124  u32 CRC-32C of bytes 0..123, then the layer table, then the metadata
 * Layer entry (64 bytes): name[32] NUL-padded, u32 type, u32 reserved, u64 offset, u64 bytes,
 * u32 CRC-32C of the data, u32 reserved, u64 reserved.
 * Metadata: key NUL value NUL, repeated; then zeros up to the next 64-byte boundary.
 * Layer data: nx * ny values row by row (index j * nx + i), each layer at a 64-byte aligned
 * offset, zeros between. */
#define _DEFAULT_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "terrain_internal.h"

#define HEADER_BYTES 128
#define ENTRY_BYTES 64
#define ALIGN 64

static const unsigned char magic[8] = {0x89, 'T', 'V', 'T', '\r', '\n', 0x1A, '\n'};

static void put_u32(unsigned char* p, uint32_t v) {
  for (int k = 0; k < 4; k++) p[k] = (unsigned char)(v >> (8 * k));
}
static void put_u64(unsigned char* p, uint64_t v) {
  for (int k = 0; k < 8; k++) p[k] = (unsigned char)(v >> (8 * k));
}
static void put_f64(unsigned char* p, double v) {
  uint64_t u;
  memcpy(&u, &v, 8);
  put_u64(p, u);
}
static uint32_t get_u32(const unsigned char* p) {
  return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}
static uint64_t get_u64(const unsigned char* p) {
  return (uint64_t)get_u32(p) | (uint64_t)get_u32(p + 4) << 32;
}
static double get_f64(const unsigned char* p) {
  uint64_t u = get_u64(p);
  double v;
  memcpy(&v, &u, 8);
  return v;
}

static uint64_t align_up(uint64_t v) {
  return (v + ALIGN - 1) / ALIGN * ALIGN;
}

static int host_little_endian(void) {
  const uint16_t one = 1;
  unsigned char b;
  memcpy(&b, &one, 1);
  return b == 1;
}

/* 1 when bytes [a, b) are all zero: the padding is covered by no checksum, so it must be
 * exactly zero for every flipped byte of a file to be caught */
static int zero_gap(const unsigned char* base, uint64_t a, uint64_t b) {
  for (uint64_t k = a; k < b; k++)
    if (base[k]) return 0;
  return 1;
}

static size_t cells_of(const tvGrid* g) {
  return (size_t)g->nx * (size_t)g->ny;
}

int tv_terrain_save(const tvTerrain* t, const char* path, tvError* err) {
  if (!host_little_endian())
    return tv_error_set(err, TV_ERR_UNSUPPORTED,
                        "%s: terrain files are little-endian; this host is not", path);
  const tvGrid* g = &t->grid;
  size_t ncell = cells_of(g);
  // metadata block: key NUL value NUL ...
  uint64_t meta_bytes = 0;
  for (int k = 0; k < t->nmeta; k++)
    meta_bytes += strlen(t->meta_key[k]) + strlen(t->meta_val[k]) + 2;
  if (meta_bytes > UINT32_MAX)
    return tv_error_set(err, TV_ERR_INVALID, "%s: metadata of %llu bytes, at most 4 GiB", path,
                        (unsigned long long)meta_bytes);
  uint64_t table_off = HEADER_BYTES, meta_off = table_off + (uint64_t)t->nlayers * ENTRY_BYTES;
  uint64_t data_off = align_up(meta_off + meta_bytes);
  unsigned char* head = calloc(1, (size_t)(data_off));
  if (!head) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for the header", path);
  uint64_t off = data_off;
  for (int k = 0; k < t->nlayers; k++) {
    const tvLayer* l = &t->layers[k];
    unsigned char* e = head + table_off + (size_t)k * ENTRY_BYTES;
    uint64_t bytes = (uint64_t)ncell * tv_layer_type_size(l->type);
    memcpy(e, l->name, strlen(l->name));
    put_u32(e + 32, (uint32_t)l->type);
    put_u64(e + 40, off);
    put_u64(e + 48, bytes);
    put_u32(e + 56, tv_crc32c(0, l->data, (size_t)bytes));
    off = align_up(off + bytes);
  }
  uint64_t file_bytes = off;
  unsigned char* m = head + meta_off;
  for (int k = 0; k < t->nmeta; k++) {
    size_t kl = strlen(t->meta_key[k]) + 1, vl = strlen(t->meta_val[k]) + 1;
    memcpy(m, t->meta_key[k], kl);
    memcpy(m + kl, t->meta_val[k], vl);
    m += kl + vl;
  }
  memcpy(head, magic, 8);
  put_u32(head + 8, TV_TERRAIN_FILE_VERSION);
  put_u32(head + 12, HEADER_BYTES);
  put_u32(head + 16, (uint32_t)g->nx);
  put_u32(head + 20, (uint32_t)g->ny);
  put_f64(head + 24, g->cell);
  put_f64(head + 32, g->x0);
  put_f64(head + 40, g->y0);
  for (int k = 0; k < 3; k++) put_f64(head + 48 + 8 * k, t->geo_origin[k]);
  put_u32(head + 72, (uint32_t)t->nlayers);
  put_u32(head + 76, (uint32_t)meta_bytes);
  put_u64(head + 80, table_off);
  put_u64(head + 88, meta_off);
  put_u64(head + 96, data_off);
  put_u64(head + 104, file_bytes);
  uint32_t crc = tv_crc32c(0, head, 124);
  crc = tv_crc32c(crc, head + table_off, (size_t)(meta_off + meta_bytes - table_off));
  put_u32(head + 124, crc);

  char tmp[4096 + 64];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) {
    free(head);
    return err ? err->code : TV_ERR_IO;
  }
  static const unsigned char zeros[ALIGN] = {0};
  int ok = fwrite(head, 1, (size_t)data_off, f) == data_off;
  free(head);
  uint64_t pos = data_off;
  for (int k = 0; ok && k < t->nlayers; k++) {
    const tvLayer* l = &t->layers[k];
    size_t bytes = ncell * tv_layer_type_size(l->type);
    ok = fwrite(l->data, 1, bytes, f) == bytes;
    pos += bytes;
    size_t pad = (size_t)(align_up(pos) - pos);
    if (ok && pad) ok = fwrite(zeros, 1, pad, f) == pad;
    pos += pad;
  }
  if (!ok) {
    int e = errno;
    tv_file_abort(f, tmp);
    return tv_error_set(err, TV_ERR_IO, "%s: write failed: %s", path, strerror(e));
  }
  return tv_file_commit(f, tmp, path, err);
}

/* check a whole image of a file; on success the terrain's layers point into `base` */
static tvTerrain* parse(unsigned char* base, uint64_t size, const char* name, int flags,
                        tvError* err) {
  if (size == 0) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: empty file (0 bytes), expected a terravol terrain", name);
    return NULL;
  }
  if (size < 8 || memcmp(base, magic, 8) != 0) {
    tv_error_set(
        err, TV_ERR_FORMAT,
        "%s: byte 0: wrong magic, expected \\x89TVT\\r\\n\\x1a\\n (not a terravol terrain file)",
        name);
    return NULL;
  }
  if (size < HEADER_BYTES) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: %llu bytes, shorter than the %d-byte header (cut file)",
                 name, (unsigned long long)size, HEADER_BYTES);
    return NULL;
  }
  uint32_t version = get_u32(base + 8), hbytes = get_u32(base + 12);
  if (version != TV_TERRAIN_FILE_VERSION) {
    tv_error_set(err, TV_ERR_UNSUPPORTED, "%s: byte 8: version %u, this build reads version %d",
                 name, version, TV_TERRAIN_FILE_VERSION);
    return NULL;
  }
  if (hbytes != HEADER_BYTES) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: byte 12: header size %u, expected %d", name, hbytes,
                 HEADER_BYTES);
    return NULL;
  }
  uint64_t file_bytes = get_u64(base + 104);
  if (file_bytes != size) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: file has %llu bytes, its header says %llu (%s)", name,
                 (unsigned long long)size, (unsigned long long)file_bytes,
                 size < file_bytes ? "cut file" : "trailing bytes");
    return NULL;
  }
  uint32_t nlayers = get_u32(base + 72), meta_bytes = get_u32(base + 76);
  uint64_t table_off = get_u64(base + 80), meta_off = get_u64(base + 88);
  if (table_off != HEADER_BYTES || nlayers < 1 || nlayers > TV_MAX_LAYERS ||
      meta_off != table_off + (uint64_t)nlayers * ENTRY_BYTES || meta_off + meta_bytes > size) {
    tv_error_set(err, TV_ERR_FORMAT,
                 "%s: byte 72: %u layers (expected 1 to %d), table at %llu, metadata at %llu + %u "
                 "bytes, inconsistent with a %llu-byte file",
                 name, nlayers, TV_MAX_LAYERS, (unsigned long long)table_off,
                 (unsigned long long)meta_off, meta_bytes, (unsigned long long)size);
    return NULL;
  }
  uint32_t crc = tv_crc32c(0, base, 124);
  crc = tv_crc32c(crc, base + table_off, (size_t)(meta_off + meta_bytes - table_off));
  if (crc != get_u32(base + 124)) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: header checksum 0x%08x, computed 0x%08x (corrupted file)",
                 name, get_u32(base + 124), crc);
    return NULL;
  }
  tvGrid g;
  g.nx = (int32_t)get_u32(base + 16);
  g.ny = (int32_t)get_u32(base + 20);
  g.cell = get_f64(base + 24);
  g.x0 = get_f64(base + 32);
  g.y0 = get_f64(base + 40);
  double geo[3];
  for (int k = 0; k < 3; k++) geo[k] = get_f64(base + 48 + 8 * k);
  tvError gerr;
  if (tv_grid_check(&g, 0.0, &gerr) != TV_OK || !tv_all_finite(geo, 3)) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: byte 16: %s", name,
                 tv_all_finite(geo, 3) ? gerr.msg : "geo origin is not finite");
    return NULL;
  }
  uint64_t ncell = (uint64_t)g.nx * (uint64_t)g.ny;
  tvTerrain* t = tv_terrain_alloc(&g, err);
  if (!t) return NULL;
  memcpy(t->geo_origin, geo, sizeof geo);
  uint64_t prev_end = align_up(meta_off + meta_bytes);
  if (get_u64(base + 96) != prev_end) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: byte 96: first data at %llu, expected %llu", name,
                 (unsigned long long)get_u64(base + 96), (unsigned long long)prev_end);
    tv_terrain_destroy(t);
    return NULL;
  }
  if (!zero_gap(base, meta_off + meta_bytes, prev_end)) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: bytes %llu to %llu: padding is not zero (corrupted file)",
                 name, (unsigned long long)(meta_off + meta_bytes), (unsigned long long)prev_end);
    tv_terrain_destroy(t);
    return NULL;
  }
  for (uint32_t k = 0; k < nlayers; k++) {
    const unsigned char* e = base + table_off + (size_t)k * ENTRY_BYTES;
    char lname[TV_LAYER_NAME_MAX + 1];
    memcpy(lname, e, sizeof lname);
    size_t nl = strnlen(lname, sizeof lname);
    tvLayerType type = (tvLayerType)get_u32(e + 32);
    uint64_t off = get_u64(e + 40), bytes = get_u64(e + 48);
    size_t tsz = tv_layer_type_size(type);
    long at = (long)(table_off + (uint64_t)k * ENTRY_BYTES);
    if (nl == 0 || nl == sizeof lname || tsz == 0) {
      tv_error_set(err, TV_ERR_FORMAT, "%s: byte %ld: layer %u has %s", name, at, k,
                   tsz == 0 ? "an unknown type" : "no NUL-terminated name");
      tv_terrain_destroy(t);
      return NULL;
    }
    if (off != prev_end || off % ALIGN != 0 || bytes != ncell * tsz || off + bytes > size) {
      tv_error_set(err, TV_ERR_FORMAT,
                   "%s: byte %ld: layer '%s' at %llu with %llu bytes, expected %llu bytes at %llu "
                   "inside the %llu-byte file",
                   name, at, lname, (unsigned long long)off, (unsigned long long)bytes,
                   (unsigned long long)(ncell * tsz), (unsigned long long)prev_end,
                   (unsigned long long)size);
      tv_terrain_destroy(t);
      return NULL;
    }
    if (!(flags & TV_LOAD_NO_VERIFY)) {
      uint32_t c = tv_crc32c(0, base + off, (size_t)bytes);
      if (c != get_u32(e + 56)) {
        tv_error_set(err, TV_ERR_FORMAT,
                     "%s: layer '%s' (bytes %llu to %llu): checksum 0x%08x, computed "
                     "0x%08x (corrupted file)",
                     name, lname, (unsigned long long)off, (unsigned long long)(off + bytes),
                     get_u32(e + 56), c);
        tv_terrain_destroy(t);
        return NULL;
      }
    }
    if (tv_terrain_attach_layer(t, lname, type, base + off, 0, err) != TV_OK) {
      tv_terrain_destroy(t);
      return NULL;
    }
    prev_end = align_up(off + bytes);
    if (prev_end > size || !zero_gap(base, off + bytes, prev_end)) {
      tv_error_set(err, TV_ERR_FORMAT, "%s: bytes %llu to %llu after layer '%s': padding is %s",
                   name, (unsigned long long)(off + bytes), (unsigned long long)prev_end, lname,
                   prev_end > size ? "missing (cut file)" : "not zero (corrupted file)");
      tv_terrain_destroy(t);
      return NULL;
    }
  }
  if (prev_end != size) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: layers end at %llu, the file at %llu", name,
                 (unsigned long long)prev_end, (unsigned long long)size);
    tv_terrain_destroy(t);
    return NULL;
  }
  // metadata: exactly meta_bytes of key NUL value NUL pairs
  const char* m = (const char*)base + meta_off;
  const char* mend = m + meta_bytes;
  while (m < mend) {
    const char* k = m;
    const char* kz = memchr(k, 0, (size_t)(mend - k));
    const char* v = kz ? kz + 1 : NULL;
    const char* vz = v && v < mend ? memchr(v, 0, (size_t)(mend - v)) : NULL;
    if (!vz || kz == k) {
      tv_error_set(err, TV_ERR_FORMAT, "%s: byte %llu: metadata entry is not key NUL value NUL",
                   name,
                   (unsigned long long)(meta_off + (uint64_t)(k - ((const char*)base + meta_off))));
      tv_terrain_destroy(t);
      return NULL;
    }
    if (tv_terrain_set_meta(t, k, v) != TV_OK) {
      tv_error_set(err, TV_ERR_FORMAT, "%s: more than %d metadata entries", name, TV_MAX_META);
      tv_terrain_destroy(t);
      return NULL;
    }
    m = vz + 1;
  }
  if (tv_terrain_commit(t, err) != TV_OK) {
    tv_terrain_destroy(t);
    return NULL;
  }
  return t;
}

tvTerrain* tv_terrain_load(const char* path, int flags, tvError* err) {
  if (!host_little_endian()) {
    tv_error_set(err, TV_ERR_UNSUPPORTED, "%s: terrain files are little-endian; this host is not",
                 path);
    return NULL;
  }
  int fd = open(path, O_RDONLY);
  if (fd < 0) {
    tv_error_set(err, TV_ERR_IO, "%s: cannot open: %s", path, strerror(errno));
    return NULL;
  }
  struct stat st;
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    tv_error_set(err, TV_ERR_IO, "%s: not a regular file", path);
    close(fd);
    return NULL;
  }
  uint64_t size = (uint64_t)st.st_size;
  if (size < HEADER_BYTES) {
    // too short to map usefully: read it to give the precise message
    unsigned char small[HEADER_BYTES];
    ssize_t n = read(fd, small, sizeof small);
    close(fd);
    parse(small, n > 0 ? (uint64_t)n : 0, path, flags, err);
    return NULL;
  }
  // private and writable: soil deformation writes copy-on-write pages, never the file
  void* base = mmap(NULL, (size_t)size, PROT_READ | PROT_WRITE, MAP_PRIVATE, fd, 0);
  close(fd);
  if (base == MAP_FAILED) {
    tv_error_set(err, TV_ERR_IO, "%s: cannot map %llu bytes: %s", path, (unsigned long long)size,
                 strerror(errno));
    return NULL;
  }
  tvTerrain* t = parse(base, size, path, flags, err);
  if (!t) {
    munmap(base, (size_t)size);
    return NULL;
  }
  t->map_base = base;
  t->map_len = (size_t)size;
  return t;
}

tvTerrain* tv_terrain_load_memory(const void* data, size_t size, const char* name, tvError* err) {
  if (!host_little_endian()) {
    tv_error_set(err, TV_ERR_UNSUPPORTED, "%s: terrain files are little-endian; this host is not",
                 name);
    return NULL;
  }
  // an anonymous private mapping: aligned like a file mapping and released the same way
  size_t len = size ? size : 1;
  void* base = mmap(NULL, len, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (base == MAP_FAILED) {
    tv_error_set(err, TV_ERR_NOMEM, "%s: cannot allocate %zu bytes", name, size);
    return NULL;
  }
  if (size) memcpy(base, data, size);
  tvTerrain* t = parse(base, size, name, 0, err);
  if (!t) {
    munmap(base, len);
    return NULL;
  }
  t->map_base = base;
  t->map_len = len;
  return t;
}

int64_t tv_terrain_layer_stats(const tvTerrain* t, int k, double* min, double* max, double* mean) {
  *min = *max = *mean = NAN;
  if (k < 0 || k >= t->nlayers) return 0;
  const tvLayer* l = &t->layers[k];
  size_t n = cells_of(&t->grid);
  double lo = INFINITY, hi = -INFINITY, sum = 0.0;
  int64_t cnt = 0;
  for (size_t c = 0; c < n; c++) {
    double v;
    switch (l->type) {
      case TV_LAYER_F32:
        v = ((const float*)l->data)[c];
        break;
      case TV_LAYER_U8:
        v = ((const uint8_t*)l->data)[c];
        break;
      case TV_LAYER_U16:
        v = ((const uint16_t*)l->data)[c];
        break;
      case TV_LAYER_U32:
        v = ((const uint32_t*)l->data)[c];
        break;
      default:
        v = NAN;
    }
    if (!isfinite(v)) continue;
    lo = v < lo ? v : lo;
    hi = v > hi ? v : hi;
    sum += v;
    cnt++;
  }
  if (cnt) {
    *min = lo;
    *max = hi;
    *mean = sum / (double)cnt;
  }
  return cnt;
}
