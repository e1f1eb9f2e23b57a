# vehicle: the single-wheel rig and the multibody rover driven by the wheels' wrenches
add_library(tv_vehicle
  vehicle_rig.c
  vehicle_model.c
  vehicle_dynamics.c
  vehicle_sim.c
  vehicle_scenario.c)
target_include_directories(tv_vehicle PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(tv_vehicle PUBLIC tv_engine tv_tire tv_terrain tv_ev PRIVATE tv_warnings PkgConfig::JANSSON OpenMP::OpenMP_C m)
