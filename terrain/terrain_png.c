/* terrain_png.c: a quick-look image of a terrain's heights through libpng. The only terrain
 * file that sees libpng types. */
#include <png.h>
#include <setjmp.h>
#include <stdlib.h>

#include "terrain_internal.h"

int tv_terrain_export_png(const tvTerrain* t, const char* path, tvError* err) {
  const tvGrid* g = tv_terrain_grid(t);
  uint8_t* img = tv_terrain_grey_image(t, err);
  if (!img) return err ? err->code : TV_ERR_NOMEM;
  char tmp[4096 + 64];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) {
    free(img);
    return err ? err->code : TV_ERR_IO;
  }
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
  png_infop info = png ? png_create_info_struct(png) : NULL;
  if (!png || !info) {
    png_destroy_write_struct(&png, &info);
    tv_file_abort(f, tmp);
    free(img);
    return tv_error_set(err, TV_ERR_NOMEM, "%s: libpng: out of memory", path);
  }
  // libpng reports errors by longjmp back here
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    tv_file_abort(f, tmp);
    free(img);
    return tv_error_set(err, TV_ERR_IO, "%s: libpng failed writing the image", path);
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, (png_uint_32)g->nx, (png_uint_32)g->ny, 8, PNG_COLOR_TYPE_GRAY,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int32_t r = 0; r < g->ny; r++) png_write_row(png, img + (size_t)r * (size_t)g->nx);
  png_write_end(png, NULL);
  png_destroy_write_struct(&png, &info);
  free(img);
  return tv_file_commit(f, tmp, path, err);
}
