/* terrain_reader.h: what the point readers share (terrain_points.c): a byte source over a file
 * or memory, a line reader for the text formats, and the reader's dispatch table. */
#ifndef TV_TERRAIN_READER_H
#define TV_TERRAIN_READER_H

#include "tv_import.h"

/* A file read with pread, or bytes in memory; size is fixed when opened. */
typedef struct tvBytes {
  int fd; /* -1 for memory */
  const unsigned char* mem;
  uint64_t size;
  const char* name; /* for messages: the path as the user gave it */
} tvBytes;

int tv_bytes_open_file(tvBytes* b, const char* path, tvError* err);
void tv_bytes_open_memory(tvBytes* b, const void* data, size_t size, const char* name);
void tv_bytes_close(tvBytes* b);
/* Exactly n bytes at off, else TV_ERR_FORMAT naming what was being read (`what`). */
int tv_bytes_read_at(const tvBytes* b, uint64_t off, void* buf, size_t n, const char* what,
                     tvError* err);

/* Lines of a text file or header, with their numbers (from 1). Lines are handed out
 * NUL-terminated without their line ending; a NUL byte inside a line ends it early. */
typedef struct tvLines {
  const tvBytes* src;
  uint64_t pos; /* file offset of buf[0] */
  char* buf;
  size_t cap, len, start;
  int64_t line; /* number of the last line handed out */
  int eof;
} tvLines;

int tv_lines_init(tvLines* l, const tvBytes* src, uint64_t offset, size_t cap, tvError* err);
void tv_lines_free(tvLines* l);
/* 1 with *line set, 0 at the end, or a negative status (a line longer than the buffer). */
int tv_lines_next(tvLines* l, char** line, tvError* err);
/* File offset just after the last line handed out. */
uint64_t tv_lines_offset(const tvLines* l);

/* The operations of one format. */
typedef struct tvReaderOps {
  int64_t (*read)(tvPointReader* r, double* xyz, int64_t max, tvError* err);
  int (*rewind)(tvPointReader* r, tvError* err);
  double (*progress)(const tvPointReader* r);
  void (*close)(tvPointReader* r);
} tvReaderOps;

struct tvPointReader {
  tvPointInfo info;
  tvBytes src;
  const tvReaderOps* ops;
  void* impl;
};

/* Format openers: parse and check the header of r->src, set r->ops, r->impl and r->info. */
int tv_terrain_points_open_las(tvPointReader* r, tvError* err);
int tv_terrain_points_open_pcd(tvPointReader* r, tvError* err);
int tv_terrain_points_open_ply(tvPointReader* r, tvError* err);
int tv_terrain_points_open_xyz(tvPointReader* r, tvError* err);

/* LZF decompression (terrain_lzf.c): in bytes to exactly out_len bytes of out. Returns 0, or
 * -1 with a reason in *why when the stream is corrupt or does not fill out exactly. */
int tv_lzf_decompress(const unsigned char* in, size_t in_len, unsigned char* out, size_t out_len,
                      const char** why, size_t* at);

/* Strict number parsing for the text formats: the whole token must be a number ("nan" and
 * "inf" accepted, their finiteness is for the caller to judge). */
int tv_parse_double(const char* s, double* v);

#endif
