/* tools_cmds.h: the subcommands of terravol; each takes its own argv (argv[0] is its name). */
#ifndef TV_TOOLS_CMDS_H
#define TV_TOOLS_CMDS_H

int tv_cmd_contact(int argc, char** argv);
int tv_cmd_wheel(int argc, char** argv);
int tv_cmd_bench(int argc, char** argv);
int tv_cmd_drive(int argc, char** argv);
int tv_cmd_sim(int argc, char** argv);
int tv_cmd_version(int argc, char** argv);
int tv_cmd_import(int argc, char** argv);
int tv_cmd_info(int argc, char** argv);
int tv_cmd_export(int argc, char** argv);
int tv_cmd_bench_import(int argc, char** argv);
int tv_cmd_serve(int argc, char** argv);
int tv_cmd_bench_serve(int argc, char** argv);

#endif
