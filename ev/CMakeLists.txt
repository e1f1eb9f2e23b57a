# ev: the electric drivetrain: components, controllers, drive cycles, linear graphs, the road
# vehicle and the rover drive's exchange with the vehicle
add_library(tv_ev
  ev_spline.c
  ev_motor.c
  ev_gearbox.c
  ev_battery.c
  ev_solar.c
  ev_aux.c
  ev_genset.c
  ev_control.c
  ev_cycle.c
  ev_graph.c
  ev_road.c
  ev_rover.c
  ev_json.c
  ev_sundials.c)
target_include_directories(tv_ev PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# only the base header of tv_terrain (errors, atomic files, clock) is used
target_link_libraries(tv_ev PUBLIC tv_terrain m
  PRIVATE tv_warnings PkgConfig::JANSSON SUNDIALS::cvode_shared SUNDIALS::ida_shared
  SUNDIALS::nvecserial_shared SUNDIALS::sunmatrixdense_shared SUNDIALS::sunlinsoldense_shared
  SUNDIALS::sunnonlinsolfixedpoint_shared)
