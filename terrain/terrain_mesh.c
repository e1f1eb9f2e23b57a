/* terrain_mesh.c: terrain meshes (OBJ, STL, PLY, glTF, DAE... through assimp) rasterised into
 * the grid by casting Embree rays down through cell centres. The only terrain file that sees
 * assimp or Embree types.
 *
 * Every mesh of every node is taken with its node's accumulated transform. A triangle is rock
 * when its node (or any ancestor), its mesh or its material has a name containing "rock" in
 * any case: the hit triangle of a ray decides whether its cell is rigid. Vertices are kept as
 * floats relative to the centre of the mesh's bounds, so meshes in UTM coordinates keep their
 * millimetres. */
#include <assimp/cimport.h>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <ctype.h>
#include <embree3/rtcore.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "terrain_import_internal.h"

struct tvTerrainMesh {
  RTCDevice device;
  RTCScene scene;
  uint8_t* rock; /* per triangle */
  double shift[3];
  tvTerrainMeshInfo info;
};

static int contains_rock(const char* s, size_t n) {
  for (size_t k = 0; k + 4 <= n; k++)
    if (tolower((unsigned char)s[k]) == 'r' && tolower((unsigned char)s[k + 1]) == 'o' &&
        tolower((unsigned char)s[k + 2]) == 'c' && tolower((unsigned char)s[k + 3]) == 'k')
      return 1;
  return 0;
}

static int name_rock(const struct aiString* s) {
  return contains_rock(s->data, s->length < 1024 ? s->length : 1024);
}

typedef struct Collect {
  const struct aiScene* scene;
  int up_y;
  double* v;   /* world vertices */
  uint32_t* t; /* triangles */
  uint8_t* rock;
  size_t nv, nt, cap_v, cap_t, cap_r;
  int objects, rock_objects;
  int failed;
} Collect;

static void mat_mul(const double a[16], const struct aiMatrix4x4* b, double out[16]) {
  const double bm[16] = {b->a1, b->a2, b->a3, b->a4, b->b1, b->b2, b->b3, b->b4,
                         b->c1, b->c2, b->c3, b->c4, b->d1, b->d2, b->d3, b->d4};
  for (int r = 0; r < 4; r++)
    for (int c = 0; c < 4; c++) {
      double s = 0;
      for (int k = 0; k < 4; k++) s += a[4 * r + k] * bm[4 * k + c];
      out[4 * r + c] = s;
    }
}

static int grow(void** p, size_t* cap, size_t need, size_t elem) {
  if (need <= *cap) return 1;
  size_t c = *cap ? *cap : 1024;
  while (c < need) c *= 2;
  void* q = realloc(*p, c * elem);
  if (!q) return 0;
  *p = q;
  *cap = c;
  return 1;
}

static void collect_node(Collect* c, const struct aiNode* node, const double parent[16],
                         int rock_above) {
  double m[16];
  mat_mul(parent, &node->mTransformation, m);
  int rock_node = rock_above || name_rock(&node->mName);
  for (unsigned k = 0; k < node->mNumMeshes && !c->failed; k++) {
    const struct aiMesh* mesh = c->scene->mMeshes[node->mMeshes[k]];
    int rock = rock_node || name_rock(&mesh->mName);
    if (!rock && mesh->mMaterialIndex < c->scene->mNumMaterials) {
      struct aiString mname;
      if (aiGetMaterialString(c->scene->mMaterials[mesh->mMaterialIndex], AI_MATKEY_NAME, &mname) ==
          aiReturn_SUCCESS)
        rock = name_rock(&mname);
    }
    size_t base = c->nv;
    if (!grow((void**)&c->v, &c->cap_v, c->nv + mesh->mNumVertices, 3 * sizeof(double))) {
      c->failed = 1;
      return;
    }
    for (unsigned q = 0; q < mesh->mNumVertices; q++) {
      const struct aiVector3D* p = &mesh->mVertices[q];
      double w[3];
      for (int r = 0; r < 3; r++)
        w[r] = m[4 * r] * p->x + m[4 * r + 1] * p->y + m[4 * r + 2] * p->z + m[4 * r + 3];
      double* o = c->v + 3 * c->nv++;
      // y-up files (glTF) turn z-up: (x, y, z) -> (x, -z, y), a proper rotation
      o[0] = w[0];
      o[1] = c->up_y ? -w[2] : w[1];
      o[2] = c->up_y ? w[1] : w[2];
    }
    size_t tris_before = c->nt;
    for (unsigned f = 0; f < mesh->mNumFaces; f++) {
      const struct aiFace* face = &mesh->mFaces[f];
      if (face->mNumIndices != 3) continue; /* points and lines have no surface */
      if (!grow((void**)&c->t, &c->cap_t, c->nt + 1, 3 * sizeof(uint32_t)) ||
          !grow((void**)&c->rock, &c->cap_r, c->nt + 1, 1)) {
        c->failed = 1;
        return;
      }
      int bad = 0;
      for (int r = 0; r < 3; r++) bad |= face->mIndices[r] >= mesh->mNumVertices;
      if (bad) continue;
      for (int r = 0; r < 3; r++) c->t[3 * c->nt + r] = (uint32_t)(base + face->mIndices[r]);
      c->rock[c->nt] = (uint8_t)rock;
      c->nt++;
    }
    if (c->nt > tris_before) {
      c->objects++;
      c->rock_objects += rock;
    }
  }
  for (unsigned k = 0; k < node->mNumChildren && !c->failed; k++)
    collect_node(c, node->mChildren[k], m, rock_node);
}

static void device_error(void* user, enum RTCError code, const char* str) {
  tvError* e = user;
  if (e && e->code == TV_OK) tv_error_set(e, TV_ERR_INVALID, "embree error %d: %s", (int)code, str);
}

static tvTerrainMesh* build(const struct aiScene* scene, const char* name, int up_y, tvError* err) {
  if (!scene || !scene->mRootNode) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: assimp: %s", name, aiGetErrorString());
    return NULL;
  }
  Collect c;
  memset(&c, 0, sizeof c);
  c.scene = scene;
  c.up_y = up_y;
  const double id[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  collect_node(&c, scene->mRootNode, id, 0);
  tvTerrainMesh* m = NULL;
  if (c.failed) {
    tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for the mesh", name);
    goto done;
  }
  if (c.nt == 0 || c.nv > UINT32_MAX) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: %s", name,
                 c.nt == 0 ? "no triangles (a mesh needs faces)" : "more than 2^32 vertices");
    goto done;
  }
  m = calloc(1, sizeof *m);
  if (!m) {
    tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory", name);
    goto done;
  }
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (size_t k = 0; k < c.nt; k++)
    for (int r = 0; r < 3; r++) {
      const double* p = c.v + 3 * (size_t)c.t[3 * k + r];
      for (int q = 0; q < 3; q++) {
        if (p[q] < lo[q]) lo[q] = p[q];
        if (p[q] > hi[q]) hi[q] = p[q];
      }
    }
  if (!tv_all_finite(lo, 3) || !tv_all_finite(hi, 3)) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: vertices with non-finite coordinates", name);
    free(m);
    m = NULL;
    goto done;
  }
  for (int q = 0; q < 3; q++) {
    m->shift[q] = 0.5 * (lo[q] + hi[q]);
    m->info.bounds[q] = lo[q];
    m->info.bounds[q + 3] = hi[q];
  }
  m->info.triangles = (int64_t)c.nt;
  m->info.objects = c.objects;
  m->info.rock_objects = c.rock_objects;
  for (size_t k = 0; k < c.nt; k++) m->info.rock_triangles += c.rock[k];
  m->device = rtcNewDevice("verbose=0");
  if (!m->device) {
    tv_error_set(err, TV_ERR_UNSUPPORTED, "%s: cannot create an Embree device (error %d)", name,
                 (int)rtcGetDeviceError(NULL));
    free(m);
    m = NULL;
    goto done;
  }
  tvError local;
  tv_error_clear(&local);
  rtcSetDeviceErrorFunction(m->device, device_error, &local);
  m->scene = rtcNewScene(m->device);
  rtcSetSceneFlags(m->scene, RTC_SCENE_FLAG_ROBUST);
  RTCGeometry g = rtcNewGeometry(m->device, RTC_GEOMETRY_TYPE_TRIANGLE);
  float* vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                      3 * sizeof(float), c.nv);
  unsigned* ib = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                         3 * sizeof(unsigned), c.nt);
  if (vb && ib) {
    for (size_t k = 0; k < c.nv; k++)
      for (int q = 0; q < 3; q++) vb[3 * k + q] = (float)(c.v[3 * k + q] - m->shift[q]);
    memcpy(ib, c.t, 3 * sizeof(unsigned) * c.nt);
    rtcCommitGeometry(g);
    rtcAttachGeometry(m->scene, g);
  }
  rtcReleaseGeometry(g);
  rtcCommitScene(m->scene);
  rtcSetDeviceErrorFunction(m->device, NULL, NULL);
  if (!vb || !ib || local.code != TV_OK) {
    tv_error_set(err, TV_ERR_NOMEM, "%s: BVH build failed: %s", name,
                 local.code != TV_OK ? local.msg : "out of memory");
    tv_terrain_mesh_destroy(m);
    m = NULL;
    goto done;
  }
  m->rock = c.rock;
  c.rock = NULL;
done:
  free(c.v);
  free(c.t);
  free(c.rock);
  return m;
}

/* triangulate only: assimp's other steps (welding, normals) cost time and change nothing here */
static const unsigned kFlags = aiProcess_Triangulate;

tvTerrainMesh* tv_terrain_mesh_load(const char* path, int up_y, tvError* err) {
  const struct aiScene* scene = aiImportFile(path, kFlags);
  if (!scene) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: assimp cannot read it: %s", path, aiGetErrorString());
    return NULL;
  }
  tvTerrainMesh* m = build(scene, path, up_y, err);
  aiReleaseImport(scene);
  return m;
}

tvTerrainMesh* tv_terrain_mesh_load_memory(const void* data, size_t size, const char* ext_hint,
                                           const char* name, int up_y, tvError* err) {
  if (size == 0 || size > UINT32_MAX) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: %zu bytes, expected a mesh", name, size);
    return NULL;
  }
  const struct aiScene* scene = aiImportFileFromMemory(data, (unsigned)size, kFlags, ext_hint);
  if (!scene) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: assimp cannot read it: %s", name, aiGetErrorString());
    return NULL;
  }
  tvTerrainMesh* m = build(scene, name, up_y, err);
  aiReleaseImport(scene);
  return m;
}

const tvTerrainMeshInfo* tv_terrain_mesh_info(const tvTerrainMesh* m) {
  return &m->info;
}

int tv_terrain_mesh_raster(const tvTerrainMesh* m, const tvGrid* g, const double origin[3],
                           int32_t i0, int32_t j0, int32_t i1, int32_t j1, double z_top,
                           double z_bottom, float* h, uint8_t* soil, int threads, tvError* err) {
  if (i1 <= i0 || j1 <= j0) return TV_OK;
  if (!(z_top > z_bottom))
    return tv_error_set(err, TV_ERR_INVALID, "mesh raster: empty z range [%g, %g]", z_bottom,
                        z_top);
  int32_t w = i1 - i0;
  // origins and heights relative to the mesh's own shift, in float as Embree wants them
  const float oz = (float)(z_top - m->shift[2]);
  const float len = (float)(z_top - z_bottom);
  const double zoff = m->shift[2] - origin[2];
#pragma omp parallel for num_threads(threads > 0 ? threads : 1) schedule(dynamic, 4)
  for (int32_t j = j0; j < j1; j++) {
    double y = origin[1] + g->y0 + (j + 0.5) * g->cell - m->shift[1];
    for (int32_t i = i0; i < i1; i += 16) {
      int n = i1 - i < 16 ? i1 - i : 16;
      struct RTCIntersectContext ctx;
      rtcInitIntersectContext(&ctx);
      struct RTCRayHit16 rh;
      _Alignas(64) int valid[16]; /* Embree reads the mask of a 16-ray packet with 64-byte loads */
      for (int k = 0; k < 16; k++) {
        int on = k < n;
        valid[k] = on ? -1 : 0;
        rh.ray.org_x[k] =
            on ? (float)(origin[0] + g->x0 + (i + k + 0.5) * g->cell - m->shift[0]) : 0.f;
        rh.ray.org_y[k] = (float)y;
        rh.ray.org_z[k] = oz;
        rh.ray.dir_x[k] = 0.f;
        rh.ray.dir_y[k] = 0.f;
        rh.ray.dir_z[k] = -1.f;
        rh.ray.tnear[k] = 0.f;
        rh.ray.tfar[k] = on ? len : 0.f;
        rh.ray.time[k] = 0.f;
        rh.ray.mask[k] = 0xFFFFFFFFu;
        rh.ray.id[k] = (unsigned)k;
        rh.ray.flags[k] = 0;
        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, m->scene, &ctx, &rh);
      // a ray exactly through a vertex or edge on the mesh's rim can miss by the tie rule of
      // the hit test; four rays a ten-thousandth of a cell around it settle it
      for (int k = 0; k < n; k++) {
        if (rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID) continue;
        for (int q = 0; q < 4 && rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID; q++) {
          struct RTCRayHit one;
          float e = (float)(1e-4 * g->cell);
          one.ray.org_x = rh.ray.org_x[k] + (q & 1 ? e : -e);
          one.ray.org_y = rh.ray.org_y[k] + (q & 2 ? e : -e);
          one.ray.org_z = oz;
          one.ray.dir_x = 0.f, one.ray.dir_y = 0.f, one.ray.dir_z = -1.f;
          one.ray.tnear = 0.f, one.ray.tfar = len, one.ray.time = 0.f;
          one.ray.mask = 0xFFFFFFFFu, one.ray.id = 0, one.ray.flags = 0;
          one.hit.geomID = RTC_INVALID_GEOMETRY_ID;
          rtcInitIntersectContext(&ctx);
          rtcIntersect1(m->scene, &ctx, &one);
          if (one.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
            rh.hit.geomID[k] = one.hit.geomID;
            rh.hit.primID[k] = one.hit.primID;
            rh.ray.tfar[k] = one.ray.tfar;
          }
        }
      }
      size_t row = (size_t)(j - j0) * (size_t)w + (size_t)(i - i0);
      for (int k = 0; k < n; k++) {
        int hit = rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
        // the hit height from the ray parameter: z = origin z - t (direction -z)
        h[row + k] = hit ? (float)((double)oz - (double)rh.ray.tfar[k] + zoff) : NAN;
        soil[row + k] = hit && m->rock[rh.hit.primID[k]] ? TV_SOIL_ROCK : TV_SOIL_DEFAULT;
      }
    }
  }
  return TV_OK;
}

void tv_terrain_mesh_destroy(tvTerrainMesh* m) {
  if (!m) return;
  if (m->scene) rtcReleaseScene(m->scene);
  if (m->device) rtcReleaseDevice(m->device);
  free(m->rock);
  free(m);
}
