# The hot loops compiled to vector code (bench/check_vector_code.py): on an AVX-512 build, the
# kick/drift pass, the force loop's contact law and the contact test must use zmm registers, a
# fallback to scalar code (which no physics test sees) fails here. Other builds: skipped (77).
# Reads dem-bench's disassembly (objdump), or in a dispatching build the engine's x86-64-v4
# library's (engine/CMakeLists.txt), runs nothing: about a second.
if(DEM_SIMD STREQUAL "dispatch")
  set(dem_vector_code $<TARGET_FILE:dem_engine_x86_64_v4>)
else()
  set(dem_vector_code $<TARGET_FILE:dem-bench>)
endif()
add_test(NAME hot_loops_are_vector_code
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/bench/check_vector_code.py ${dem_vector_code})
set_tests_properties(hot_loops_are_vector_code PROPERTIES LABELS unit TIMEOUT 60 SKIP_RETURN_CODE 77)
if(DEM_SIMD STREQUAL "dispatch")  # scripts/dispatch_check.sh runs the label
  set_property(TEST hot_loops_are_vector_code APPEND PROPERTY LABELS dispatch)
endif()

# dem-bench --write-final, the state two builds are compared by: every grain, independent of how
# the steps are grouped, readable as a start state; an unwritable path refused. A few seconds.
add_test(NAME dem_bench_writes_the_final_state
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/write_final_test.sh $<TARGET_FILE:dem-bench>
                 ${PROJECT_SOURCE_DIR}/examples/quick.toml)
set_tests_properties(dem_bench_writes_the_final_state PROPERTIES LABELS unit TIMEOUT 120)

# bench/ab_rates.sh, the same-run A/B of two builds that every speed claim of docs/performance.md
# rests on: its output's form and its refusal of a missing build. A few seconds.
add_test(NAME ab_rates_compares_two_builds
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/ab_rates_test.sh ${PROJECT_SOURCE_DIR}/bench/ab_rates.sh
                 ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR}/examples/positions_example.toml
                 ${PROJECT_SOURCE_DIR}/examples/positions_example.txt)
set_tests_properties(ab_rates_compares_two_builds PROPERTIES LABELS unit TIMEOUT 120)

# bench/peers/speed_peers.py's table with the one-thread runs on each CPU (--each-cpu): the
# two-thread ratio against the slower CPU of each repeat, by hand. Runs nothing: under a second.
add_test(NAME speed_peers_table_takes_the_slower_cpu
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/speed_peers_table_test.sh
                 ${PROJECT_SOURCE_DIR}/bench/peers/speed_peers.py)
set_tests_properties(speed_peers_table_takes_the_slower_cpu PROPERTIES LABELS unit TIMEOUT 60)

# bench/peers/speed_peers.sh end to end, cut short (a quick bed, 200 steps, one repeat; LAMMPS
# where it is installed): the whole table, and the refusals. Needs two CPUs. About five seconds.
add_test(NAME speed_peers_runs_end_to_end
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/speed_peers_test.sh
                 ${PROJECT_SOURCE_DIR}/bench/peers/speed_peers.sh $<TARGET_FILE:dem-bench>
                 ${PROJECT_SOURCE_DIR}/examples/study/w34_h8_theta30.toml)
set_tests_properties(speed_peers_runs_end_to_end PROPERTIES LABELS integration TIMEOUT 300 SKIP_RETURN_CODE 77)

# dem-bench's time per phase of each thread (Simulation::thread_phase_times), what two-thread
# work is judged by (docs/performance.md): the phases of each of two threads add up to the
# same time, within the wall time; one thread is not timed (zeros); two threads measure their
# CPUs' round trip (core_round_trip_ns, the host's placement). A few seconds.
add_test(NAME dem_bench_times_each_thread_s_phases
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/phase_times_test.sh $<TARGET_FILE:dem-bench>
                 ${PROJECT_SOURCE_DIR}/examples/study/w34_h8_theta30.toml)
set_tests_properties(dem_bench_times_each_thread_s_phases PROPERTIES LABELS unit TIMEOUT 300 RUN_SERIAL ON)

# A dispatching build (DEM_SIMD=dispatch, the container's): the loader runs the engine's highest
# level the CPU supports, each level can be forced, and all give the same state bit for bit
# (engine/CMakeLists.txt). Other builds carry one level: not registered. A few seconds.
if(DEM_SIMD STREQUAL "dispatch")
  add_test(NAME engine_levels_dispatch_and_agree
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/dispatch_test.sh $<TARGET_FILE:dem-bench>
                   ${PROJECT_SOURCE_DIR}/examples/quick.toml)
  set_tests_properties(engine_levels_dispatch_and_agree PROPERTIES LABELS "unit;dispatch"
                       TIMEOUT 600 SKIP_RETURN_CODE 77)
endif()
