# Built only by a CTDIC_FUZZ configuration (see the top-level CMakeLists.txt and tools/fuzz-tiff.sh).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "CTDIC_FUZZ needs clang: configure with -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang")
endif()
set(libdic_dir ${PROJECT_SOURCE_DIR}/libdic)
# The TIFF reader and what it needs, instrumented for coverage.
add_library(ctdic_tiff_reader STATIC
  ${libdic_dir}/src/volume.cpp
  ${libdic_dir}/src/io_common.cpp
  ${libdic_dir}/src/tiff_reader.cpp
)
target_include_directories(ctdic_tiff_reader PUBLIC ${libdic_dir}/include ${libdic_dir}/src)
target_link_libraries(ctdic_tiff_reader PUBLIC ctdic_build_flags TIFF::TIFF OpenMP::OpenMP_CXX)

add_executable(fuzz_tiff_loader fuzz_tiff_loader.cpp)
target_link_libraries(fuzz_tiff_loader PRIVATE ctdic_tiff_reader)
target_compile_options(fuzz_tiff_loader PRIVATE -fsanitize=fuzzer)
target_link_options(fuzz_tiff_loader PRIVATE -fsanitize=fuzzer)
set_target_properties(fuzz_tiff_loader PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
