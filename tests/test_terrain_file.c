/* test_terrain_file.c: the terrain file (terrain_file.c, terrain_crc.c): round trips byte for
 * byte, every flipped byte and every cut refused, copy-on-write mapping, the checksum. */
#define _DEFAULT_SOURCE
#include <string.h>

#include "terrain_internal.h"
#include "test_files.h"
#include "test_util.h"

/* a small terrain with every layer type, no-data cells and metadata */
static tvTerrain* sample_terrain(void) {
  tvGrid g = {13, 7, 0.25, -1.5, 2.0};
  tvError err;
  tvTerrain* t = tv_terrain_create(&g, &err);
  assert_non_null(t);
  float* h = tv_terrain_heights(t);
  for (int k = 0; k < 13 * 7; k++) h[k] = k % 11 == 0 ? NAN : (float)(0.01 * k - 0.3);
  uint8_t* s = tv_terrain_add_layer(t, TV_LAYER_SOIL, TV_LAYER_U8, &err);
  uint16_t* u16 = tv_terrain_add_layer(t, "u16", TV_LAYER_U16, &err);
  uint32_t* c = tv_terrain_add_layer(t, TV_LAYER_COUNT, TV_LAYER_U32, &err);
  assert_non_null(s);
  assert_non_null(u16);
  assert_non_null(c);
  for (int k = 0; k < 13 * 7; k++)
    s[k] = k % 5 == 0 ? TV_SOIL_ROCK : 0, u16[k] = (uint16_t)(k * 700),
    c[k] = (uint32_t)k * 100000u;
  const double geo[3] = {512768.0, 5403699.0, 12.5};
  tv_terrain_set_geo_origin(t, geo);
  tv_terrain_set_meta(t, "import.stat", "mean");
  tv_terrain_set_meta(t, "note", "a value with spaces, commas; and = signs");
  assert_int_equal(tv_terrain_commit(t, &err), TV_OK);
  return t;
}

static void assert_same_terrain(const tvTerrain* a, const tvTerrain* b) {
  const tvGrid *ga = tv_terrain_grid(a), *gb = tv_terrain_grid(b);
  assert_int_equal(ga->nx, gb->nx);
  assert_int_equal(ga->ny, gb->ny);
  assert_true(ga->cell == gb->cell && ga->x0 == gb->x0 && ga->y0 == gb->y0);
  double oa[3], ob[3];
  tv_terrain_geo_origin(a, oa);
  tv_terrain_geo_origin(b, ob);
  assert_memory_equal(oa, ob, sizeof oa);
  assert_int_equal(tv_terrain_layer_count(a), tv_terrain_layer_count(b));
  for (int k = 0; k < tv_terrain_layer_count(a); k++) {
    tvLayerType ta, tb;
    const char* na = tv_terrain_layer_info(a, k, &ta);
    const char* nb = tv_terrain_layer_info(b, k, &tb);
    assert_string_equal(na, nb);
    assert_int_equal(ta, tb);
    assert_memory_equal(tv_terrain_layer_const(a, na, NULL), tv_terrain_layer_const(b, nb, NULL),
                        (size_t)ga->nx * ga->ny * tv_layer_type_size(ta));
  }
  assert_int_equal(tv_terrain_meta_count(a), tv_terrain_meta_count(b));
  for (int k = 0; k < tv_terrain_meta_count(a); k++) {
    const char *ka, *va;
    tv_terrain_meta_at(a, k, &ka, &va);
    assert_non_null(tv_terrain_get_meta(b, ka));
    assert_string_equal(tv_terrain_get_meta(b, ka), va);
  }
}

/* write, read, write again: the same bytes; and the same content */
static void round_trip(void** state) {
  (void)state;
  char dir[256], p1[512], p2[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvTerrain* t = sample_terrain();
  tvError err;
  assert_int_equal(tv_terrain_save(t, scratch_path(dir, "a.tvt", p1, sizeof p1), &err), TV_OK);
  tvTerrain* r = tv_terrain_load(p1, 0, &err);
  assert_non_null(r);
  assert_same_terrain(t, r);
  assert_int_equal(tv_terrain_save(r, scratch_path(dir, "b.tvt", p2, sizeof p2), &err), TV_OK);
  assert_true(same_bytes(p1, p2));
  // the loaded terrain is committed: queries may use its tiles at once
  assert_true(tv_terrain_max_over(r, 0, 0, 12, 6) == tv_terrain_max_over(t, 0, 0, 12, 6));
  // no temporary file is left behind
  size_t n;
  char tmp[600];
  snprintf(tmp, sizeof tmp, "%s.tmp.%ld", p1, (long)getpid());
  assert_null(read_bytes(tmp, &n));
  tv_terrain_destroy(r);
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

/* every single flipped byte, and every cut, is refused with one line naming the file */
static void corruption_refused(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvTerrain* t = sample_terrain();
  tvError err;
  assert_int_equal(tv_terrain_save(t, scratch_path(dir, "a.tvt", p, sizeof p), &err), TV_OK);
  size_t n;
  unsigned char* bytes = read_bytes(p, &n);
  assert_non_null(bytes);
  assert_true(n > 1000);
  for (size_t k = 0; k < n; k++) {
    for (int bit = 0; bit < 8; bit += 7) {
      bytes[k] ^= (unsigned char)(1u << bit);
      tvTerrain* bad = tv_terrain_load_memory(bytes, n, "flipped.tvt", &err);
      if (bad) print_error("byte %zu bit %d flipped and accepted\n", k, bit);
      assert_null(bad);
      assert_non_null(strstr(err.msg, "flipped.tvt"));
      assert_null(strchr(err.msg, '\n'));
      bytes[k] ^= (unsigned char)(1u << bit);
    }
  }
  for (size_t len = 0; len < n; len++) {
    tvTerrain* bad = tv_terrain_load_memory(bytes, len, "cut.tvt", &err);
    assert_null(bad);
  }
  // a cut file on disk, through the mapping path
  char cut[512];
  write_bytes(scratch_path(dir, "cut.tvt", cut, sizeof cut), bytes, n - 100);
  assert_null(tv_terrain_load(cut, 0, &err));
  assert_non_null(strstr(err.msg, "cut file"));
  // the intact bytes load
  tvTerrain* ok = tv_terrain_load_memory(bytes, n, "ok.tvt", &err);
  assert_non_null(ok);
  tv_terrain_destroy(ok);
  free(bytes);
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

static void bad_files(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvError err;
  write_bytes(scratch_path(dir, "empty.tvt", p, sizeof p), "", 0);
  assert_null(tv_terrain_load(p, 0, &err));
  assert_non_null(strstr(err.msg, "empty file"));
  write_text(scratch_path(dir, "text.tvt", p, sizeof p),
             "this is not a terrain, but it is long enough to hold a header of "
             "one hundred and twenty-eight bytes, which it must not be mistaken for.....");
  assert_null(tv_terrain_load(p, 0, &err));
  assert_non_null(strstr(err.msg, "wrong magic"));
  assert_null(tv_terrain_load(scratch_path(dir, "missing.tvt", p, sizeof p), 0, &err));
  assert_int_equal(err.code, TV_ERR_IO);
  // another version is named as such
  tvTerrain* t = sample_terrain();
  assert_int_equal(tv_terrain_save(t, scratch_path(dir, "v.tvt", p, sizeof p), &err), TV_OK);
  size_t n;
  unsigned char* b = read_bytes(p, &n);
  b[8] = 2;
  assert_null(tv_terrain_load_memory(b, n, "v2.tvt", &err));
  assert_non_null(strstr(err.msg, "version 2"));
  free(b);
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

/* the mapping is private: writing heights of a loaded terrain never reaches the file; without
 * verification a corrupted layer loads (the header is still checked) */
static void copy_on_write_and_no_verify(void** state) {
  (void)state;
  char dir[256], p[512];
  assert_non_null(scratch_dir(dir, sizeof dir));
  tvTerrain* t = sample_terrain();
  tvError err;
  assert_int_equal(tv_terrain_save(t, scratch_path(dir, "a.tvt", p, sizeof p), &err), TV_OK);
  size_t n0;
  unsigned char* before = read_bytes(p, &n0);
  tvTerrain* r = tv_terrain_load(p, 0, &err);
  assert_non_null(r);
  float* h = tv_terrain_heights(r);
  for (int k = 0; k < 13 * 7; k++) h[k] = 42.0f;
  assert_int_equal(tv_terrain_commit(r, &err), TV_OK);
  assert_true(tv_terrain_height_at(r, -1.4, 2.1) == 42.0);
  size_t n1;
  unsigned char* after = read_bytes(p, &n1);
  assert_int_equal(n0, n1);
  assert_memory_equal(before, after, n0);
  tv_terrain_destroy(r);
  // flip a byte in the last layer's data: refused when verified, loaded when not
  after[n1 - 64 - 1 - 10] ^= 1;
  FILE* f = fopen(p, "wb");
  fwrite(after, 1, n1, f);
  fclose(f);
  assert_null(tv_terrain_load(p, 0, &err));
  assert_non_null(strstr(err.msg, "checksum"));
  r = tv_terrain_load(p, TV_LOAD_NO_VERIFY, &err);
  assert_non_null(r);
  tv_terrain_destroy(r);
  free(before);
  free(after);
  tv_terrain_destroy(t);
  scratch_remove(dir);
}

/* CRC-32C: the check value of the standard, and the hardware path equal to the table path */
static void checksum(void** state) {
  (void)state;
  assert_int_equal(tv_crc32c(0, "123456789", 9), 0xE3069283u);
  assert_int_equal(tv_crc32c_sw(0, "123456789", 9), 0xE3069283u);
  unsigned char buf[4099];
  tvRng r;
  tv_rng_seed(&r, 5);
  for (size_t k = 0; k < sizeof buf; k++) buf[k] = (unsigned char)tv_rng_next(&r);
  for (size_t len = 0; len < sizeof buf; len += 37) {
    assert_int_equal(tv_crc32c(0, buf, len), tv_crc32c_sw(0, buf, len));
    // continuing a CRC over a split equals the CRC of the whole
    uint32_t part = tv_crc32c(0, buf, len / 3);
    assert_int_equal(tv_crc32c(part, buf + len / 3, len - len / 3), tv_crc32c(0, buf, len));
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(round_trip), cmocka_unit_test(corruption_refused),
      cmocka_unit_test(bad_files),  cmocka_unit_test(copy_on_write_and_no_verify),
      cmocka_unit_test(checksum),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
