/* terravol.c: the command-line program; each subcommand lives in its own tools_*.c file. */
#include <stdio.h>
#include <string.h>

#include "tools_cmds.h"

typedef struct Command {
  const char* name;
  int (*run)(int argc, char** argv);
  const char* help;
} Command;

static const Command commands[] = {
    {"contact", tv_cmd_contact, "volume metrics of one wheel pose against a terrain"},
    {"wheel", tv_cmd_wheel, "single-wheel test bed: sinkage, drawbar pull and torque over slip"},
    {"bench", tv_cmd_bench, "contact-engine throughput on fixed workloads"},
    {"sim", tv_cmd_sim, "a vehicle scenario on deformable soil: trajectories, sinkage, forces, ruts"},
    {"drive", tv_cmd_drive, "the series-hybrid road vehicle over a drive cycle (HWFET by default)"},
    {"import", tv_cmd_import, "terrain from laser scans, meshes and DEMs into a .tvt file"},
    {"info", tv_cmd_info, "grid, layers and metadata of a terrain file"},
    {"export", tv_cmd_export, "terrain file to a mesh (PLY, OBJ), GeoTIFF or image"},
    {"bench-import", tv_cmd_bench_import, "gridding throughput from binary LAS and PLY"},
    {"serve", tv_cmd_serve, "the contact engine as an HTTP/JSON service (co-simulation)"},
    {"bench-serve", tv_cmd_bench_serve, "round trip and requests/s of serve against the library"},
    {"version", tv_cmd_version, "versions of terravol and the libraries it links"},
};

static void usage(FILE* f) {
  fprintf(f, "usage: terravol COMMAND [OPTIONS]   (terravol COMMAND --help for its options)\n\n");
  for (size_t k = 0; k < sizeof commands / sizeof commands[0]; k++)
    fprintf(f, "  %-12s %s\n", commands[k].name, commands[k].help);
}

int main(int argc, char** argv) {
  if (argc < 2) {
    usage(stderr);
    return 2;
  }
  if (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0 || strcmp(argv[1], "help") == 0) {
    usage(stdout);
    return 0;
  }
  if (strcmp(argv[1], "--version") == 0) return tv_cmd_version(argc - 1, argv + 1);
  for (size_t k = 0; k < sizeof commands / sizeof commands[0]; k++)
    if (strcmp(argv[1], commands[k].name) == 0) return commands[k].run(argc - 1, argv + 1);
  fprintf(stderr, "terravol: unknown command '%s'\n", argv[1]);
  usage(stderr);
  return 2;
}
