/* terrain_export.c: a terrain written as a mesh (PLY, OBJ) or a grey image (PGM), and the
 * choice of writer by extension. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "terrain_internal.h"

uint8_t* tv_terrain_grey_image(const tvTerrain* t, tvError* err) {
  const tvGrid* g = &t->grid;
  const float* h = tv_terrain_heights_const(t);
  size_t n = (size_t)g->nx * (size_t)g->ny;
  uint8_t* img = malloc(n ? n : 1);
  if (!img) {
    tv_error_set(err, TV_ERR_NOMEM, "image: out of memory for %d x %d pixels", g->nx, g->ny);
    return NULL;
  }
  double lo, hi;
  tv_terrain_height_range(t, &lo, &hi);
  double span = hi - lo;
  for (int32_t r = 0; r < g->ny; r++) {
    const float* src = h + (size_t)(g->ny - 1 - r) * (size_t)g->nx;
    uint8_t* dst = img + (size_t)r * (size_t)g->nx;
    for (int32_t i = 0; i < g->nx; i++) {
      if (!isfinite(src[i]))
        dst[i] = 0;
      else if (!(span > 0))
        dst[i] = 128;
      else
        dst[i] = (uint8_t)(1 + lround(254.0 * (src[i] - lo) / span));
    }
  }
  return img;
}

int tv_terrain_export_pgm(const tvTerrain* t, const char* path, tvError* err) {
  uint8_t* img = tv_terrain_grey_image(t, err);
  if (!img) return err ? err->code : TV_ERR_NOMEM;
  char tmp[4096 + 64];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) {
    free(img);
    return err ? err->code : TV_ERR_IO;
  }
  fprintf(f, "P5\n%d %d\n255\n", t->grid.nx, t->grid.ny);
  fwrite(img, 1, (size_t)t->grid.nx * (size_t)t->grid.ny, f);
  free(img);
  return tv_file_commit(f, tmp, path, err);
}

/* vertex numbers of the cells with data (UINT32_MAX for none); returns the vertex count */
static int64_t number_vertices(const tvTerrain* t, uint32_t* id, int64_t* faces) {
  const tvGrid* g = &t->grid;
  const float* h = tv_terrain_heights_const(t);
  int64_t nv = 0, nf = 0;
  for (size_t c = 0; c < (size_t)g->nx * (size_t)g->ny; c++)
    id[c] = isfinite(h[c]) ? (uint32_t)nv++ : UINT32_MAX;
  for (int32_t j = 0; j + 1 < g->ny; j++)
    for (int32_t i = 0; i + 1 < g->nx; i++) {
      size_t a = (size_t)j * g->nx + i;
      int k = (id[a] != UINT32_MAX) + (id[a + 1] != UINT32_MAX) + (id[a + g->nx] != UINT32_MAX) +
              (id[a + g->nx + 1] != UINT32_MAX);
      nf += k == 4 ? 2 : k == 3 ? 1 : 0;
    }
  *faces = nf;
  return nv;
}

/* the triangles of square (i, j), counter-clockwise seen from above; returns how many */
static int square_faces(const tvGrid* g, const uint32_t* id, int32_t i, int32_t j,
                        uint32_t f[2][3]) {
  size_t a = (size_t)j * g->nx + i;
  uint32_t q[4] = {id[a], id[a + 1], id[a + g->nx + 1], id[a + g->nx]}; /* ccw: sw, se, ne, nw */
  int missing = -1, n = 0;
  for (int k = 0; k < 4; k++)
    if (q[k] == UINT32_MAX) missing = missing < 0 ? k : 4, n++;
  if (n == 0) {
    f[0][0] = q[0], f[0][1] = q[1], f[0][2] = q[2];
    f[1][0] = q[0], f[1][1] = q[2], f[1][2] = q[3];
    return 2;
  }
  if (n == 1) {
    int o = 0;
    for (int k = 1; k <= 3; k++) f[0][o++] = q[(missing + k) % 4];
    return 1;
  }
  return 0;
}

static void put_f32(unsigned char* p, float v) {
  uint32_t u;
  memcpy(&u, &v, 4);
  for (int k = 0; k < 4; k++) p[k] = (unsigned char)(u >> (8 * k));
}

static void put_u32(unsigned char* p, uint32_t u) {
  for (int k = 0; k < 4; k++) p[k] = (unsigned char)(u >> (8 * k));
}

static int export_mesh(const tvTerrain* t, const char* path, int ply, tvError* err) {
  const tvGrid* g = &t->grid;
  const float* h = tv_terrain_heights_const(t);
  size_t n = (size_t)g->nx * (size_t)g->ny;
  if (n >= UINT32_MAX)
    return tv_error_set(err, TV_ERR_INVALID, "%s: %zu cells, a mesh holds at most 2^32 - 1", path,
                        n);
  uint32_t* id = malloc(sizeof(uint32_t) * (n ? n : 1));
  if (!id) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", path);
  int64_t nf;
  int64_t nv = number_vertices(t, id, &nf);
  char tmp[4096 + 64];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) {
    free(id);
    return err ? err->code : TV_ERR_IO;
  }
  double geo[3];
  tv_terrain_geo_origin(t, geo);
  if (ply)
    fprintf(f,
            "ply\nformat binary_little_endian 1.0\ncomment terravol terrain: local coordinates "
            "(m), geo origin "
            "%.17g %.17g %.17g\nelement vertex %lld\nproperty float x\nproperty float y\nproperty "
            "float z\n"
            "element face %lld\nproperty list uchar int vertex_indices\nend_header\n",
            geo[0], geo[1], geo[2], (long long)nv, (long long)nf);
  else
    fprintf(f,
            "# terravol terrain: local coordinates (m), geo origin %.17g %.17g %.17g\n# %lld "
            "vertices, %lld "
            "triangles\no terrain\n",
            geo[0], geo[1], geo[2], (long long)nv, (long long)nf);
  for (int32_t j = 0; j < g->ny; j++)
    for (int32_t i = 0; i < g->nx; i++) {
      size_t c = (size_t)j * g->nx + i;
      if (id[c] == UINT32_MAX) continue;
      float x = (float)(g->x0 + (i + 0.5) * g->cell), y = (float)(g->y0 + (j + 0.5) * g->cell);
      if (ply) {
        unsigned char b[12];
        put_f32(b, x);
        put_f32(b + 4, y);
        put_f32(b + 8, h[c]);
        fwrite(b, 1, 12, f);
      } else {
        fprintf(f, "v %.9g %.9g %.9g\n", x, y, h[c]);
      }
    }
  for (int32_t j = 0; j + 1 < g->ny; j++)
    for (int32_t i = 0; i + 1 < g->nx; i++) {
      uint32_t fc[2][3];
      int k = square_faces(g, id, i, j, fc);
      for (int q = 0; q < k; q++) {
        if (ply) {
          unsigned char b[13];
          b[0] = 3;
          for (int r = 0; r < 3; r++) put_u32(b + 1 + 4 * r, fc[q][r]);
          fwrite(b, 1, 13, f);
        } else {
          fprintf(f, "f %u %u %u\n", fc[q][0] + 1, fc[q][1] + 1, fc[q][2] + 1);
        }
      }
    }
  free(id);
  return tv_file_commit(f, tmp, path, err);
}

int tv_terrain_export_ply(const tvTerrain* t, const char* path, tvError* err) {
  return export_mesh(t, path, 1, err);
}
int tv_terrain_export_obj(const tvTerrain* t, const char* path, tvError* err) {
  return export_mesh(t, path, 0, err);
}

int tv_terrain_export(const tvTerrain* t, const char* path, tvError* err) {
  const char* slash = strrchr(path, '/');
  const char* dot = strrchr(slash ? slash : path, '.');
  const char* ext = dot ? dot + 1 : "";
  if (strcasecmp(ext, "ply") == 0) return tv_terrain_export_ply(t, path, err);
  if (strcasecmp(ext, "obj") == 0) return tv_terrain_export_obj(t, path, err);
  if (strcasecmp(ext, "tif") == 0 || strcasecmp(ext, "tiff") == 0)
    return tv_terrain_export_geotiff(t, path, err);
  if (strcasecmp(ext, "png") == 0) return tv_terrain_export_png(t, path, err);
  if (strcasecmp(ext, "pgm") == 0) return tv_terrain_export_pgm(t, path, err);
  return tv_error_set(err, TV_ERR_INVALID,
                      "%s: extension '%s', expected .ply, .obj, .tif, .png or .pgm", path, ext);
}
