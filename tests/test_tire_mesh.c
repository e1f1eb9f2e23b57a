/* test_tire_mesh.c: mesh wheels: loading through assimp in several formats, welding, topology
 * counts, options, errors, and Embree rays against the analytic surface (tire_mesh.c,
 * tire_embree.c, tire_wheel.c). */
#include <assimp/cexport.h>
#include <assimp/cimport.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <string.h>
#include <unistd.h>

#include "test_util.h"
#include "tv_tire.h"

#define TORUS TV_MESH_DIR "/torus_256x64.obj"
#define GROUSER TV_MESH_DIR "/grouser_wheel.obj"

static tvWheel* load(const char* path, tvMeshMode mode) {
  tvMeshOptions o = tv_mesh_options_default();
  o.mode = mode;
  tvError err;
  tvWheel* w = tv_wheel_load_mesh(path, &o, &err);
  if (!w) print_error("%s\n", err.msg);
  assert_non_null(w);
  return w;
}

/* the generated torus: watertight, its volume that of the torus it stands for */
static void torus_topology_and_volume(void** state) {
  (void)state;
  tvWheel* w = load(TORUS, TV_MESH_SOLID);
  tvMeshInfo info;
  assert_int_equal(tv_wheel_mesh_info(w, &info), TV_OK);
  assert_int_equal(info.ntris, 2 * 256 * 64);
  assert_int_equal(info.nverts, 256 * 64);
  assert_int_equal(info.open_edges + info.nonmanifold_edges + info.misoriented_edges, 0);
  // the equal-area tessellation keeps the volume 2 pi^2 R_m r^2 to second order
  assert_rel(info.volume, 2 * M_PI * M_PI * 0.075 * 0.05 * 0.05, 1e-4);
  assert_rel(tv_wheel_radius(w), 0.125, 1e-3);
  assert_rel(tv_wheel_width(w), 0.1, 1e-3);
  tv_wheel_destroy(w);
}

/* an ASCII PLY written by hand: assimp 5.2 neither writes a PLY it reads back nor reads every
 * binary PLY (a face index comes out of range on this very mesh) */
static void write_ascii_ply(const char* path, const struct aiMesh* m) {
  FILE* f = fopen(path, "w");
  assert_non_null(f);
  fprintf(f,
          "ply\nformat ascii 1.0\nelement vertex %u\nproperty float x\nproperty float y\n"
          "property float z\nelement face %u\nproperty list uchar int vertex_indices\n"
          "end_header\n",
          m->mNumVertices, m->mNumFaces);
  for (unsigned k = 0; k < m->mNumVertices; k++)
    fprintf(f, "%.9g %.9g %.9g\n", m->mVertices[k].x, m->mVertices[k].y, m->mVertices[k].z);
  for (unsigned k = 0; k < m->mNumFaces; k++)
    fprintf(f, "3 %u %u %u\n", m->mFaces[k].mIndices[0], m->mFaces[k].mIndices[1],
            m->mFaces[k].mIndices[2]);
  fclose(f);
}

/* slicing faces: the grousered wheel's tread is extruded, so each of its quads (two triangles
 * across a diagonal) is one flat convex face; every face is flat, and each triangle is in
 * exactly one face (its area counted once) */
static void faces_join_flat_quads(void** state) {
  (void)state;
  tvWheel* w = load(GROUSER, TV_MESH_ENVELOPE);
  tvMeshView mv;
  assert_int_equal(tv_wheel_mesh_view(w, &mv), TV_OK);
  print_message("grousered wheel: %u triangles, %u faces\n", mv.ntris, mv.nfaces);
  assert_true(mv.nfaces < mv.ntris);
  uint32_t quads = 0;
  double area_f = 0, area_t = 0;
  for (uint32_t f = 0; f < mv.nfaces; f++) {
    const uint32_t* q = mv.faces + 4 * (size_t)f;
    int n = q[3] == TV_MESH_NO_VERTEX ? 3 : 4;
    quads += n == 4;
    // the face's vector area (Newell), and its fourth vertex on the plane of the first three
    double a[3] = {0, 0, 0};
    for (int k = 0; k < n; k++) {
      const double *p = mv.verts + 3 * (size_t)q[k], *r = mv.verts + 3 * (size_t)q[(k + 1) % n];
      a[0] += 0.5 * (p[1] * r[2] - p[2] * r[1]);
      a[1] += 0.5 * (p[2] * r[0] - p[0] * r[2]);
      a[2] += 0.5 * (p[0] * r[1] - p[1] * r[0]);
    }
    area_f += sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    if (n == 4) {
      const double* p0 = mv.verts + 3 * (size_t)q[0];
      const double* p3 = mv.verts + 3 * (size_t)q[3];
      double d = (a[0] * (p3[0] - p0[0]) + a[1] * (p3[1] - p0[1]) + a[2] * (p3[2] - p0[2]));
      assert_true(fabs(d) <= 1e-12 * sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]));
    }
  }
  for (uint32_t t = 0; t < mv.ntris; t++) {
    const double* p = mv.verts + 3 * (size_t)mv.tris[3 * t];
    const double* r = mv.verts + 3 * (size_t)mv.tris[3 * t + 1];
    const double* u = mv.verts + 3 * (size_t)mv.tris[3 * t + 2];
    double e1[3] = {r[0] - p[0], r[1] - p[1], r[2] - p[2]},
           e2[3] = {u[0] - p[0], u[1] - p[1], u[2] - p[2]};
    double x = e1[1] * e2[2] - e1[2] * e2[1], y = e1[2] * e2[0] - e1[0] * e2[2],
           z = e1[0] * e2[1] - e1[1] * e2[0];
    area_t += 0.5 * sqrt(x * x + y * y + z * z);
  }
  assert_int_equal(mv.ntris, mv.nfaces + quads);
  // the tread: one quad per profile edge, 24 grousers of 7 edges
  assert_true(quads >= 24 * 7);
  assert_rel(area_f, area_t, 1e-12);
  tv_wheel_destroy(w);
}

/* prism codes: a quad is marked 1 + e exactly when its edges e and e + 2 (of 4) have x and z
 * unchanged along them and the same y range of some length; the grousered tread's quads all are,
 * the torus's none */
static void faces_mark_prisms(void** state) {
  (void)state;
  const char* paths[2] = {GROUSER, TORUS};
  for (int m = 0; m < 2; m++) {
    tvWheel* w = load(paths[m], TV_MESH_ENVELOPE);
    tvMeshView mv;
    assert_int_equal(tv_wheel_mesh_view(w, &mv), TV_OK);
    uint32_t marked = 0;
    for (uint32_t f = 0; f < mv.nfaces; f++) {
      const uint32_t* q = mv.faces + 4 * (size_t)f;
      int want = 0;
      for (int e = 0; e < 2 && q[3] != TV_MESH_NO_VERTEX && !want; e++) {
        double lo[2], hi[2];
        int axial = 1;
        for (int side = 0; side < 2; side++) {
          const double* p = mv.verts + 3 * (size_t)q[e + 2 * side];
          const double* r = mv.verts + 3 * (size_t)q[(e + 2 * side + 1) % 4];
          axial = axial && p[0] - r[0] == 0 && p[2] - r[2] == 0 && p[1] - r[1] != 0;
          lo[side] = p[1] < r[1] ? p[1] : r[1];
          hi[side] = p[1] < r[1] ? r[1] : p[1];
        }
        if (axial && lo[0] == lo[1] && hi[0] == hi[1]) want = 1 + e;
      }
      assert_int_equal(mv.face_prism[f], want);
      marked += want != 0;
    }
    print_message("%s: %u of %u faces are prisms\n", paths[m], marked, mv.nfaces);
    if (m == 0)
      assert_true(marked >= 24 * 7);
    else
      assert_int_equal(marked, 0);
    tv_wheel_destroy(w);
  }
}

/* the same mesh as STL and glTF (written by assimp) and PLY loads to the same solid */
static void formats(void** state) {
  (void)state;
  const struct aiScene* sc =
      aiImportFile(GROUSER, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices);
  assert_non_null(sc);
  const char* fmt[4][2] = {{"stl", "stl"}, {"ply", "ply"}, {"gltf2", "gltf"}, {"glb2", "glb"}};
  tvWheel* ref = load(GROUSER, TV_MESH_SOLID);
  tvMeshInfo ri;
  tv_wheel_mesh_info(ref, &ri);
  for (int k = 0; k < 4; k++) {
    char path[256];
    snprintf(path, sizeof path, "/tmp/tv_test_mesh_%d.%s", (int)getpid(), fmt[k][1]);
    if (k == 1)
      write_ascii_ply(path, sc->mMeshes[0]);
    else
      assert_int_equal(aiExportScene(sc, fmt[k][0], path, 0), aiReturn_SUCCESS);
    tvWheel* w = load(path, TV_MESH_SOLID);
    tvMeshInfo info;
    tv_wheel_mesh_info(w, &info);
    print_message("%s: %u triangles, volume %.9g\n", fmt[k][1], info.ntris, info.volume);
    assert_int_equal(info.ntris, ri.ntris);
    assert_int_equal(info.open_edges, 0);
    assert_rel(info.volume, ri.volume, 1e-6);
    assert_rel(tv_wheel_radius(w), 0.25, 1e-6);
    tv_wheel_destroy(w);
    unlink(path);
    if (k == 2) { /* glTF keeps its buffer beside it */
      snprintf(path, sizeof path, "/tmp/tv_test_mesh_%d.bin", (int)getpid());
      unlink(path);
    }
  }
  aiReleaseImport(sc);
  tv_wheel_destroy(ref);
}

/* scale and axle options; coincident vertices welded */
static void options_and_welding(void** state) {
  (void)state;
  // a box 2 x 4 x 6 with the axle along z, 8 corners but 24 unshared vertices (as STL has)
  double c[8][3];
  for (int k = 0; k < 8; k++) {
    c[k][0] = (k & 1) ? 1 : -1;
    c[k][1] = (k & 2) ? 2 : -2;
    c[k][2] = (k & 4) ? 3 : -3;
  }
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                       {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  double v[36 * 3];
  uint32_t t[36];
  int n = 0;
  for (int f = 0; f < 6; f++) {
    int tri[6] = {q[f][0], q[f][1], q[f][2], q[f][0], q[f][2], q[f][3]};
    for (int k = 0; k < 6; k++, n++) {
      memcpy(v + 3 * n, c[tri[k]], sizeof c[0]);
      t[n] = (uint32_t)n;
    }
  }
  tvMeshOptions o = tv_mesh_options_default();
  o.mode = TV_MESH_SOLID;
  o.axle_axis = 2;
  o.scale = 0.5;
  tvError err;
  tvWheel* w = tv_wheel_create_mesh("box", v, 36, t, 12, &o, &err);
  if (!w) print_error("%s\n", err.msg);
  assert_non_null(w);
  tvMeshInfo info;
  tv_wheel_mesh_info(w, &info);
  assert_int_equal(info.nverts, 8);
  assert_int_equal(info.open_edges + info.nonmanifold_edges + info.misoriented_edges, 0);
  assert_rel(info.volume, 0.125 * 48, 1e-12);
  // the file's z (half 3) is the axle: width 3 after scaling; radius from x and y halves
  assert_rel(tv_wheel_width(w), 3.0, 1e-12);
  assert_rel(tv_wheel_radius(w), 0.5 * sqrt(1 + 4), 1e-12);
  tv_wheel_destroy(w);
}

static void write_file(const char* path, const char* text, size_t n) {
  FILE* f = fopen(path, "wb");
  assert_non_null(f);
  fwrite(text, 1, n, f);
  fclose(f);
}

static void bad_meshes(void** state) {
  (void)state;
  tvError err;
  tvMeshOptions o = tv_mesh_options_default();
  assert_null(tv_wheel_load_mesh("/nonexistent/wheel.obj", &o, &err));
  assert_non_null(strstr(err.msg, "/nonexistent/wheel.obj"));
  char path[256];
  snprintf(path, sizeof path, "/tmp/tv_bad_%d.obj", (int)getpid());
  write_file(path, "", 0);
  assert_null(tv_wheel_load_mesh(path, &o, &err));
  assert_non_null(strstr(err.msg, "empty"));
  write_file(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\n", 24);
  assert_null(tv_wheel_load_mesh(path, &o, &err));
  print_message("%s\n", err.msg);
  assert_true(strstr(err.msg, "triangles") || strstr(err.msg, "no faces"));
  write_file(path, "\x7f\x45\x4c\x46\x02\x01\x01\x00garbage\x01\x02\x03", 18);
  assert_null(tv_wheel_load_mesh(path, &o, &err));
  print_message("%s\n", err.msg);
  // an open square: refused in solid mode with its counts, accepted as an envelope
  write_file(path, "v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nf 1 2 3\nf 1 3 4\n", 48);
  o.mode = TV_MESH_SOLID;
  assert_null(tv_wheel_load_mesh(path, &o, &err));
  assert_non_null(strstr(err.msg, "4 open"));
  o.mode = TV_MESH_ENVELOPE;
  tvWheel* w = tv_wheel_load_mesh(path, &o, &err);
  assert_non_null(w);
  tv_wheel_destroy(w);
  unlink(path);
  double v[9] = {0, 0, 0, 1, 0, NAN, 0, 1, 0};
  uint32_t t[3] = {0, 1, 2};
  assert_null(tv_wheel_create_mesh("nan", v, 3, t, 1, NULL, &err));
  assert_non_null(strstr(err.msg, "vertex 1"));
  v[5] = 0;
  t[2] = 7;
  assert_null(tv_wheel_create_mesh("index", v, 3, t, 1, NULL, &err));
  assert_non_null(strstr(err.msg, "vertex 7"));
  t[2] = 1;
  assert_null(tv_wheel_create_mesh("degenerate", v, 3, t, 1, NULL, &err));
  assert_non_null(strstr(err.msg, "degenerate"));
  o.scale = -1;
  assert_null(tv_wheel_create_mesh("scale", v, 3, t, 1, &o, &err));
  assert_non_null(strstr(err.msg, "scale"));
}

/* the shared CAD wheel: the counts its source states */
static void viper_counts(void** state) {
  (void)state;
  char buf[4096];
  const char* path = test_data("wheels/viper_wheel.obj", buf, sizeof buf);
  if (!path) skip();
  tvWheel* w = load(path, TV_MESH_ENVELOPE);
  tvMeshInfo info;
  tv_wheel_mesh_info(w, &info);
  print_message("viper: %u vertices, %u triangles, %u open, %u non-manifold, %u degenerate\n",
                info.nverts, info.ntris, info.open_edges, info.nonmanifold_edges,
                info.degenerate_tris);
  assert_int_equal(info.ntris + info.degenerate_tris, 2499);
  assert_int_equal(info.open_edges, 2);
  assert_int_equal(info.nonmanifold_edges, 1);
  assert_rel(tv_wheel_radius(w), 0.25, 2e-3);
  assert_rel(tv_wheel_width(w), 0.298, 1e-2);
  tv_wheel_destroy(w);
}

/* Embree's first hits from below land on the analytic torus to within its facets */
static void rays_hit_the_surface(void** state) {
  (void)state;
  tvWheel* w = load(TORUS, TV_MESH_SOLID);
  float org[16 * 3], tfar[16], t[16], dir[3] = {0, 0, 1};
  for (int k = 0; k < 16; k++) {
    double x = -0.06 + 0.008 * k, y = 0.01;
    org[3 * k] = (float)x;
    org[3 * k + 1] = (float)y;
    org[3 * k + 2] = -0.2f;
    tfar[k] = 0.15f;
  }
  tv_wheel_mesh_first_hits(w, 16, org, dir, tfar, t);
  for (int k = 0; k < 16; k++) {
    double x = -0.06 + 0.008 * k, y = 0.01;
    double zs = -sqrt(pow(0.075 + sqrt(0.05 * 0.05 - y * y), 2) - x * x);
    assert_abs(-0.2 + t[k], zs, 1e-4);
  }
  // all crossings of a line through the tube and the hole: four, entering and leaving
  float o2[3] = {0.0f, 0.0f, -0.2f}, tt[8];
  uint8_t en[8];
  int n = tv_wheel_mesh_crossings(w, o2, dir, 0.4f, tt, en, 8);
  assert_int_equal(n, 4);
  assert_true(en[0] && !en[1] && en[2] && !en[3]);
  assert_abs(-0.2 + tt[0], -0.125, 1e-4);
  assert_abs(-0.2 + tt[1], -0.025, 1e-4);
  tv_wheel_destroy(w);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(torus_topology_and_volume),
      cmocka_unit_test(faces_join_flat_quads),
      cmocka_unit_test(faces_mark_prisms),
      cmocka_unit_test(formats),
      cmocka_unit_test(options_and_welding),
      cmocka_unit_test(bad_meshes),
      cmocka_unit_test(viper_counts),
      cmocka_unit_test(rays_hit_the_surface),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
