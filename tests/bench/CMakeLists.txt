find_package(benchmark REQUIRED)
add_executable(bench_volume_io bench_volume_io.cpp)
target_link_libraries(bench_volume_io PRIVATE ctdic::dic ctdic::phantom benchmark::benchmark ctdic_build_flags)
add_executable(bench_correlation bench_correlation.cpp)
target_link_libraries(bench_correlation PRIVATE ctdic::dic ctdic::phantom benchmark::benchmark OpenMP::OpenMP_CXX
  ctdic_build_flags)
add_executable(bench_render bench_render.cpp)
target_include_directories(bench_render PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../support)
target_link_libraries(bench_render PRIVATE ctdic::dic ctdic::measure ctdic::phantom benchmark::benchmark OpenMP::OpenMP_CXX
  ctdic_build_flags)
# How often explain's intervals hold the hidden value, on manufactured recordings (the validation
# documents' coverage table).
add_executable(ctdic_explain_coverage explain_coverage.cpp)
target_include_directories(ctdic_explain_coverage PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../support)
target_link_libraries(ctdic_explain_coverage PRIVATE ctdic_dem_internal ctdic::explain nlohmann_json::nlohmann_json
  OpenMP::OpenMP_CXX ctdic_build_flags)
