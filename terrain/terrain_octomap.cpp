// terrain_octomap.cpp: the one file that sees OctoMap's C++ classes, behind a C face
// (tv_octomap.h): reading .bt and .ot files, fusing scans into an OcTree, listing occupied
// leaves.
//
// Facts of the two file formats, from OctoMap's writers: a text header whose first line is
// "# Octomap OcTree binary file" (.bt) or "# Octomap OcTree file" (.ot), then lines
// "id TYPE", "size NODES", "res METRES" and "data"; the tree follows depth first from the
// root. In .bt each node is two bytes, two bits per child (children 0-3 in the first byte,
// 4-7 in the second, child i in bits 2i and 2i+1): 00 unknown, 01 (bit 2i set) free leaf,
// 10 occupied leaf, 11 inner node whose own two bytes follow in child order. In .ot each node is
// its value (a float log-odds for OcTree) and one byte whose bit i says child i follows. The
// tree is 16 levels deep, so nodes at depth 16 have no children.
#include <octomap/OcTree.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <new>
#include <sstream>
#include <string>
#include <vector>

#include "tv_octomap.h"

#ifndef TV_OCTOMAP_VERSION
#define TV_OCTOMAP_VERSION "unknown"
#endif

struct tvOctoMap {
  octomap::OcTree* tree;
};

extern "C" const char* tv_octomap_version(void) {
  // a tree made and asked for its resolution proves the library is linked and working
  octomap::OcTree tree(0.125);
  return tree.getResolution() == 0.125 ? TV_OCTOMAP_VERSION : "broken";
}

namespace {

const char kBinaryFirst[] = "# Octomap OcTree binary file";
const char kFullFirst[] = "# Octomap OcTree file";
const int kTreeDepth = 16;

struct Header {
  bool binary = false;
  std::string id;
  unsigned long long size = 0;
  double res = 0;
  bool have_id = false, have_size = false, have_res = false;
};

void chomp(std::string& s) {
  while (!s.empty() && (s.back() == '\r' || s.back() == '\n')) s.pop_back();
}

int read_header(std::istream& s, const char* name, Header& h, tvError* err) {
  std::string line;
  if (!std::getline(s, line))
    return tv_error_set(err, TV_ERR_FORMAT, "%s: empty file (0 bytes), expected an OctoMap header",
                        name);
  chomp(line);
  if (line.compare(0, sizeof kBinaryFirst - 1, kBinaryFirst) == 0)
    h.binary = true;
  else if (line.compare(0, sizeof kFullFirst - 1, kFullFirst) == 0)
    h.binary = false;
  else
    return tv_error_set(err, TV_ERR_FORMAT,
                        "%s: line 1: '%.40s', expected '%s' or '%s' (not an OctoMap file)", name,
                        line.c_str(), kBinaryFirst, kFullFirst);
  for (int ln = 2;; ln++) {
    if (ln > 1000 || !std::getline(s, line))
      return tv_error_set(err, TV_ERR_FORMAT, "%s: line %d: header ends without a 'data' line",
                          name, ln);
    chomp(line);
    std::istringstream ls(line);
    std::string key;
    if (!(ls >> key) || key[0] == '#') continue;
    if (key == "data") break;
    bool ok = true;
    if (key == "id")
      ok = static_cast<bool>(ls >> h.id), h.have_id = true;
    else if (key == "size")
      ok = static_cast<bool>(ls >> h.size), h.have_size = true;
    else if (key == "res")
      ok = static_cast<bool>(ls >> h.res), h.have_res = true;
    else
      return tv_error_set(err, TV_ERR_FORMAT, "%s: line %d: unknown header keyword '%.32s'", name,
                          ln, key.c_str());
    if (!ok)
      return tv_error_set(err, TV_ERR_FORMAT, "%s: line %d: '%s' without a valid value", name, ln,
                          key.c_str());
  }
  if (!h.have_id || !h.have_size || !h.have_res)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: header lacks '%s'", name,
                        !h.have_id     ? "id"
                        : !h.have_size ? "size"
                                       : "res");
  if (h.id != "OcTree")
    return tv_error_set(err, TV_ERR_UNSUPPORTED,
                        "%s: tree type '%.32s', this reader takes 'OcTree' (occupancy) maps only",
                        name, h.id.c_str());
  if (!std::isfinite(h.res) || h.res < 1e-4 || h.res > 1e3)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: resolution %g m, expected 1e-4 to 1e3", name,
                        h.res);
  return TV_OK;
}

// walk the tree data without building it: node count, depth, the stream's end
int walk(std::istream& s, const char* name, const Header& h, unsigned long long start,
         tvError* err) {
  struct Frame {
    int depth, left;
  };
  std::vector<Frame> stack;
  stack.reserve(kTreeDepth + 1);
  unsigned long long nodes = 1;
  auto cut = [&]() {
    return tv_error_set(err, TV_ERR_FORMAT,
                        "%s: tree data ends after %llu of the %llu nodes the header declares "
                        "(cut file)",
                        name, nodes, h.size);
  };
  auto node = [&](int depth, int* inner) -> int {
    unsigned char b[5];
    int children = 0;
    *inner = 0;
    if (h.binary) {
      s.read(reinterpret_cast<char*>(b), 2);
      if (s.gcount() != 2) return cut();
      for (int i = 0; i < 8; i++) {
        int bits = (b[i / 4] >> (2 * (i % 4))) & 3;
        if (bits) children++;
        if (bits == 3) ++*inner;
      }
      if (*inner && depth + 1 >= kTreeDepth)
        return tv_error_set(err, TV_ERR_FORMAT,
                            "%s: byte %llu: a node at depth %d has inner children; the tree is %d "
                            "levels deep",
                            name, start + (unsigned long long)s.tellg() - 2, depth, kTreeDepth);
    } else {
      s.read(reinterpret_cast<char*>(b), 5);
      if (s.gcount() != 5) return cut();
      for (int i = 0; i < 8; i++)
        if (b[4] >> i & 1) children++;
      *inner = children;
      if (children && depth >= kTreeDepth)
        return tv_error_set(err, TV_ERR_FORMAT,
                            "%s: byte %llu: a node at depth %d has children; the tree is %d levels "
                            "deep",
                            name, start + (unsigned long long)s.tellg() - 5, depth, kTreeDepth);
    }
    nodes += (unsigned long long)children;
    if (nodes > h.size)
      return tv_error_set(err, TV_ERR_FORMAT,
                          "%s: tree holds more than the %llu nodes the header declares", name,
                          h.size);
    return TV_OK;
  };
  if (h.size == 0) return TV_OK;
  int inner;
  int rc = node(0, &inner);
  if (rc != TV_OK) return rc;
  stack.push_back({0, inner});
  while (!stack.empty()) {
    Frame& f = stack.back();
    if (f.left == 0) {
      stack.pop_back();
      continue;
    }
    f.left--;
    int d = f.depth + 1;
    rc = node(d, &inner);
    if (rc != TV_OK) return rc;
    stack.push_back({d, inner});
  }
  if (nodes != h.size)
    return tv_error_set(err, TV_ERR_FORMAT, "%s: tree holds %llu nodes, the header declares %llu",
                        name, nodes, h.size);
  return TV_OK;
}

tvOctoMap* load_stream(std::istream& s, const char* name, tvError* err) {
  Header h;
  if (read_header(s, name, h, err) != TV_OK) return nullptr;
  std::streampos data = s.tellg();
  if (walk(s, name, h, 0, err) != TV_OK) return nullptr;
  s.clear();
  s.seekg(data);
  tvOctoMap* m = new tvOctoMap;
  m->tree = new octomap::OcTree(h.res);
  if (h.size > 0) {
    if (h.binary)
      m->tree->readBinaryData(s);
    else
      m->tree->readData(s);
  }
  if (m->tree->size() != h.size) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: OctoMap read %zu nodes, the header declares %llu", name,
                 m->tree->size(), h.size);
    delete m->tree;
    delete m;
    return nullptr;
  }
  return m;
}

}  // namespace

extern "C" tvOctoMap* tv_octomap_load(const char* path, tvError* err) {
  try {
    std::ifstream f(path, std::ios::in | std::ios::binary);
    if (!f) {
      tv_error_set(err, TV_ERR_IO, "%s: cannot open: %s", path, std::strerror(errno));
      return nullptr;
    }
    return load_stream(f, path, err);
  } catch (const std::bad_alloc&) {
    tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for the tree", path);
  } catch (...) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: OctoMap failed to read the tree", path);
  }
  return nullptr;
}

extern "C" tvOctoMap* tv_octomap_load_memory(const void* data, size_t size, const char* name,
                                             tvError* err) {
  try {
    std::string bytes(static_cast<const char*>(data), size);
    std::istringstream s(bytes, std::ios::in | std::ios::binary);
    return load_stream(s, name, err);
  } catch (const std::bad_alloc&) {
    tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory for the tree", name);
  } catch (...) {
    tv_error_set(err, TV_ERR_FORMAT, "%s: OctoMap failed to read the tree", name);
  }
  return nullptr;
}

extern "C" tvOctoMap* tv_octomap_create(double resolution, tvError* err) {
  if (!std::isfinite(resolution) || resolution < 1e-4 || resolution > 1e3) {
    tv_error_set(err, TV_ERR_INVALID, "octomap: resolution %g m, expected 1e-4 to 1e3", resolution);
    return nullptr;
  }
  try {
    tvOctoMap* m = new tvOctoMap;
    m->tree = new octomap::OcTree(resolution);
    return m;
  } catch (...) {
    tv_error_set(err, TV_ERR_NOMEM, "octomap: out of memory");
  }
  return nullptr;
}

extern "C" int tv_octomap_insert(tvOctoMap* m, const double* xyz, int64_t n, const double origin[3],
                                 double max_range, tvError* err) {
  try {
    octomap::Pointcloud pc;
    pc.reserve((size_t)n);
    for (int64_t k = 0; k < n; k++)
      pc.push_back((float)xyz[3 * k], (float)xyz[3 * k + 1], (float)xyz[3 * k + 2]);
    octomap::point3d o((float)origin[0], (float)origin[1], (float)origin[2]);
    // lazy: inner nodes are brought up to date once, in tv_octomap_finish; discretize: one ray
    // per end voxel, not per point, which is what makes dense scans affordable
    m->tree->insertPointCloud(pc, o, max_range > 0 ? max_range : -1.0, true, true);
    return TV_OK;
  } catch (const std::bad_alloc&) {
    return tv_error_set(err, TV_ERR_NOMEM, "octomap: out of memory while inserting a scan");
  } catch (...) {
    return tv_error_set(err, TV_ERR_INVALID, "octomap: inserting a scan failed");
  }
}

extern "C" int tv_octomap_mark(tvOctoMap* m, const double p[3], int occupied, tvError* err) {
  try {
    octomap::OcTree* t = m->tree;
    octomap::OcTreeKey key;
    if (!t->coordToKeyChecked(octomap::point3d((float)p[0], (float)p[1], (float)p[2]), key))
      return tv_error_set(err, TV_ERR_INVALID,
                          "octomap: point (%g, %g, %g) outside the map's range", p[0], p[1], p[2]);
    t->setNodeValue(key, occupied ? t->getClampingThresMaxLog() : t->getClampingThresMinLog(),
                    true);
    return TV_OK;
  } catch (...) {
    return tv_error_set(err, TV_ERR_NOMEM, "octomap: out of memory");
  }
}

extern "C" int tv_octomap_finish(tvOctoMap* m, tvError* err) {
  try {
    m->tree->updateInnerOccupancy();
    m->tree->prune();
    return TV_OK;
  } catch (...) {
    return tv_error_set(err, TV_ERR_NOMEM, "octomap: out of memory while pruning");
  }
}

extern "C" double tv_octomap_resolution(const tvOctoMap* m) {
  return m->tree->getResolution();
}

extern "C" int64_t tv_octomap_nodes(const tvOctoMap* m) {
  return (int64_t)m->tree->size();
}

extern "C" int64_t tv_octomap_occupied(const tvOctoMap* m, tvVoxel** out, tvError* err) {
  *out = nullptr;
  try {
    std::vector<tvVoxel> v;
    const octomap::OcTree* t = m->tree;
    for (auto it = t->begin_leafs(), end = t->end_leafs(); it != end; ++it)
      if (t->isNodeOccupied(*it)) v.push_back({it.getX(), it.getY(), it.getZ(), it.getSize()});
    *out = static_cast<tvVoxel*>(std::malloc(sizeof(tvVoxel) * (v.empty() ? 1 : v.size())));
    if (!*out)
      return tv_error_set(err, TV_ERR_NOMEM, "octomap: out of memory for %zu leaves", v.size());
    if (!v.empty()) std::memcpy(*out, v.data(), sizeof(tvVoxel) * v.size());
    return (int64_t)v.size();
  } catch (...) {
    return tv_error_set(err, TV_ERR_NOMEM, "octomap: out of memory listing leaves");
  }
}

extern "C" int tv_octomap_save(const tvOctoMap* m, const char* path, int binary, tvError* err) {
  try {
    std::ostringstream os(std::ios::out | std::ios::binary);
    if (binary)
      m->tree->writeBinaryConst(os);
    else
      m->tree->write(os);
    std::string bytes = os.str();
    char tmp[4096 + 64];
    FILE* f = tv_file_begin(path, tmp, sizeof tmp, err);
    if (!f) return err ? err->code : TV_ERR_IO;
    if (std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) {
      tv_file_abort(f, tmp);
      return tv_error_set(err, TV_ERR_IO, "%s: write failed", path);
    }
    return tv_file_commit(f, tmp, path, err);
  } catch (...) {
    return tv_error_set(err, TV_ERR_NOMEM, "%s: out of memory while writing the tree", path);
  }
}

extern "C" void tv_octomap_destroy(tvOctoMap* m) {
  if (!m) return;
  delete m->tree;
  delete m;
}
