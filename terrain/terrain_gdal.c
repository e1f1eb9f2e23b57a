/* terrain_gdal.c: DEM rasters read through GDAL (GeoTIFF and the other raster formats it
 * knows) and GeoTIFF export. The only terrain file that sees GDAL types.
 *
 * A DEM's geotransform (x = gt0 + col * gt1, y = gt3 + row * gt5 at pixel corners) places it;
 * rotated or sheared rasters are refused. Pixel values are heights in the file's units times
 * its band scale plus offset; pixels equal to the band's no-data value are no-data. Samples are
 * taken at pixel centres (GDAL's pixel-is-area convention), so a grid whose cells are the
 * pixels reproduces the raster exactly. */
#include <cpl_conv.h>
#include <cpl_error.h>
#include <cpl_vsi.h>
#include <gdal.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "terrain_import_internal.h"

struct tvDem {
  tvDemInfo info;
  double gt[6];
  float* z; /* ny rows of nx, in file order (north first when gt5 < 0) */
};

static const char* gdal_message(void) {
  const char* m = CPLGetLastErrorMsg();
  return m && *m ? m : "unknown GDAL error";
}

static tvDem* read_dataset(GDALDatasetH ds, const char* name, tvError* err) {
  int nx = GDALGetRasterXSize(ds), ny = GDALGetRasterYSize(ds);
  if (nx < 1 || ny < 1 || GDALGetRasterCount(ds) < 1) {
    tv_error_set(err, TV_ERR_FORMAT,
                 "%s: %d x %d pixels in %d bands, expected a raster with one height band", name, nx,
                 ny, GDALGetRasterCount(ds));
    return NULL;
  }
  double gt[6];
  if (GDALGetGeoTransform(ds, gt) != CE_None) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: no geotransform: the pixel size and position are unknown",
                 name);
    return NULL;
  }
  if (gt[2] != 0.0 || gt[4] != 0.0 || !(gt[1] > 0) || !(gt[5] != 0) || !tv_all_finite(gt, 6)) {
    tv_error_set(err, TV_ERR_UNSUPPORTED,
                 "%s: geotransform %g %g %g %g %g %g, expected north-up or south-up pixels "
                 "(no rotation)",
                 name, gt[0], gt[1], gt[2], gt[3], gt[4], gt[5]);
    return NULL;
  }
  tvGrid probe = {nx, ny, 1.0, 0, 0};
  if (tv_grid_check(&probe, 8.0, err) != TV_OK) return NULL;
  tvDem* d = calloc(1, sizeof *d);
  float* z = d ? malloc(sizeof(float) * (size_t)nx * (size_t)ny) : NULL;
  if (!z) {
    free(d);
    tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for %d x %d pixels", name, nx, ny);
    return NULL;
  }
  d->z = z;
  memcpy(d->gt, gt, sizeof gt);
  GDALRasterBandH band = GDALGetRasterBand(ds, 1);
  if (GDALRasterIO(band, GF_Read, 0, 0, nx, ny, z, nx, ny, GDT_Float32, 0, 0) != CE_None) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: reading the pixels failed: %s", name, gdal_message());
    tv_terrain_dem_destroy(d);
    return NULL;
  }
  int has_nd = 0, has_scale = 0, has_off = 0;
  double nd = GDALGetRasterNoDataValue(band, &has_nd);
  double scale = GDALGetRasterScale(band, &has_scale), off = GDALGetRasterOffset(band, &has_off);
  if (!has_scale || !isfinite(scale)) scale = 1.0;
  if (!has_off || !isfinite(off)) off = 0.0;
  float ndf = (float)nd;
  double lo = INFINITY, hi = -INFINITY;
  int64_t nodata = 0;
  for (size_t k = 0; k < (size_t)nx * (size_t)ny; k++) {
    if ((has_nd && z[k] == ndf) || !isfinite(z[k])) {
      z[k] = NAN;
      nodata++;
      continue;
    }
    z[k] = (float)(z[k] * scale + off);
    lo = z[k] < lo ? z[k] : lo;
    hi = z[k] > hi ? z[k] : hi;
  }
  tvDemInfo* in = &d->info;
  in->nx = nx;
  in->ny = ny;
  in->pixel_x = gt[1];
  in->pixel_y = fabs(gt[5]);
  in->left = gt[0];
  in->bottom = gt[5] < 0 ? gt[3] + ny * gt[5] : gt[3];
  in->zmin = lo <= hi ? lo : NAN;
  in->zmax = lo <= hi ? hi : NAN;
  in->nodata_pixels = nodata;
  snprintf(in->detail, sizeof in->detail, "%s %d x %d %s, pixel %.9g x %.9g m",
           GDALGetDriverShortName(GDALGetDatasetDriver(ds)), nx, ny,
           GDALGetDataTypeName(GDALGetRasterDataType(band)), in->pixel_x, in->pixel_y);
  return d;
}

static tvDem* open_path(const char* path, const char* name, tvError* err) {
  GDALAllRegister();
  // quiet: GDAL's messages would go to stderr; the last one becomes ours instead
  CPLPushErrorHandler(CPLQuietErrorHandler);
  CPLErrorReset();
  GDALDatasetH ds = GDALOpenEx(path, GDAL_OF_RASTER | GDAL_OF_READONLY, NULL, NULL, NULL);
  tvDem* d = NULL;
  if (!ds)
    tv_error_set(err, TV_ERR_FORMAT, "%s: GDAL cannot read it as a raster: %s", name,
                 gdal_message());
  else {
    d = read_dataset(ds, name, err);
    GDALClose(ds);
  }
  CPLPopErrorHandler();
  return d;
}

tvDem* tv_terrain_dem_load(const char* path, tvError* err) {
  FILE* f = fopen(path, "rb");
  if (!f) {
    tv_error_set(err, TV_ERR_IO, "%s: cannot open", path);
    return NULL;
  }
  int c = fgetc(f);
  fclose(f);
  if (c == EOF) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: empty file (0 bytes), expected a raster", path);
    return NULL;
  }
  return open_path(path, path, err);
}

tvDem* tv_terrain_dem_load_memory(const void* data, size_t size, const char* name, tvError* err) {
  if (size == 0) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: empty file (0 bytes), expected a raster", name);
    return NULL;
  }
  GDALAllRegister();
  char mem[96];
  snprintf(mem, sizeof mem, "/vsimem/tv_dem_%p.tif", (const void*)&mem);
  VSILFILE* vf = VSIFileFromMemBuffer(mem, (GByte*)(uintptr_t)data, (vsi_l_offset)size, FALSE);
  if (!vf) {
    tv_error_set(err, TV_ERR_NOMEM, "%s: GDAL cannot wrap the bytes", name);
    return NULL;
  }
  VSIFCloseL(vf);
  tvDem* d = open_path(mem, name, err);
  VSIUnlink(mem);
  return d;
}

const tvDemInfo* tv_terrain_dem_info(const tvDem* d) {
  return &d->info;
}

static float pixel(const tvDem* d, int32_t c, int32_t r) {
  return d->z[(size_t)r * d->info.nx + c];
}

int tv_terrain_dem_sample(const tvDem* d, const tvGrid* g, const double origin[3], int32_t i0,
                          int32_t j0, int32_t i1, int32_t j1, float* h, int threads, tvError* err) {
  (void)err;
  const int32_t nx = d->info.nx, ny = d->info.ny;
  int32_t w = i1 - i0;
#pragma omp parallel for num_threads(threads > 0 ? threads : 1) schedule(static)
  for (int32_t j = j0; j < j1; j++) {
    double y = origin[1] + g->y0 + (j + 0.5) * g->cell;
    // fractional row of pixel centres: 0 at the first row's centre
    double v = (y - d->gt[3]) / d->gt[5] - 0.5;
    for (int32_t i = i0; i < i1; i++) {
      double x = origin[0] + g->x0 + (i + 0.5) * g->cell;
      double u = (x - d->gt[0]) / d->gt[1] - 0.5;
      float* out = &h[(size_t)(j - j0) * (size_t)w + (size_t)(i - i0)];
      if (!(u >= -0.5 && u < nx - 0.5 && v >= -0.5 && v < ny - 0.5)) {
        *out = NAN;
        continue;
      }
      double uc = u < 0 ? 0 : u > nx - 1 ? nx - 1 : u;
      double vc = v < 0 ? 0 : v > ny - 1 ? ny - 1 : v;
      int32_t c0 = (int32_t)floor(uc), r0 = (int32_t)floor(vc);
      double fu = uc - c0, fv = vc - r0;
      // centres that coincide with a cell's give the pixel itself, bit for bit
      if (fu < 1e-6) fu = 0;
      if (fu > 1 - 1e-6) fu = 0, c0++;
      if (fv < 1e-6) fv = 0;
      if (fv > 1 - 1e-6) fv = 0, r0++;
      if (c0 > nx - 1) c0 = nx - 1;
      if (r0 > ny - 1) r0 = ny - 1;
      int32_t c1 = c0 + 1 < nx ? c0 + 1 : c0, r1 = r0 + 1 < ny ? r0 + 1 : r0;
      double s = 0, ws = 0;
      int bad = 0;
      const double wgt[4] = {(1 - fu) * (1 - fv), fu * (1 - fv), (1 - fu) * fv, fu * fv};
      const float val[4] = {pixel(d, c0, r0), pixel(d, c1, r0), pixel(d, c0, r1), pixel(d, c1, r1)};
      for (int k = 0; k < 4; k++) {
        if (wgt[k] == 0) continue;
        if (isnan(val[k])) bad = 1;
        s += wgt[k] * val[k];
        ws += wgt[k];
      }
      double z;
      if (!bad)
        z = s / ws;
      else
        z = pixel(d, fu < 0.5 ? c0 : c1, fv < 0.5 ? r0 : r1); /* next to no-data: nearest pixel */
      *out = (float)(z - origin[2]);
    }
  }
  return TV_OK;
}

void tv_terrain_dem_destroy(tvDem* d) {
  if (!d) return;
  free(d->z);
  free(d);
}

int tv_terrain_export_geotiff(const tvTerrain* t, const char* path, tvError* err) {
  const tvGrid* g = tv_terrain_grid(t);
  const float* h = tv_terrain_heights_const(t);
  double geo[3];
  tv_terrain_geo_origin(t, geo);
  GDALAllRegister();
  GDALDriverH drv = GDALGetDriverByName("GTiff");
  if (!drv) return tv_error_set(err, TV_ERR_UNSUPPORTED, "%s: this GDAL has no GTiff driver", path);
  float* row = malloc(sizeof(float) * (size_t)g->nx);
  if (!row) return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", path);
  char mem[96];
  snprintf(mem, sizeof mem, "/vsimem/tv_export_%p.tif", (void*)row);
  CPLPushErrorHandler(CPLQuietErrorHandler);
  CPLErrorReset();
  int rc = TV_OK;
  GDALDatasetH ds = GDALCreate(drv, mem, g->nx, g->ny, 1, GDT_Float32, NULL);
  if (!ds)
    rc = tv_error_set(err, TV_ERR_IO, "%s: GDAL cannot create a GeoTIFF: %s", path, gdal_message());
  if (rc == TV_OK) {
    // north up: the first row is the top one, j = ny - 1
    double gt[6] = {geo[0] + g->x0, g->cell, 0, geo[1] + g->y0 + g->ny * g->cell, 0, -g->cell};
    GDALSetGeoTransform(ds, gt);
    GDALSetMetadataItem(ds, "TERRAVOL_HEIGHTS", "world z in m: local height plus the geo origin z",
                        NULL);
    GDALRasterBandH band = GDALGetRasterBand(ds, 1);
    GDALSetRasterNoDataValue(band, NAN);
    for (int32_t r = 0; r < g->ny && rc == TV_OK; r++) {
      const float* src = h + (size_t)(g->ny - 1 - r) * (size_t)g->nx;
      for (int32_t i = 0; i < g->nx; i++) row[i] = (float)(src[i] + geo[2]);
      if (GDALRasterIO(band, GF_Write, 0, r, g->nx, 1, row, g->nx, 1, GDT_Float32, 0, 0) != CE_None)
        rc = tv_error_set(err, TV_ERR_IO, "%s: writing row %d failed: %s", path, r, gdal_message());
    }
    GDALClose(ds);
  }
  CPLPopErrorHandler();
  free(row);
  vsi_l_offset len = 0;
  GByte* bytes = rc == TV_OK ? VSIGetMemFileBuffer(mem, &len, TRUE) : NULL;
  VSIUnlink(mem);
  if (rc != TV_OK) return rc;
  if (!bytes) return tv_error_set(err, TV_ERR_IO, "%s: GDAL produced no file", path);
  // the bytes go out through the project's temporary-then-rename path like every output
  char tmp[4096 + 64];
  FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
  if (!f) {
    CPLFree(bytes);
    return err ? err->code : TV_ERR_IO;
  }
  size_t wrote = fwrite(bytes, 1, (size_t)len, f);
  CPLFree(bytes);
  if (wrote != (size_t)len) {
    tv_file_abort(f, tmp);
    return tv_error_set(err, TV_ERR_IO, "%s: write failed", path);
  }
  return tv_file_commit(f, tmp, path, err);
}
